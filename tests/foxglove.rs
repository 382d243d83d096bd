//! A trace as Foxglove sees it: the well-known channels validate against Foxglove's published
//! schemas, both frame trees reach `world`, the log tells what the supervisor saw, log times
//! play the simulated run at 1× on the real date, and the run's files are attached.

mod common;
#[path = "../recorder/tests/common/python.rs"]
mod python;

use common::{LIMIT, Run, assert_clean, pid_of, signal, wait_for_tick};
use serde_json::Value;
use std::path::Path;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// The independent check (`scripts/check_foxglove_trace.py`, the official Python MCAP reader
/// and `jsonschema`) of a trace's Foxglove channels; `None` when Python, `mcap` or `jsonschema`
/// is missing (a failure with `ROVER_REQUIRE_PYTHON_MCAP=1`).
fn python_check(trace: &Path) -> Option<Value> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let script = root.join("scripts/check_foxglove_trace.py");
    let schemas = root.join("view/foxglove-schemas");
    let out = python::run_python(&[script.as_os_str(), trace.as_os_str(), schemas.as_os_str()])?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    let report: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("the check printed no JSON ({e}): {stderr}"));
    assert!(
        out.status.success(),
        "the check failed: {}",
        report["failures"]
    );
    Some(report)
}

fn utc_now_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

#[test]
fn a_lockstep_trace_opens_in_foxglove_with_scene_log_metadata_and_attachments() {
    let mut run = Run::new("fox_trace");
    let before = utc_now_s();
    let (ok, _, err) = run.run(
        &[
            "terrain.kind=\"type1\"",
            "terrain.seed=3",
            "stack.distance_m=0.5",
        ],
        LIMIT,
    );
    assert!(ok, "{err}");
    assert_clean(&run);
    let trace = recorder::read_trace(&run.mcap()).expect("the trace reads");

    // log_time: the simulated time since the start, on the run's UTC start.
    let truth = trace.messages(shm_types::SIM_TRUTH.name);
    let (first, last) = (truth.first().unwrap(), truth.last().unwrap());
    let span_s = (last.log_time_ns - first.log_time_ns) as f64 * 1e-9;
    let sim_s = last.value["time_s"].as_f64().unwrap() - first.value["time_s"].as_f64().unwrap();
    assert!(
        sim_s > 3.0,
        "a run of several simulated seconds ({sim_s} s)"
    );
    assert!(
        (span_s - sim_s).abs() <= 0.01 * sim_s,
        "log span {span_s} s, simulated {sim_s} s"
    );
    let start_s = first.log_time_ns as f64 * 1e-9;
    assert!(
        start_s >= before - 1.0 && start_s <= utc_now_s(),
        "starts at the run's UTC start"
    );
    // publish_time keeps the producer's monotonic stamp.
    assert_eq!(
        first.publish_time_ns,
        first.value["header"]["stamp_ns"].as_u64().unwrap()
    );

    // The run's provenance.
    let meta = trace.metadata(recorder::RUN_METADATA).expect("rover.run");
    for key in [
        "version",
        "git_commit",
        "host",
        "command_line",
        "start_utc",
        "launch_toml",
    ] {
        assert!(
            meta.get(key).is_some_and(|v| !v.is_empty()),
            "rover.run has no {key}"
        );
    }
    assert!(
        meta["command_line"].contains("launch"),
        "{}",
        meta["command_line"]
    );

    // The log: every process at the first tick, the simulator's end and the run's outcome.
    let log: Vec<&Value> = trace.messages("log").iter().map(|m| &m.value).collect();
    for p in ["simulator", "controller", "motor-driver", "recorder"] {
        assert!(
            log.iter()
                .any(|l| l["name"] == p && l["message"].as_str().unwrap().contains("running")),
            "{p} is not in the log: {log:?}"
        );
    }
    assert!(
        log.iter()
            .any(|l| l["name"] == "run" && l["message"] == "finished"),
        "{log:?}"
    );

    check_layout(&trace);

    if let Some((_, error)) = python::python_reader(&run.mcap()) {
        assert_eq!(
            error, None,
            "the official reader reads the trace to its end"
        );
    }
    let Some(report) = python_check(&run.mcap()) else {
        return;
    };
    for topic in [
        "viz/tf",
        "viz/tf_estimated",
        "viz/forces",
        "viz/scene",
        "log",
    ] {
        assert!(
            report["messages"][topic].as_u64() > Some(0),
            "{topic}: {}",
            report["messages"]
        );
    }
    // 50 Hz of a 100 Hz run: every other tick.
    let tf = report["messages"]["viz/tf"].as_u64().unwrap();
    assert!(
        tf.abs_diff(truth.len() as u64 / 2) <= 1,
        "{tf} frame trees for {} ticks",
        truth.len()
    );
    let frames = report["frames"]["viz/tf"].as_array().unwrap();
    assert_eq!(
        frames.len(),
        10,
        "body, fork, two bogies, six wheels: {frames:?}"
    );
    let names: Vec<&str> = report["attachments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["launch.toml", "summary.json", "terrain.png"]);
}

#[test]
fn a_killed_controller_shows_up_in_the_traces_log_as_an_exit_and_a_restart() {
    let mut run = Run::new("fox_kill");
    run.spawn(&["stack.distance_m=0.6"]);
    let start = Instant::now();
    let pid = pid_of(&run, "controller", start);
    wait_for_tick(&run, 200, start);
    signal(pid, libc::SIGKILL);
    let (ok, _, err) = run.wait(LIMIT);
    assert!(ok, "{err}");
    assert_clean(&run);
    let trace = recorder::read_trace(&run.mcap()).expect("the trace reads");
    let log = trace.messages("log");
    let said = |needle: &str| {
        log.iter().find(|m| {
            m.value["name"] == "controller" && m.value["message"].as_str().unwrap().contains(needle)
        })
    };
    let exited = said("exited (signal 9); restarting").unwrap_or_else(|| panic!("{log:?}"));
    let restarted = said("restarted (pid").unwrap_or_else(|| panic!("{log:?}"));
    assert_eq!(
        exited.value["level"], 3,
        "an exit that is restarted is a warning"
    );
    assert!(restarted.log_time_ns >= exited.log_time_ns);
    // On the run's timeline: at the kill at tick ≥ 200 (2 s), before the end. The launcher
    // stamps an entry with the newest tick it has seen, which in lockstep trails the simulator
    // by the ticks of its 10 ms look (two or three at twenty times real time): ten ticks of
    // slack.
    let truth = trace.messages(shm_types::SIM_TRUTH.name);
    let t0 = truth.first().unwrap().log_time_ns;
    let at_s = (exited.log_time_ns - t0) as f64 * 1e-9;
    assert!(
        at_s >= 1.9,
        "the exit is logged at {at_s} s, before the kill"
    );
    assert!(exited.log_time_ns <= truth.last().unwrap().log_time_ns);
}

#[test]
fn at_1_khz_with_the_3d_channels_every_tick_the_trace_loses_no_sample() {
    let mut run = Run::new("fox_1khz");
    let sets = [
        "stack.control_hz=1000",
        "stack.physics_hz=1000",
        "recorder.scene_hz=1000",
        "stack.distance_m=0.3",
    ];
    let (ok, _, err) = run.run(&sets, LIMIT);
    assert!(ok, "{err}");
    let summary = run.summary();
    assert_eq!(summary["trace_gaps"], serde_json::json!({}), "{summary}");
    let trace = recorder::read_trace(&run.mcap()).expect("the trace reads");
    let ticks = trace.messages(shm_types::SIM_TRUTH.name).len();
    assert!(ticks > 3000, "{ticks} ticks");
    for topic in shm_types::ALL_TOPICS {
        let r = trace.check_ticks(topic.name);
        assert_eq!(
            (r.missing, r.count),
            (0, ticks),
            "{}: gaps {:?}",
            topic.name,
            r.gaps
        );
    }
    for topic in ["viz/tf", "viz/forces"] {
        assert_eq!(trace.messages(topic).len(), ticks, "{topic}: one per tick");
    }
}

/// Every panel of `docs/foxglove/rover-layout.json` is placed, and every message path it plots
/// (`"topic".field[index]`) names a channel of `trace` and a field its messages carry.
fn check_layout(trace: &recorder::Trace) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/foxglove/rover-layout.json");
    let layout: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let panels = layout["configById"].as_object().unwrap();
    let placed = layout["layout"].to_string();
    let mut checked = 0;
    for (id, config) in panels {
        assert!(
            placed.contains(&format!("\"{id}\"")),
            "panel {id} is not in the layout"
        );
        let topic_of = |v: &str| v.split('"').nth(1).map(str::to_string);
        if let Some(t) = config["topicToRender"].as_str() {
            assert!(!trace.messages(t).is_empty(), "{id}: no messages on {t}");
        }
        for p in config["paths"].as_array().into_iter().flatten() {
            let value = p["value"].as_str().unwrap();
            let topic = topic_of(value).unwrap_or_else(|| panic!("{id}: {value} names no topic"));
            let message = &trace
                .messages(&topic)
                .last()
                .unwrap_or_else(|| panic!("{id}: no {topic}"))
                .value;
            let fields = value.rsplit('"').next().unwrap().trim_start_matches('.');
            let mut at = message;
            for part in fields.split('.') {
                let (name, index) = match part.split_once('[') {
                    Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().unwrap())),
                    None => (part, None),
                };
                at = &at[name];
                if let Some(i) = index {
                    at = &at[i];
                }
            }
            assert!(
                !at.is_null(),
                "{id}: {value} is not in the messages of {topic}"
            );
            checked += 1;
        }
    }
    assert!(checked >= 20, "{checked} plotted paths");
}
