//! Every controller mode starts on ground that starts under the rover: the state is valid within
//! 1 s and the rover drives off, on sine profiles at any phase, seeded start poses, a heightmap,
//! a slope and the generated terrains. The chain runs in-process against the simulator here;
//! `rover compare` on a sine profile runs every mode as whole stacks.

mod common;

use common::terrain::{egg_box, sine_profile};
use common::{TempDir, rover};
use rand::{Rng, SeedableRng};
use rover_chain::Chain;
use rover_config::{ControllerMode, LaunchConfig, TerrainKind};
use shm_types::{EstimateStatus, HwSensors, SimTruth};
use simulator::Simulator;

/// Ticks within which the state must be valid (1 s at 100 Hz).
const VALID_WITHIN_TICKS: u64 = 100;
/// Simulated time of each start (s) and the distance the rover must have driven by then (m): at
/// 0.1 m/s after a 0.5 m/s² ramp from a valid state at 1 s at the latest, 0.18 m.
const DRIVE_S: f64 = 3.0;
const DRIVEN_M: f64 = 0.1;

/// Runs `cfg` for [`DRIVE_S`]: the first tick with a valid state and the distance driven.
fn start(cfg: &LaunchConfig) -> (Option<u64>, f64) {
    let mut sim = Simulator::new(cfg).expect("terrain builds");
    let mut chain = Chain::new(cfg);
    let (mut hw, mut truth) = (HwSensors::default(), SimTruth::default());
    let mut valid = None;
    for _ in 0..(DRIVE_S * cfg.stack.control_hz).round() as u64 {
        let tick = sim.tick();
        sim.sense(&mut hw, &mut truth);
        let state = *chain.sense(&hw);
        if valid.is_none() && state.status == EstimateStatus::Valid {
            valid = Some(tick);
        }
        let motors = *chain.act(tick);
        sim.step(Some(&motors));
    }
    sim.sense(&mut hw, &mut truth);
    (valid, truth.distance_m)
}

/// The terrains, each as a launch description and a name.
fn terrains(dir: &TempDir) -> Vec<(String, LaunchConfig)> {
    let mut out = Vec::new();
    for phase in [0.0, 0.25, 0.5, 0.75] {
        let file = dir.join(format!("sine_{phase}.csv"));
        sine_profile(&file, 0.025, 0.6, phase);
        let mut cfg = LaunchConfig::default();
        cfg.terrain.kind = TerrainKind::Profile;
        cfg.terrain.file = file.display().to_string();
        out.push((format!("sine λ 0.6 m phase {phase}"), cfg));
    }
    // Seeded start poses on a longer sine: a start x and a noise seed each.
    let file = dir.join("sine_0.9.csv");
    sine_profile(&file, 0.02, 0.9, 0.1);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20);
    for _ in 0..3 {
        let mut cfg = LaunchConfig::default();
        cfg.terrain.kind = TerrainKind::Profile;
        cfg.terrain.file = file.display().to_string();
        cfg.sim.start_xy_m = [rng.random_range(0.0..0.9), 0.0];
        cfg.stack.seed = rng.random();
        out.push((
            format!("sine λ 0.9 m from x {:.3} m", cfg.sim.start_xy_m[0]),
            cfg,
        ));
    }
    let mut cfg = LaunchConfig::default();
    let file = dir.join("egg_box.csv");
    egg_box(&file, &cfg, 0.25);
    cfg.terrain.kind = TerrainKind::Heightmap;
    cfg.terrain.file = file.display().to_string();
    out.push(("egg-box heightmap".into(), cfg));
    let mut cfg = LaunchConfig::default();
    cfg.terrain.kind = TerrainKind::Slope;
    cfg.terrain.slope_deg = 10.0;
    out.push(("10° slope".into(), cfg));
    for (kind, name, seed) in [
        (TerrainKind::Type1, "type1", 11),
        (TerrainKind::Type2, "type2", 12),
    ] {
        let mut cfg = LaunchConfig::default();
        cfg.terrain.kind = kind;
        cfg.terrain.seed = seed;
        out.push((format!("{name} seed {seed}"), cfg));
    }
    out
}

#[test]
fn every_mode_starts_on_ground_that_starts_under_the_rover() {
    let dir = TempDir::new("start");
    let mut failures = Vec::new();
    for (name, base) in terrains(&dir) {
        for mode in ControllerMode::ALL {
            let mut cfg = base.clone();
            cfg.controller.mode = mode;
            let (valid, driven) = start(&cfg);
            eprintln!(
                "{name}, {}: valid at tick {valid:?}, {driven:.3} m in {DRIVE_S} s",
                mode.as_str()
            );
            if valid.is_none_or(|t| t > VALID_WITHIN_TICKS) || driven < DRIVEN_M {
                failures.push(format!(
                    "{name}, {}: valid at tick {valid:?}, {driven:.3} m",
                    mode.as_str()
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "did not start:\n{}",
        failures.join("\n")
    );
}

#[test]
fn compare_on_a_sine_under_the_rover_finishes_in_every_mode() {
    let dir = TempDir::new("start-compare");
    let file = dir.join("sine.csv");
    sine_profile(&file, 0.025, 0.6, 0.25);
    let modes: Vec<&str> = ControllerMode::ALL.iter().map(|m| m.as_str()).collect();
    let prefix = format!("t{}_startcmp", std::process::id());
    let summary = dir.join("compare.json");
    let out = rover()
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["compare", "launch.toml", "--modes", &modes.join(",")])
        .arg("--summary-json")
        .arg(&summary)
        .args(["--set", "terrain.kind=profile"])
        .args(["--set", &format!("terrain.file=\"{}\"", file.display())])
        .args([
            "--set",
            "stack.distance_m=0.6",
            "--set",
            "stack.duration_s=20",
        ])
        .args(["--set", &format!("stack.prefix={prefix}")])
        .args([
            "--set",
            &format!("recorder.path=\"{}\"", dir.join("cmp.mcap").display()),
        ])
        .output()
        .expect("rover compare runs");
    let text = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let json: serde_json::Value = std::fs::read_to_string(&summary)
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or_else(|| panic!("no comparison written\n{text}\n{stderr}"));
    for mode in &modes {
        let outcome = &json["modes"][mode]["outcome"];
        assert_eq!(outcome, "finished", "{mode}: {outcome}\n{text}\n{stderr}");
    }
}
