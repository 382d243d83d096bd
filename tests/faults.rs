//! Fault isolation of the whole stack: processes killed, stopped or gone for good at any moment,
//! and what the rover, the trace and the run's outcome do about it. Each test has its own
//! service prefix and directory, and fires its fault at a tick of the run (not a wall time), so
//! it lands at the same point however loaded the machine is.

mod common;
#[path = "../recorder/tests/common/python.rs"]
mod python;

use common::{LIMIT, Run, TempDir, assert_clean, f64s, pid_of, signal, wait_for_tick};
use recorder::invariants;
use std::time::{Duration, Instant};

/// The lockstep timeout of these runs: a tick without its command costs the simulator 4 × 20 ms.
const FAST_TIMEOUT: &str = "stack.lockstep_timeout_ms=20";

/// How far the rover may roll against the commanded direction under any fault (m).
const MAX_BACKWARD_M: f64 = 0.005;

fn trace(run: &Run) -> recorder::Trace {
    let t = recorder::read_trace(&run.mcap()).expect("the trace is readable");
    assert!(t.damage.is_none(), "damaged trace: {:?}", t.damage);
    assert!(t.complete, "the trace has no footer");
    t
}

/// Every topic of `t` holds every tick from 0 to `last` (or to the tick before: the last
/// tick's command may be cut off), once each.
fn assert_whole(t: &recorder::Trace, last: u64) {
    for topic in shm_types::ALL_TOPICS {
        let r = t.check_ticks(topic.name);
        assert!(
            r.first == Some(0) && r.is_contiguous() && r.duplicates.is_empty(),
            "{}: {r:?}",
            topic.name
        );
        assert!(
            r.last.is_some_and(|l| l + 1 >= last),
            "{} ends at {:?}, the run at {last}",
            topic.name,
            r.last
        );
    }
    // Each recorder that finished its segment wrote its count of drops for every topic (the
    // ticks themselves are checked above).
    let counts: Vec<&std::collections::BTreeMap<String, String>> = t
        .metadata
        .iter()
        .filter(|m| m.name == recorder::RECORDER_METADATA)
        .map(|m| &m.entries)
        .collect();
    assert!(!counts.is_empty(), "no recorder counted its drops");
    for c in counts {
        assert_eq!(c.len(), shm_types::ALL_TOPICS.len(), "{c:?}");
        assert!(c.values().all(|n| n.parse::<u64>().is_ok()), "{c:?}");
    }
}

/// SIGKILLs the named processes of `run` together once the simulator has reached `tick`.
fn kill_at(run: &Run, names: &[&str], tick: u64, start: Instant) {
    let pids: Vec<u64> = names.iter().map(|n| pid_of(run, n, start)).collect();
    wait_for_tick(run, tick, start);
    for pid in pids {
        signal(pid, libc::SIGKILL);
    }
}

#[test]
fn restarted_estimator_and_driver_never_drive_the_rover_backwards() {
    // Both die while the rover drives at 0.1 m/s: the simulator's watchdog brakes it, the new
    // driver starts braked, the new estimator is not valid until the braked rover is steady,
    // and only then does the rover drive on, to the end of the run.
    let mut run = Run::new("est_drv");
    run.spawn(&["stack.distance_m=2.0", FAST_TIMEOUT]);
    let start = Instant::now();
    kill_at(&run, &["estimator", "motor-driver"], 300, start);
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "{out}\n{err}");
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{s}");
    assert_eq!(s["restarts_by_process"]["estimator"], 1);
    assert_eq!(s["restarts_by_process"]["motor-driver"], 1);
    let end = f64s(&s["final_position_m"]);
    assert!(end[0] > 1.99, "finished at x = {}", end[0]);

    let t = trace(&run);
    let back = invariants::backward_excursion_m(&t, false);
    assert!(back < MAX_BACKWARD_M, "rolled back {back} m");
    let top = invariants::max_speed_mps(&t);
    assert!(top < 0.15, "reached {top} m/s");
    assert!(invariants::armed_without_fresh_command(&t, 2).is_empty());
    // The new estimator was not valid at once, and nothing drove on it meanwhile. Its samples
    // are taken by incarnation: the recorder may read the dead incarnation's last samples
    // after the new one's first.
    let states = t.messages("rover/state");
    let first = &states[0].value["header"]["incarnation"];
    let second = &states
        .iter()
        .find(|m| &m.value["header"]["incarnation"] != first)
        .expect("a second estimator incarnation")
        .value["header"]["incarnation"];
    let new: Vec<_> = states
        .iter()
        .filter(|m| &m.value["header"]["incarnation"] == second)
        .collect();
    let settle = new
        .iter()
        .take_while(|m| m.value["status"] == "Initialising")
        .count();
    let head: Vec<String> = new
        .iter()
        .take(12)
        .map(|m| format!("{} {}", m.value["header"]["tick"], m.value["status"]))
        .collect();
    // `estimator.settle_samples` = 10: the tenth steady sample is the first valid one.
    assert!(settle + 1 >= 10, "valid after {settle} samples: {head:?}");
    let held: Vec<u64> = new[..settle]
        .iter()
        .map(|m| m.value["header"]["tick"].as_u64().unwrap())
        .collect();
    for m in t.messages("rover/wheel_cmd") {
        let tick = m.value["header"]["tick"].as_u64().unwrap();
        if held.contains(&tick) {
            assert_eq!(m.value["status"], "Hold", "tick {tick}: {}", m.value);
        }
    }
    assert_clean(&run);
}

#[test]
fn a_restarted_driver_holds_the_rover_on_a_slope_while_the_estimator_is_gone_for_good() {
    // The estimator dies for good (not required, never restarted): the driver brakes. Then the
    // driver dies and restarts: it starts in its safe state, so the amplifiers keep braking
    // and the rover stays where it stopped, on a 10° slope, until the run's time is up.
    let mut run = Run::new("slope_drv");
    run.spawn(&[
        "terrain.kind=slope",
        "terrain.slope_deg=10",
        "stack.distance_m=0",
        "stack.duration_s=3",
        FAST_TIMEOUT,
        "process.estimator.restart=\"never\"",
        "process.estimator.required=false",
    ]);
    let start = Instant::now();
    kill_at(&run, &["estimator"], 100, start);
    kill_at(&run, &["motor-driver"], 130, start);
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "{out}\n{err}");
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{s}");
    assert_eq!(s["restarts_by_process"]["motor-driver"], 1);
    let t = trace(&run);
    let motors = t.messages("rover/hw/motors");
    let first_inc = &motors[0].value["header"]["incarnation"];
    let new: Vec<_> = motors
        .iter()
        .filter(|m| &m.value["header"]["incarnation"] != first_inc)
        .collect();
    assert!(!new.is_empty(), "no output of the restarted driver");
    assert!(
        new.iter().all(|m| m.value["state"] == "SafeBrake"),
        "the restarted driver left its safe state without a valid estimate"
    );
    // It never rolled back, and from the restarted driver's first output to the end it held
    // where it had stopped.
    let back = invariants::backward_excursion_m(&t, false);
    assert!(back < MAX_BACKWARD_M, "rolled back {back} m on the slope");
    let truth = t.messages("sim/truth");
    let at = |m: &recorder::TraceMessage| f64s(&m.value["position_m"]);
    let restart_tick = new[0].value["header"]["tick"].as_u64().unwrap();
    let from = truth
        .iter()
        .find(|m| m.value["header"]["tick"].as_u64() == Some(restart_tick))
        .expect("the restart's tick");
    let (a, b) = (at(from), at(truth.last().unwrap()));
    let moved = ((a[0] - b[0]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    assert!(moved < MAX_BACKWARD_M, "rolled {moved} m on the slope");
    assert_clean(&run);
}

#[test]
fn a_restarted_real_time_sensor_continues_the_tick_count_and_the_driver_rearms() {
    let mut run = Run::new("rt_sensor");
    run.spawn(&["stack.mode=\"realtime\"", "stack.distance_m=0.6"]);
    let start = Instant::now();
    kill_at(&run, &["sensor"], 300, start);
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "{out}\n{err}");
    let t = trace(&run);
    let ticks = t.ticks("rover/sensors");
    assert!(
        ticks.windows(2).all(|w| w[1] > w[0]),
        "the sensor's ticks went back or repeated"
    );
    let gap = ticks.windows(2).map(|w| w[1] - w[0]).max().expect("ticks");
    assert!(gap > 1, "the kill left no gap");
    // The driver is armed again once the estimator has settled on the new samples: sooner than
    // the run had lasted at the kill (tick 300), where a restart of the count from 0 kept it
    // braked for as long as the run had lasted. (Quiet, it takes the estimator's 10 settle
    // samples plus rearm_ticks and a few; a loaded machine slows the braked rover's settling.)
    let resumed = ticks.windows(2).find(|w| w[1] - w[0] == gap).unwrap()[1];
    let rearmed = t
        .messages("rover/hw/motors")
        .iter()
        .map(|m| {
            (
                m.value["header"]["tick"].as_u64().unwrap(),
                &m.value["state"],
            )
        })
        .find(|(k, st)| *k >= resumed && *st == "Armed")
        .map(|(k, _)| k)
        .expect("the driver re-armed");
    let samples = ticks
        .iter()
        .filter(|&&k| k > resumed && k <= rearmed)
        .count();
    eprintln!("re-armed {samples} sensor samples after the sensor's first new tick");
    assert!(
        rearmed - resumed < 300,
        "re-armed {samples} sensor samples ({} ticks) after the sensor's first new tick",
        rearmed - resumed
    );
    assert_eq!(run.summary()["outcome"], "finished");
    assert_clean(&run);
}

#[test]
fn a_process_out_of_restarts_ends_the_run_aborted() {
    let mut run = Run::new("no_restarts");
    run.spawn(&[
        "stack.distance_m=5.0",
        FAST_TIMEOUT,
        "process.controller.max_restarts=0",
    ]);
    let start = Instant::now();
    kill_at(&run, &["controller"], 200, start);
    let killed = Instant::now();
    let (ok, out, err) = run.wait(LIMIT);
    // Bounded generously for a loaded machine; without the rule the run went on for ever.
    assert!(
        killed.elapsed() < Duration::from_secs(10),
        "the run went on {:?} after the kill",
        killed.elapsed()
    );
    assert!(!ok, "a run without its controller exited 0\n{out}");
    let s = run.summary();
    assert_eq!(s["outcome"], "aborted", "{s}");
    let why = s["outcome_reason"].as_str().unwrap();
    assert!(
        why.contains("controller") && why.contains("out of restarts"),
        "{why}"
    );
    assert!(err.contains("controller"), "{err}");
    assert_clean(&run);
}

#[test]
fn a_hung_process_is_killed_and_restarted_and_a_brief_stop_is_waited_out() {
    let mut run = Run::new("hang");
    // Long enough for the replacement: without an optimiser the lockstep chain drives on
    // degraded at full speed rather than waiting for it.
    run.spawn(&[
        "stack.distance_m=0",
        "stack.duration_s=40",
        FAST_TIMEOUT,
        "process.optimiser.hang_timeout_ms=400",
    ]);
    let start = Instant::now();
    // The controller stops for 150 ms, shorter than its hang timeout: it is waited out.
    let ctl = pid_of(&run, "controller", start);
    wait_for_tick(&run, 200, start);
    signal(ctl, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(150));
    signal(ctl, libc::SIGCONT);
    // The optimiser stops for good: after 400 ms without progress it is killed and restarted.
    let opt = pid_of(&run, "optimiser", start);
    wait_for_tick(&run, 400, start);
    signal(opt, libc::SIGSTOP);
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "{out}\n{err}");
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{s}");
    assert_eq!(s["restarts_by_process"]["optimiser"], 1, "{s}");
    assert_eq!(s["restarts_by_process"]["controller"], 0, "{s}");
    let events = s["events"].as_array().unwrap();
    assert!(
        events
            .iter()
            .any(|e| e["process"] == "optimiser" && e["event"] == "hung"),
        "{events:?}"
    );
    let t = trace(&run);
    assert!(invariants::armed_without_fresh_command(&t, 2).is_empty());
    assert!(invariants::backward_excursion_m(&t, false) < MAX_BACKWARD_M);
    assert_clean(&run);
}

#[test]
fn a_deadlocked_and_a_spinning_process_are_killed_as_hung_and_the_summary_says_which() {
    // The fault injection of the runtime's heartbeat: the first incarnation blocks on a futex
    // for ever, or spins, at its 300th beat; its successor runs normally.
    for (process, how, why) in [
        ("controller", "block", "stopped or blocked"),
        ("estimator", "spin", "spinning"),
    ] {
        let mut run = Run::new(&format!("hang_{how}"));
        let spec = format!("{process}:{how}:300");
        let timeout = format!("process.{process}.hang_timeout_ms=400");
        run.spawn_with_env(
            &["stack.distance_m=0.6", FAST_TIMEOUT, &timeout],
            &[("ROVER_FAULT_HANG", &spec)],
        );
        let (ok, out, err) = run.wait(LIMIT);
        assert!(ok, "{out}\n{err}");
        let s = run.summary();
        assert_eq!(s["outcome"], "finished", "{s}");
        assert_eq!(s["restarts_by_process"][process], 1, "{s}");
        let events = s["events"].as_array().unwrap();
        let hung: Vec<&serde_json::Value> = events
            .iter()
            .filter(|e| e["process"] == process && e["event"] == "hung")
            .collect();
        assert_eq!(hung.len(), 1, "{events:?}");
        let detail = hung[0]["detail"].as_str().unwrap();
        assert!(detail.contains(why), "{detail}");
        // Killed once silent past its limit, not before.
        let ms: f64 = detail
            .split(", ")
            .nth(1)
            .and_then(|d| d.strip_suffix(" ms"))
            .and_then(|d| d.parse().ok())
            .unwrap_or_else(|| panic!("{detail}"));
        assert!(ms >= 400.0, "{detail}");
        assert_eq!(s["restarts"], 1, "only the hung process restarts: {s}");
        let t = trace(&run);
        assert!(invariants::armed_without_fresh_command(&t, 2).is_empty());
        assert_clean(&run);
    }
}

#[test]
fn interrupting_the_launcher_leaves_a_whole_trace_up_to_the_last_tick() {
    let mut run = Run::new("sigint");
    run.spawn(&["stack.distance_m=20.0"]);
    let start = Instant::now();
    wait_for_tick(&run, 3000, start);
    run.signal_launcher(libc::SIGINT);
    let (ok, _, err) = run.wait(LIMIT);
    assert!(!ok, "an interrupted run exited 0");
    assert!(err.contains("interrupted"), "{err}");
    let s = run.summary();
    assert_eq!(s["outcome"], "interrupted");
    let t = trace(&run);
    let last = t.ticks("sim/truth").last().copied().expect("ticks");
    assert!(last >= 3000);
    assert_whole(&t, last);
    assert_clean(&run);
}

#[test]
fn a_run_that_leaves_the_terrain_has_fallen_off_and_exits_non_zero() {
    let dir = TempDir::new("fell");
    let file = dir.join("short.csv");
    std::fs::write(&file, "x,z\n-0.6,0\n1.0,0\n").unwrap();
    let mut run = Run::new("fell_off");
    let kind = "terrain.kind=profile".to_string();
    let path = format!("terrain.file=\"{}\"", file.display());
    let (ok, out, err) = run.run(&[&kind, &path, "stack.distance_m=3.0"], LIMIT);
    assert!(!ok, "a run off the end of its terrain exited 0\n{out}");
    let s = run.summary();
    assert_eq!(s["outcome"], "fell_off", "{s}");
    assert!(err.contains("fell_off"), "{err}");
    let x = f64s(&s["final_position_m"])[0];
    assert!(x < 1.0, "the run went on to x = {x}");
    assert_clean(&run);
}

#[test]
fn a_recorder_slower_than_the_simulator_holds_the_lockstep_clock_and_loses_nothing() {
    // Every process on one core: the recorder, niced, writing the 3D scene at every tick of a
    // 1 kHz run, is slower than the chain, and the clock has to wait for it from its first
    // sample on, or the oldest of its 1024-sample buffers are overwritten.
    let mut run = Run::new("rec_slow");
    let mut sets = vec![
        "stack.control_hz=1000".to_string(),
        "stack.physics_hz=1000".to_string(),
        "recorder.scene_hz=1000".to_string(),
        "stack.distance_m=0.3".to_string(),
    ];
    for p in shm_types::Process::ALL {
        if p != shm_types::Process::Viewer {
            sets.push(format!("process.{p}.cpus=[0]"));
        }
    }
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    let (ok, out, err) = run.run(&sets, LIMIT);
    assert!(ok, "{out}\n{err}");
    let s = run.summary();
    assert_eq!(s["restarts_by_process"]["recorder"], 0, "{s}");
    assert_eq!(s["trace_gaps"], serde_json::json!({}), "{s}");
    assert_whole(&trace(&run), s["ticks"].as_u64().unwrap() - 1);
    assert_clean(&run);
}

/// A finished run whose trace lacks ticks: exit status 3, the error and the summary say so.
fn assert_incomplete(code: Option<i32>, err: &str, s: &serde_json::Value) {
    assert_eq!(code, Some(3), "{err}");
    assert!(
        err.contains("run finished, but its trace is incomplete: ")
            && err.contains("ticks of sim/truth"),
        "{err}"
    );
    assert!(
        s["trace_incomplete"]
            .as_str()
            .is_some_and(|w| w.contains("sim/truth")),
        "{s}"
    );
}

#[test]
fn a_recorder_killed_in_lockstep_loses_nothing() {
    let mut run = Run::new("rec_restart");
    run.spawn(&["stack.distance_m=1.5"]);
    let start = Instant::now();
    kill_at(&run, &["recorder"], 600, start);
    let (code, out, err) = run.wait_code(LIMIT);
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{out}\n{err}");
    assert_eq!(s["restarts_by_process"]["recorder"], 1);
    // The successor takes from the publishers' history what the killed one had not flushed,
    // and the joined trace holds every tick of every topic once.
    assert_eq!(code, Some(0), "{err}");
    assert!(s["trace_incomplete"].is_null(), "{s}");
    let t = trace(&run);
    assert_whole(&t, s["ticks"].as_u64().unwrap());
    let meta = t
        .metadata
        .iter()
        .find(|m| m.name == recorder::RECORDING_METADATA)
        .expect("the joined trace names its segments");
    assert_eq!(meta.entries.get("segments").map(String::as_str), Some("2"));
    assert!(
        !run.mcap().with_extension("mcap.part1").exists(),
        "segments left beside the trace"
    );
    // The official reader reads the joined trace to its end.
    if let Some((n, error)) = python::python_reader(&run.mcap()) {
        assert_eq!(error, None);
        assert_eq!(n, t.counts().values().sum::<usize>());
    }
    assert_clean(&run);
}

#[test]
fn a_recorder_killed_for_good_leaves_a_trace_that_reads_to_its_end() {
    let mut run = Run::new("rec_dead");
    run.spawn(&[
        "stack.distance_m=1.0",
        "process.recorder.restart=\"never\"",
        "process.recorder.required=false",
    ]);
    let start = Instant::now();
    kill_at(&run, &["recorder"], 500, start);
    let (code, out, err) = run.wait_code(LIMIT);
    assert_eq!(run.summary()["outcome"], "finished", "{out}\n{err}");
    // The run's tail after the kill is not in the trace, and the exit status says so.
    assert_incomplete(code, &err, &run.summary());
    assert!(
        run.summary()["trace_gaps"]["sim/truth"].as_u64().unwrap() > 0,
        "{}",
        run.summary()
    );
    let t = trace(&run);
    let ticks = t.ticks("sim/truth");
    // What the dead recorder had flushed is kept from tick 0 on (how much that is depends on
    // how far behind a loaded machine kept it), and the summary counts the rest exactly.
    if let Some(first) = ticks.first() {
        assert_eq!(*first, 0);
    }
    let missing = run.summary()["trace_gaps"]["sim/truth"].as_u64().unwrap();
    assert_eq!(
        ticks.len() as u64 + missing,
        run.summary()["ticks"].as_u64().unwrap(),
        "{}",
        run.summary()
    );
    assert!(
        run.summary()["trace"]
            .as_str()
            .unwrap()
            .contains("repaired"),
        "{}",
        run.summary()
    );
    if let Some((n, error)) = python::python_reader(&run.mcap()) {
        assert_eq!(error, None);
        assert_eq!(n, t.counts().values().sum::<usize>());
    }
    assert_clean(&run);
}

#[test]
fn a_comparison_whose_runs_leave_the_terrain_is_invalid_and_says_why() {
    let dir = TempDir::new("cmp-fell");
    let file = dir.join("short.csv");
    std::fs::write(&file, "x,z\n-0.6,0\n0.8,0\n").unwrap();
    let prefix = format!("cmpfell{}", std::process::id());
    let out = common::rover()
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "compare",
            "launch.toml",
            "--modes",
            "torque,speed",
            "--summary-json",
        ])
        .arg(dir.join("cmp.json"))
        .args(["--set", "terrain.kind=profile"])
        .arg("--set")
        .arg(format!("terrain.file=\"{}\"", file.display()))
        .args(["--set", "stack.distance_m=2.0"])
        .arg("--set")
        .arg(format!("stack.prefix={prefix}"))
        .arg("--set")
        .arg(format!(
            "recorder.path=\"{}\"",
            dir.join("cmp.mcap").display()
        ))
        // The launcher keeps an unfinished run's logs in the temp directory: in ours.
        .env("TMPDIR", dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success(), "{text}");
    assert!(
        text.contains("fell_off") && text.contains("NOT valid"),
        "{text}"
    );
    // The modes in the order given, not alphabetically.
    let header: Vec<&str> = text
        .lines()
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    assert_eq!(header, ["torque", "speed"], "{text}");
    assert!(
        text.contains("NOT valid: torque did not finish"),
        "torque is not first: {text}"
    );
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("cmp.json")).unwrap()).unwrap();
    assert_eq!(c["valid"], false);
    assert_eq!(c["modes"]["torque"]["outcome"], "fell_off");
    assert!(
        c["invalid_because"][0]
            .as_str()
            .is_some_and(|w| w.contains("did not finish")),
        "{c}"
    );
    for mode in ["torque", "speed"] {
        assert!(rover_runtime::run_files(&format!("{prefix}_{mode}")).is_empty());
    }
}

#[test]
fn missed_deadlines_and_safe_state_entries_add_up_over_driver_incarnations() {
    // The controller's outage makes the first driver miss deadlines and go safe; then that
    // driver dies. The summary counts both incarnations, not only the last.
    let mut run = Run::new("counts");
    run.spawn(&["stack.distance_m=1.5", FAST_TIMEOUT]);
    let start = Instant::now();
    kill_at(&run, &["controller"], 300, start);
    kill_at(&run, &["motor-driver"], 700, start);
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "{out}\n{err}");
    let s = run.summary();
    let t = trace(&run);
    let mut per: std::collections::BTreeMap<u64, (u64, u64)> = Default::default();
    for m in t.messages("rover/hw/motors") {
        let v = &m.value;
        let e = per
            .entry(v["header"]["incarnation"].as_u64().unwrap())
            .or_default();
        e.0 = e.0.max(v["missed_deadlines"].as_u64().unwrap());
        e.1 = e.1.max(v["safe_entries"].as_u64().unwrap());
    }
    assert_eq!(per.len(), 2, "{per:?}");
    let first = *per.values().next().unwrap();
    assert!(
        first.0 > 0 && first.1 > 0,
        "the first driver missed nothing: {per:?}"
    );
    let missed: u64 = per.values().map(|c| c.0).sum();
    let entries: u64 = per.values().map(|c| c.1).sum();
    assert_eq!(s["missed_deadlines"].as_u64(), Some(missed), "{s}");
    assert_eq!(s["safe_state_entries"].as_u64(), Some(entries), "{s}");
    assert_clean(&run);
}

#[test]
fn a_recorder_stopped_for_a_while_holds_the_lockstep_clock_and_loses_nothing() {
    // Stopped for 0.7 s, the recorder falls behind by more than its buffers hold at lockstep
    // speed: the simulator waits for it, and the trace is whole. With the default hang timeout:
    // a recorder catching up on its backlog is busy, not hung, and is not replaced.
    let mut run = Run::new("rec_stop");
    run.spawn(&["stack.distance_m=1.5"]);
    let start = Instant::now();
    let rec = pid_of(&run, "recorder", start);
    wait_for_tick(&run, 200, start);
    signal(rec, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(700));
    signal(rec, libc::SIGCONT);
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "{out}\n{err}");
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{s}");
    assert_eq!(s["restarts_by_process"]["recorder"], 0, "{s}");
    assert_eq!(s["trace_gaps"], serde_json::json!({}), "{s}");
    let t = trace(&run);
    let last = s["ticks"].as_u64().expect("ticks") - 1;
    assert_whole(&t, last);
    assert!(
        !err.contains("goes on without waiting"),
        "the simulator gave up on a recorder that only paused: {err}"
    );
    assert_clean(&run);
}
