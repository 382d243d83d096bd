//! Terrain files: good ones load, every kind of bad one is a clear error naming the file and
//! the line; generators are seeded.

mod scratch;

use scratch::Scratch;
use std::path::PathBuf;

use rover_config::{LaunchConfig, TerrainKind};
use simulator::{SimError, Simulator, Terrain};

/// `text` as the file `name` in a directory of its own (removed with the returned guard).
fn tmp(name: &str, text: &str) -> (Scratch, PathBuf) {
    let dir = Scratch::new("terrain");
    let p = dir.file(name, text);
    (dir, p)
}

fn terrain(kind: TerrainKind, file: &std::path::Path) -> Result<Terrain, SimError> {
    let mut cfg = LaunchConfig::default();
    cfg.terrain.kind = kind;
    cfg.terrain.file = file.display().to_string();
    Terrain::from_config(&cfg.terrain)
}

fn err(kind: TerrainKind, name: &str, text: &str) -> (String, usize) {
    let (_dir, p) = tmp(name, text);
    match terrain(kind, &p) {
        Err(e @ SimError::TerrainFile { .. }) => {
            let msg = e.to_string();
            let SimError::TerrainFile { file, line, .. } = e else {
                unreachable!()
            };
            assert_eq!(file, p);
            assert!(msg.starts_with(&p.display().to_string()), "{msg}");
            (msg, line)
        }
        other => panic!("{name}: expected a file error, got {other:?}"),
    }
}

#[test]
fn a_profile_file_loads_and_is_followed_exactly() {
    let (_dir, p) = tmp("ok.csv", "# a ramp\nx,z\n-1,0\n0.6,0\n\n1.2,0.2\n8,0.2\n");
    let t = terrain(TerrainKind::Profile, &p).unwrap();
    assert!(t.is_profile);
    assert!((t.height(0.9, 0.3) - 0.1).abs() < 1e-12);
    assert_eq!(t.height(-5.0, 0.0), 0.0);
    assert_eq!(t.height(20.0, 0.0), 0.2);
}

#[test]
fn a_heightmap_file_loads_rows_along_y() {
    let (_dir, p) = tmp("hm.csv", "0,0,0\n0,0.1,0\n0.2,0.2,0.2\n");
    let mut cfg = LaunchConfig::default();
    cfg.terrain.kind = TerrainKind::Heightmap;
    cfg.terrain.file = p.display().to_string();
    cfg.terrain.spacing_m = 0.5;
    cfg.terrain.origin_m = [1.0, 2.0];
    let t = Terrain::from_config(&cfg.terrain).unwrap();
    assert!(!t.is_profile);
    assert!((t.height(1.5, 2.5) - 0.1).abs() < 1e-12);
    assert!((t.height(2.0, 3.0) - 0.2).abs() < 1e-12);
    assert!((t.height(1.0, 2.0)).abs() < 1e-12);
}

#[test]
fn bad_profiles_name_file_and_line() {
    use TerrainKind::Profile as P;
    let (m, l) = err(P, "empty.csv", "");
    assert_eq!(l, 0);
    assert!(m.contains("empty"), "{m}");
    let (m, l) = err(P, "comments.csv", "# nothing\n\n");
    assert_eq!(l, 0);
    assert!(m.contains("empty"), "{m}");
    let (m, l) = err(P, "header.csv", "a,b\n0,0\n1,0\n");
    assert_eq!(l, 1);
    assert!(m.contains("x,z"), "{m}");
    let (m, l) = err(P, "nan.csv", "x,z\n0,0\n1,NaN\n");
    assert_eq!(l, 3);
    assert!(m.contains("not finite"), "{m}");
    let (m, l) = err(P, "text.csv", "x,z\n0,0\n1,abc\n");
    assert_eq!(l, 3);
    assert!(m.contains("not a number"), "{m}");
    let (m, l) = err(P, "mono.csv", "x,z\n0,0\n1,0\n1,0.1\n");
    assert_eq!(l, 4);
    assert!(m.contains("strictly increasing"), "{m}");
    let (m, l) = err(P, "fields.csv", "x,z\n0,0\n1,0,3\n");
    assert_eq!(l, 3);
    assert!(m.contains("2 values"), "{m}");
    let (m, l) = err(P, "one.csv", "x,z\n0,0\n");
    assert_eq!(l, 0);
    assert!(m.contains("two points"), "{m}");
    let mut big = String::from("x,z\n");
    for i in 0..=simulator::terrain::MAX_PROFILE_POINTS {
        big.push_str(&format!("{},0\n", (i as f64 - 500_000.0) / 1000.0));
    }
    let (m, l) = err(P, "big.csv", &big);
    assert_eq!(l, simulator::terrain::MAX_PROFILE_POINTS + 2);
    assert!(m.contains("too many"), "{m}");
}

#[test]
fn bad_heightmaps_name_file_and_line() {
    use TerrainKind::Heightmap as H;
    let (m, _) = err(H, "hm-empty.csv", "\n\n");
    assert!(m.contains("empty"), "{m}");
    let (m, l) = err(H, "hm-ragged.csv", "0,0,0\n0,0\n");
    assert_eq!(l, 2);
    assert!(m.contains("ragged"), "{m}");
    let (m, l) = err(H, "hm-nan.csv", "0,0,0\n0,nan,0\n");
    assert_eq!(l, 2);
    assert!(m.contains("column 2") && m.contains("not finite"), "{m}");
    let (m, l) = err(H, "hm-narrow.csv", "0\n0\n");
    assert_eq!(l, 1);
    assert!(m.contains("at least 2 values"), "{m}");
    let (m, _) = err(H, "hm-one-row.csv", "0,0,0\n");
    assert!(m.contains("at least 2 rows"), "{m}");
    // 2001 × 2001 samples exceed the limit of 4 000 000.
    let row = vec!["0"; 2001].join(",") + "\n";
    let (m, l) = err(H, "hm-big.csv", &row.repeat(2001));
    assert_eq!(l, 2000);
    assert!(m.contains("too large"), "{m}");
}

#[test]
fn a_byte_order_mark_before_the_header_is_accepted() {
    let (_dir, p) = tmp("bom.csv", "\u{feff}x,z\n-1,0\n8,0.2\n");
    let t = terrain(TerrainKind::Profile, &p).unwrap();
    assert!((t.height(8.0, 0.0) - 0.2).abs() < 1e-12);
    let (_dir, p) = tmp("bom_hm.csv", "\u{feff}0,0\n0.1,0.1\n");
    assert!(terrain(TerrainKind::Heightmap, &p).is_ok());
}

#[test]
fn a_terrain_file_that_is_a_device_is_refused_at_once() {
    let e = terrain(TerrainKind::Profile, std::path::Path::new("/dev/zero")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "/dev/zero: cannot read terrain file: it is a character device, not a regular file"
    );
}

#[test]
fn a_missing_file_is_a_read_error_naming_it() {
    let p = PathBuf::from("/nonexistent/terrain.csv");
    let e = terrain(TerrainKind::Profile, &p).unwrap_err();
    assert!(matches!(e, SimError::Read { .. }));
    assert!(e.to_string().contains("/nonexistent/terrain.csv"), "{e}");
    // And the simulator reports it the same way.
    let mut cfg = LaunchConfig::default();
    cfg.terrain.kind = TerrainKind::Heightmap;
    cfg.terrain.file = p.display().to_string();
    assert!(
        Simulator::new(&cfg)
            .unwrap_err()
            .to_string()
            .contains("terrain.csv")
    );
}

#[test]
fn the_same_seed_gives_the_same_terrain() {
    for kind in [TerrainKind::Type1, TerrainKind::Type2] {
        let mut cfg = LaunchConfig::default();
        cfg.terrain.kind = kind;
        let a = Terrain::from_config(&cfg.terrain).unwrap();
        assert_eq!(a, Terrain::from_config(&cfg.terrain).unwrap());
        cfg.terrain.seed = 7;
        assert_ne!(a, Terrain::from_config(&cfg.terrain).unwrap());
    }
}

#[test]
fn the_heightfield_collider_matches_the_height_function() {
    // Drop the rover at several places on a type-2 terrain: after settling, every wheel that
    // touches sits on the ground the height function describes (within the contact tolerance).
    let mut cfg = LaunchConfig::default();
    cfg.terrain.kind = TerrainKind::Type2;
    cfg.sim.settle_s = 0.5;
    for x in [0.8, 1.6, 2.5] {
        cfg.sim.start_xy_m = [x, 0.1];
        let mut sim = Simulator::new(&cfg).unwrap();
        let (mut hw, mut t) = (
            shm_types::HwSensors::default(),
            shm_types::SimTruth::default(),
        );
        sim.sense(&mut hw, &mut t);
        let r = cfg.rover.wheel_radius();
        let half_width = 0.5 * cfg.rover.wheel_width_m;
        let mut touching = 0;
        for i in 0..6 {
            if t.contact_mask & (1 << i) == 0 {
                continue;
            }
            touching += 1;
            let c = t.wheel_center_m[i];
            // The lowest point of the wheel cannot be far below the ground under it.
            let h = sim.terrain().height(c[0], c[1]);
            assert!(
                c[2] - h > 0.3 * r,
                "x {x} wheel {i}: centre {} over ground {h}",
                c[2]
            );
            // The ground the height function describes touches the rim: its nearest point in
            // the wheel's plane (the rover heads along +x), anywhere across the tread, lies a
            // radius from the centre, within the contact tolerance. (On a flank the wheel
            // rests ahead of or behind the point under its centre, higher than it.)
            let mut nearest = f64::INFINITY;
            for a in 0..=40 {
                let dx = r * (a as f64 / 20.0 - 1.0);
                for b in 0..=4 {
                    let dy = half_width * (b as f64 / 2.0 - 1.0);
                    let dz = c[2] - sim.terrain().height(c[0] + dx, c[1] + dy);
                    nearest = nearest.min((dx * dx + dz * dz).sqrt());
                }
            }
            assert!(
                (nearest - r).abs() < 0.01,
                "x {x} wheel {i}: the ground comes {nearest} m from the centre (radius {r})"
            );
        }
        assert!(touching >= 4, "x {x}: only {touching} wheels touch");
    }
}

#[test]
fn absurd_profile_values_are_refused_by_file_and_line() {
    use TerrainKind::Profile as P;
    let (m, l) = err(P, "huge-z.csv", "x,z\n0,0\n1,1e30\n2,0\n");
    assert_eq!(l, 3);
    assert!(
        m.contains("z: 1000000") && m.contains("[-100, 100] m"),
        "{m}"
    );
    let (m, l) = err(P, "deep-z.csv", "x,z\n0,0\n1,-100.5\n");
    assert_eq!(l, 3);
    assert!(m.contains("z: -100.5"), "{m}");
    let (m, l) = err(P, "far-x.csv", "x,z\n0,0\n1e30,0\n");
    assert_eq!(l, 3);
    assert!(m.contains("x: ") && m.contains("[-1000, 1000] m"), "{m}");
    let (m, l) = err(P, "fine-x.csv", "x,z\n0,0\n0.0001,0\n1,0\n");
    assert_eq!(l, 3);
    assert!(m.contains("x step") && m.contains("[0.001, 100] m"), "{m}");
    let (m, l) = err(P, "coarse-x.csv", "x,z\n-1,0\n0,0\n500,0\n");
    assert_eq!(l, 4);
    assert!(m.contains("x step 500 m"), "{m}");
    // The bounds themselves are allowed, and such a ground builds a simulator.
    let mut text = String::from("x,z\n");
    for k in 0..=20 {
        let x = -1000 + 100 * k;
        text.push_str(&format!("{x},0\n"));
        if x == 0 {
            text.push_str("5,100\n5.001,-100\n");
        }
    }
    let (_dir, p) = tmp("bounds.csv", &text);
    let mut cfg = LaunchConfig::default();
    cfg.terrain.kind = P;
    cfg.terrain.file = p.display().to_string();
    cfg.sim.settle_s = 0.0;
    let t = Terrain::from_config(&cfg.terrain).unwrap();
    assert_eq!(t.height(5.0, 0.0), 100.0);
    Simulator::new(&cfg).unwrap();
}

#[test]
fn absurd_heights_in_a_heightmap_are_refused_by_file_line_and_column() {
    use TerrainKind::Heightmap as H;
    let (m, l) = err(H, "hm-huge.csv", "0,0,0\n0,0,1e30\n0,0,0\n");
    assert_eq!(l, 2);
    assert!(m.contains("column 3") && m.contains("[-100, 100] m"), "{m}");
    let (m, l) = err(H, "hm-deep.csv", "0,0\n-101,0\n");
    assert_eq!(l, 2);
    assert!(m.contains("column 1: -101 m"), "{m}");
    let (_dir, p) = tmp("hm-bounds.csv", "100,0\n0,-100\n");
    assert!(terrain(H, &p).is_ok());
}
