//! The plots written from fixture rows and traces, and their axes and intervals.

use super::*;
use recorder::{McapRecorder, samples};
use shm_types::SimTruth;

/// A finished run; tests change what they need.
fn run(terrain: &str, seed: u64, friction: f64, mode: &str, slip: f64) -> RunRow {
    RunRow {
        terrain: terrain.to_owned(),
        seed,
        friction,
        mode: mode.to_owned(),
        replicate: 1,
        outcome: stats::FINISHED.to_owned(),
        total_slip_m: slip,
        slip_front_m: slip / 6.0,
        slip_left_front_m: slip / 6.0,
        slip_left_rear_m: slip / 6.0,
        slip_right_front_m: slip / 6.0,
        slip_right_rear_m: slip / 6.0,
        slip_rear_m: slip / 6.0,
        contact_slip_m: slip,
        distance_m: 2.0,
        final_x_m: 2.0,
        final_y_m: 0.0,
        final_z_m: 0.3,
        duration_s: 20.0,
        energy_j: 50.0,
    }
}

const MODES: [&str; 3] = ["torque", "speed", "speed-kinematic"];

/// Three terrains × two frictions × two replicates of three modes, torque slipping less;
/// on the last terrain `speed-kinematic` has a single valid pair (the others unfinished or
/// ended apart).
fn rows() -> Vec<RunRow> {
    let mut rows = Vec::new();
    for (k, (terrain, seed)) in [("type1", 1), ("type1", 2), ("step.csv", 0)]
        .into_iter()
        .enumerate()
    {
        for mu in [0.5, 0.7] {
            for rep in 1..=2 {
                for (m, mode) in MODES.iter().enumerate() {
                    let slip = (1.0 + k as f64 + rep as f64 * 0.3) * (1.0 + m as f64) / (mu * 2.0);
                    let mut r = run(terrain, seed, mu, mode, slip);
                    r.replicate = rep;
                    rows.push(r);
                }
            }
        }
    }
    let last = rows.len() - 1;
    rows[last].outcome = "time_limit".to_owned();
    rows[last - 3].final_y_m = 0.5;
    rows[last - 6].outcome = "fell_off".to_owned();
    rows
}

fn modes() -> Vec<String> {
    MODES.iter().map(|m| m.to_string()).collect()
}

/// A trace of `ticks` `sim/truth` samples along a bump, slipping at `rate` m per m.
fn write_trace(path: &Path, ticks: u64, rate: f64) {
    let mut rec = McapRecorder::create(path, rover_config::Compression::Zstd, 256).unwrap();
    let truth = rec.add_topic::<SimTruth>(SIM_TRUTH.name).unwrap();
    for tick in 0..ticks {
        let mut s = samples::sim_truth(tick);
        let x = tick as f64 * 0.01;
        s.position_m = [x, 0.0, 0.3 + 0.1 * (x * 3.0).sin().max(0.0)];
        s.wheel_slip_total_m = std::array::from_fn(|i| rate * x * (1.0 + i as f64 * 0.1));
        rec.write(truth, tick, tick, tick as u32, &s).unwrap();
    }
    rec.finish().unwrap();
}

/// (width, height, distinct colours) of a PNG.
fn png_info(path: &Path) -> (u32, u32, usize) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let bytes = info.color_type.samples();
    let mut colours: Vec<&[u8]> = buf[..info.buffer_size()].chunks(bytes).collect();
    colours.sort_unstable();
    colours.dedup();
    (info.width, info.height, colours.len())
}

#[test]
fn every_plot_is_written_from_rows_and_traces() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let rows = rows();
    let baselines: Vec<&str> = MODES[1..].to_vec();
    let st = stats::campaign_stats(&rows, &baselines).unwrap();
    let mut traces = Vec::new();
    for (m, mode) in MODES.iter().enumerate() {
        let path = dir.join(format!("{mode}.mcap"));
        if m < 2 {
            write_trace(&path, 200, 0.2 * (m + 1) as f64);
        }
        traces.push((mode.to_string(), path));
    }
    let cfg = rover_config::LaunchConfig::default();
    let figure = Figure {
        label: "type1 s1, µ = 0.7, replicate 1".to_owned(),
        traces,
        terrain: simulator::Terrain::from_config(&cfg.terrain).ok(),
    };
    let written = write_plots(dir, &rows, &st, &modes(), Some(&figure)).unwrap();
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "fig6_trajectory.png",
            "fig7_slip.png",
            "fig7_rear_slip.png",
            "ratio_by_terrain.png",
            "slip_vs_friction.png",
            "completion_vs_friction.png"
        ]
    );
    for p in &written {
        let (w, h, colours) = png_info(p);
        assert_eq!((w, h), SIZE, "{}", p.display());
        assert!(colours > 20, "{}: {colours} colours", p.display());
    }
}

#[test]
fn plots_without_data_are_skipped() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let st = stats::campaign_stats(&[], &["speed"]).unwrap();
    let figure = Figure {
        label: "nothing".to_owned(),
        traces: vec![("torque".to_owned(), dir.join("missing.mcap"))],
        terrain: None,
    };
    assert!(
        write_plots(dir, &[], &st, &modes(), Some(&figure))
            .unwrap()
            .is_empty()
    );
    assert!(
        write_plots(dir, &[], &st, &modes(), None)
            .unwrap()
            .is_empty()
    );

    // Torque alone: the friction plot, but no pair to compare.
    let rows: Vec<RunRow> = rows().into_iter().filter(|r| r.mode == "torque").collect();
    let written = write_plots(dir, &rows, &st, &modes(), None).unwrap();
    assert_eq!(
        written,
        [
            dir.join("slip_vs_friction.png"),
            dir.join("completion_vs_friction.png")
        ]
    );
}

#[test]
fn single_pairs_span_their_own_ratio() {
    assert_eq!(
        ratio_interval(&[0.5]),
        Some(Interval {
            median: 0.5,
            lo: 0.5,
            hi: 0.5
        })
    );
    let iv = ratio_interval(&[0.2, 0.4, 0.6, 0.8]).unwrap();
    assert!((iv.median - 0.5).abs() < 1e-12);
    assert!(iv.lo >= 0.2 && iv.hi <= 0.8 && iv.lo <= iv.median && iv.median <= iv.hi);
    assert_eq!(ratio_interval(&[]), None);
}

#[test]
fn log_ticks_follow_the_span() {
    assert_eq!(
        Ticked::log(0.002, 2000.0).ticks,
        [0.01, 0.1, 1.0, 10.0, 100.0, 1000.0]
    );
    assert_eq!(
        Ticked::log(0.03, 3.0).ticks,
        [0.05, 0.1, 0.2, 0.5, 1.0, 2.0]
    );
    assert_eq!(Ticked::log(0.18, 1.4).ticks.len(), 7);
    let axis = Ticked::log(0.1, 10.0);
    assert_eq!(axis.map(&1.0, (0, 100)), 50);
    assert_eq!(
        axis.map(&0.0, (0, 100)),
        0,
        "non-positive values sit at the bottom"
    );
}

#[test]
fn tick_labels_are_short() {
    assert_eq!(tick_label(0.30000000000000004), "0.3");
    assert_eq!(tick_label(1.0), "1");
    assert_eq!(tick_label(0.025), "0.025");
    assert_eq!(tick_label(1500.0), "1500");
    assert_eq!(tick_label(0.0), "0");
}
