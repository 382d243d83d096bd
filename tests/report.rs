//! `rover report` on traces of real whole-stack runs (0.3 m on flat ground, each test with its
//! own prefix and directory): text without debug formatting, JSON that agrees with the trace,
//! one CSV per stack topic with units, valid PNG figures, two runs overlaid, a closed standard
//! output, files never replaced without `--force`, and channels that are not the stack's
//! topics listed and left alone.

mod common;

use common::{LIMIT, Run, TempDir, rover};
use shm_types::{ALL_TOPICS, SIM_TRUTH, WHEEL_NAMES};
use std::path::{Path, PathBuf};
use std::process::Output;

/// A finished 0.3 m run on flat ground under `mode`, named `name`.
fn flat_run(name: &str, mode: &str) -> Run {
    let mut run = Run::new(name);
    let mode = format!("controller.mode={mode}");
    let (ok, out, err) = run.run(&["stack.distance_m=0.3", &mode], LIMIT);
    assert!(ok, "launch failed\nstdout:\n{out}\nstderr:\n{err}");
    run
}

/// `rover report ARGS` from the repository's root.
fn report(args: &[&std::ffi::OsStr]) -> Output {
    let out = rover()
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .arg("report")
        .args(args)
        .output()
        .expect("run rover report");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    out
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// S of the last `sim/truth` sample, read from the trace without the report.
fn last_total_slip(trace: &Path) -> f64 {
    let t = recorder::read_trace(trace).expect("the trace reads");
    let last = t
        .messages(SIM_TRUTH.name)
        .last()
        .expect("a sim/truth sample");
    (0..WHEEL_NAMES.len())
        .map(|i| {
            last.value["wheel_slip_total_m"][i]
                .as_f64()
                .expect("finite slip")
        })
        .sum()
}

#[test]
fn text_report_has_no_debug_formatting() {
    let run = flat_run("report_text", "torque");
    let out = report(&[run.mcap().as_os_str()]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    for bad in ["Some(", "None", "{\"", "[", "\":"] {
        assert!(!stdout.contains(bad), "`{bad}` in:\n{stdout}");
    }
    for want in [
        ": complete",
        "ticks 0..",
        "optimiser status per tick:  optimal",
        "torque control",
        "slip S:",
        "right_rear",
        "per hop",
        "motor-driver → simulator (next tick)",
    ] {
        assert!(stdout.contains(want), "no `{want}` in:\n{stdout}");
    }
}

#[test]
fn json_report_agrees_with_the_trace() {
    let run = flat_run("report_json", "torque");
    let out = report(&[run.mcap().as_os_str(), "--json".as_ref()]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    assert_eq!(v["path"], run.mcap().display().to_string());
    assert_eq!(v["trace_status"], "complete");
    assert_eq!(v["run"]["controller_mode"], "torque");
    let total = v["slip"]["total_slip_m"].as_f64().expect("total_slip_m");
    let expected = last_total_slip(&run.mcap());
    assert!(
        (total - expected).abs() <= 1e-12 * expected.abs().max(1.0),
        "report {total}, trace {expected}"
    );
    let wheels: f64 = WHEEL_NAMES
        .iter()
        .map(|w| v["slip"]["wheel_slip_m"][w].as_f64().expect("wheel slip"))
        .sum();
    assert!((wheels - total).abs() < 1e-12, "{wheels} vs {total}");
    let trace = recorder::read_trace(&run.mcap()).unwrap();
    let topics = v["topics"].as_array().expect("topics");
    assert_eq!(topics.len(), ALL_TOPICS.len());
    for (t, topic) in topics.iter().zip(ALL_TOPICS) {
        assert_eq!(t["topic"], topic.name);
        assert_eq!(
            t["messages"].as_u64(),
            Some(trace.messages(topic.name).len() as u64),
            "{t}"
        );
    }
    let solve = &v["optimiser"]["solve_time_us"];
    for k in ["p50", "p99", "max"] {
        assert!(solve[k].as_f64().is_some_and(|x| x > 0.0), "{solve}");
    }
    assert!(
        v["optimiser"]["status_ticks"]["optimal"].as_u64() > Some(0),
        "{v}"
    );
    assert_eq!(v["latency"]["hops"].as_array().map(Vec::len), Some(6));
    assert!(
        v["traction"].is_null(),
        "no traction section for torque control"
    );
}

#[test]
fn a_traction_run_reports_its_decisions() {
    let run = flat_run("report_traction", "traction");
    let out = report(&[run.mcap().as_os_str(), "--json".as_ref()]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    let t = &v["traction"];
    let trace = recorder::read_trace(&run.mcap()).unwrap();
    let cmds = trace.messages(shm_types::WHEEL_CMD.name);
    assert_eq!(t["ticks"].as_u64(), Some(cmds.len() as u64), "{t}");
    for w in WHEEL_NAMES {
        let mu = t["mu_hat_final"][w].as_f64().expect("µ̂ per wheel");
        assert!(mu > 0.0 && mu <= 5.0, "{w}: {mu}");
        assert!(t["spin_limited_wheel_ticks"][w].as_u64().is_some(), "{t}");
    }
    let min = t["setpoint_scale_min"].as_f64().expect("a set-point scale");
    assert!(min > 0.0 && min <= 1.0, "{min}");
    assert_eq!(
        t["recoveries"].as_u64(),
        Some(0),
        "flat ground: never stuck"
    );
    let out = report(&[run.mcap().as_os_str()]);
    let stdout = text(&out.stdout);
    for want in [
        "traction control",
        "traction spin:",
        "traction capped per wheel:",
        "traction µ estimate at end:",
        "traction set-point:",
        "traction recoveries:",
        " 0 started;",
    ] {
        assert!(stdout.contains(want), "no `{want}` in:\n{stdout}");
    }
}

/// The CSV files in `dir`, by name.
fn csv_files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn csv_has_one_file_per_topic_with_units_and_a_row_per_message() {
    let run = flat_run("report_csv", "torque");
    let dir = TempDir::new("report-csv");
    let out_dir = dir.join("csv");
    let out = report(&[
        run.mcap().as_os_str(),
        "--csv".as_ref(),
        out_dir.as_os_str(),
    ]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    let mut expected: Vec<String> = ALL_TOPICS
        .iter()
        .map(|t| format!("{}.csv", t.name.replace('/', "_")))
        .collect();
    expected.sort();
    assert_eq!(csv_files(&out_dir), expected, "only the stack's topics");
    let trace = recorder::read_trace(&run.mcap()).unwrap();
    for topic in ALL_TOPICS {
        let path = out_dir.join(format!("{}.csv", topic.name.replace('/', "_")));
        assert!(stdout.contains(&path.display().to_string()), "{stdout}");
        let content = std::fs::read_to_string(&path).unwrap();
        let mut lines = content.lines();
        let header: Vec<&str> = lines.next().expect("a heading").split(',').collect();
        assert_eq!(
            &header[..2],
            ["tick", "stamp_ns (ns)"],
            "{}",
            path.display()
        );
        let rows: Vec<&str> = lines.collect();
        assert_eq!(
            rows.len(),
            trace.messages(topic.name).len(),
            "{}",
            path.display()
        );
        let ticks: Vec<u64> = rows
            .iter()
            .map(|r| r.split(',').next().unwrap().parse().expect("a tick"))
            .collect();
        assert!(ticks.windows(2).all(|w| w[0] <= w[1]), "tick order");
        assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
    }
    let truth = std::fs::read_to_string(out_dir.join("sim_truth.csv")).unwrap();
    let header = truth.lines().next().unwrap();
    for column in [
        "wheel_slip_total_m.front (m)",
        "wheel_slip_total_m.rear (m)",
        "normal_n.left_rear (N)",
        "applied_torque_nm.right_front (N·m)",
        "velocity_mps.0 (m/s)",
        "wheel_center_m.front.2 (m)",
        "time_s (s)",
        "motor_energy_j (J)",
        "end",
    ] {
        assert!(
            header.split(',').any(|h| h == column),
            "no `{column}` in {header}"
        );
    }
    let torques = std::fs::read_to_string(out_dir.join("rover_torques.csv")).unwrap();
    let header: Vec<&str> = torques.lines().next().unwrap().split(',').collect();
    let status = header
        .iter()
        .position(|h| *h == "status")
        .expect("status column");
    let row = torques.lines().nth(1).unwrap();
    assert_eq!(row.split(',').nth(status), Some("Optimal"), "enums as text");
}

#[test]
fn output_files_are_not_replaced_without_force() {
    let run = flat_run("report_force", "torque");
    let dir = TempDir::new("report-force");
    let (csv, plot) = (dir.join("csv"), dir.join("plot"));
    let args = |extra: &[&str]| {
        let mut a: Vec<std::ffi::OsString> =
            vec![run.mcap().into(), "--csv".into(), csv.clone().into()];
        a.extend(extra.iter().map(Into::into));
        a
    };
    let run_with = |a: Vec<std::ffi::OsString>| {
        let refs: Vec<&std::ffi::OsStr> = a.iter().map(|s| s.as_os_str()).collect();
        report(&refs)
    };
    assert_eq!(run_with(args(&[])).status.code(), Some(0));
    let state = csv.join("rover_state.csv");
    std::fs::write(&state, "kept\n").unwrap();
    let again = run_with(args(&[]));
    let err = text(&again.stderr);
    assert_eq!(again.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--force") && err.contains("exists already"),
        "{err}"
    );
    assert!(again.stdout.is_empty(), "refused before printing anything");
    assert_eq!(std::fs::read_to_string(&state).unwrap(), "kept\n");
    assert_eq!(run_with(args(&["--force"])).status.code(), Some(0));
    assert_ne!(std::fs::read_to_string(&state).unwrap(), "kept\n");

    // The same for the figures.
    let plots = |extra: &[&str]| {
        let mut a: Vec<std::ffi::OsString> =
            vec![run.mcap().into(), "--plot".into(), plot.clone().into()];
        a.extend(extra.iter().map(Into::into));
        run_with(a)
    };
    assert_eq!(plots(&[]).status.code(), Some(0));
    let fig = plot.join("fig6_trajectory.png");
    std::fs::write(&fig, "kept").unwrap();
    assert_eq!(plots(&[]).status.code(), Some(1));
    assert_eq!(std::fs::read_to_string(&fig).unwrap(), "kept");
    assert_eq!(plots(&["--force"]).status.code(), Some(0));
    assert_eq!(png_info(&fig).0, 1000);
}

/// (width, height, distinct colours) of a PNG file.
fn png_info(path: &Path) -> (u32, u32, usize) {
    let (w, h, pixels) = png_pixels(path);
    let mut colours = pixels.clone();
    colours.sort_unstable();
    colours.dedup();
    (w, h, colours.len())
}

/// (width, height, every pixel's RGB) of a PNG file.
fn png_pixels(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    let pixels = buf[..info.buffer_size()]
        .chunks(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width, info.height, pixels)
}

/// The figures of `--plot` and their sizes.
const FIGURES: [(&str, (u32, u32)); 6] = [
    ("fig6_trajectory.png", (1000, 600)),
    ("fig7_slip.png", (1000, 600)),
    ("fig7_wheel_slip.png", (1400, 820)),
    ("fig9_forces.png", (1400, 820)),
    ("mu_required.png", (1000, 600)),
    ("latency_hops.png", (1400, 820)),
];

/// Every figure in `dir` decodes at its size and is not blank; returns their paths.
fn assert_figures(dir: &Path, stdout: &str) -> Vec<PathBuf> {
    FIGURES
        .iter()
        .map(|(name, size)| {
            let path = dir.join(name);
            assert!(
                stdout.contains(&path.display().to_string()),
                "{name}:\n{stdout}"
            );
            let (w, h, colours) = png_info(&path);
            assert_eq!((w, h), *size, "{}", path.display());
            assert!(
                colours > 50,
                "{} looks blank: {colours} colours",
                path.display()
            );
            path
        })
        .collect()
}

#[test]
fn plots_are_valid_pngs() {
    let run = flat_run("report_plot", "torque");
    let dir = TempDir::new("report-plot");
    let out = report(&[
        run.mcap().as_os_str(),
        "--plot".as_ref(),
        dir.join("fig").as_os_str(),
    ]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    assert_figures(&dir.join("fig"), &stdout);
}

/// The colour of the first and the second mode of a figure (the campaign's palette).
const FIRST: [u8; 3] = [31, 119, 180];
const SECOND: [u8; 3] = [255, 127, 14];

#[test]
fn two_traces_overlay_in_every_figure() {
    let torque = flat_run("report_overlay_t", "torque");
    let speed = flat_run("report_overlay_s", "speed");
    let dir = TempDir::new("report-overlay");
    let fig = dir.join("fig");
    let out = report(&[
        torque.mcap().as_os_str(),
        speed.mcap().as_os_str(),
        "--plot".as_ref(),
        fig.as_os_str(),
    ]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    assert_eq!(stdout.matches(": complete").count(), 2, "{stdout}");
    for path in assert_figures(&fig, &stdout) {
        let (_, _, pixels) = png_pixels(&path);
        for (mode, c) in [("torque", FIRST), ("speed", SECOND)] {
            assert!(pixels.contains(&c), "{}: no {mode} line", path.display());
        }
    }
    let json = report(&[
        torque.mcap().as_os_str(),
        speed.mcap().as_os_str(),
        "--json".as_ref(),
    ]);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).expect("JSON");
    let runs = v.as_array().expect("an array for two traces");
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[0]["path"], torque.mcap().display().to_string());
    assert_eq!(runs[1]["path"], speed.mcap().display().to_string());
    assert_eq!(runs[1]["run"]["controller_mode"], "speed");
    let expected = last_total_slip(&speed.mcap());
    assert!((runs[1]["slip"]["total_slip_m"].as_f64().unwrap() - expected).abs() < 1e-12);
}

#[test]
fn a_closed_stdout_ends_the_report_quietly() {
    use std::os::fd::FromRawFd;
    let run = flat_run("report_closed", "torque");
    let dir = TempDir::new("report-closed");
    for args in [
        vec!["--json".to_owned()],
        vec![],
        vec!["--csv".to_owned(), dir.join("csv").display().to_string()],
    ] {
        let mut fds = [0; 2];
        // SAFETY: `fds` has room for the two descriptors pipe2 writes.
        assert_eq!(unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) }, 0);
        // SAFETY: both descriptors are fresh and owned by these files from here on.
        let (reader, writer) = unsafe {
            (
                std::fs::File::from_raw_fd(fds[0]),
                std::fs::File::from_raw_fd(fds[1]),
            )
        };
        // Closed before the report starts: its every write meets a closed pipe.
        drop(reader);
        let out = rover()
            .arg("report")
            .arg(run.mcap())
            .args(&args)
            .stdout(std::process::Stdio::from(writer))
            .stderr(std::process::Stdio::piped())
            .output()
            .unwrap();
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        assert!(
            !err.contains("panicked") && !err.contains("failed printing"),
            "{err}"
        );
    }
    assert_eq!(
        csv_files(&dir.join("csv")).len(),
        ALL_TOPICS.len(),
        "written all the same"
    );
}

/// A foreign channel's payload: no header, no tick.
#[derive(serde::Serialize, schemars::JsonSchema)]
struct FrameTransform {
    parent_frame_id: String,
    child_frame_id: String,
    translation: [f64; 3],
}

#[test]
fn channels_that_are_not_stack_topics_are_listed_and_left_out() {
    use recorder::{McapRecorder, samples};
    let dir = TempDir::new("report-foreign");
    let trace = dir.join("foreign.mcap");
    let mut rec = McapRecorder::create(&trace, rover_config::Compression::Zstd, 64).unwrap();
    let truth = rec
        .add_topic::<shm_types::SimTruth>(SIM_TRUTH.name)
        .unwrap();
    let tf = rec
        .add_topic_named::<FrameTransform>("viz/tf", "foxglove.FrameTransform")
        .unwrap();
    for k in 0..20u64 {
        let t = 1_000 + k * 10_000_000;
        rec.write(truth, t, t, k as u32, &samples::sim_truth(k))
            .unwrap();
        let frame = FrameTransform {
            parent_frame_id: "world".into(),
            child_frame_id: "body, \"base\"".into(),
            translation: [k as f64, 0.0, 0.1],
        };
        rec.write(tf, t + 1, t, k as u32, &frame).unwrap();
    }
    rec.finish().unwrap();
    let csv = dir.join("csv");
    let out = report(&[trace.as_os_str(), "--csv".as_ref(), csv.as_os_str()]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    assert!(
        stdout.contains("other channels (not analysed):"),
        "{stdout}"
    );
    assert!(
        stdout.contains("viz/tf") && stdout.contains("foxglove.FrameTransform"),
        "{stdout}"
    );
    assert_eq!(csv_files(&csv), ["sim_truth.csv"]);
    let json = report(&[trace.as_os_str(), "--json".as_ref()]);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(v["other_channels"][0]["topic"], "viz/tf");
    assert_eq!(v["other_channels"][0]["messages"], 20);
    let plot = report(&[
        trace.as_os_str(),
        "--plot".as_ref(),
        dir.join("fig").as_os_str(),
    ]);
    assert_eq!(plot.status.code(), Some(0), "{}", text(&plot.stderr));
}
