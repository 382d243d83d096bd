//! The whole stack as separate processes: lockstep runs, determinism, a static hold, a killed
//! controller, and real-time mode. Each test has its own service prefix and directory.

mod common;

use common::{LIMIT, Run, assert_clean, f64s, pid_of, wait_for_tick};
use shm_types::ALL_TOPICS;
use std::time::{Duration, Instant};

#[test]
fn flat_run_drives_one_metre_and_records_every_tick() {
    let mut run = Run::new("flat");
    let (ok, out, err) = run.run(&[], LIMIT);
    assert!(ok, "launch failed\nstdout:\n{out}\nstderr:\n{err}");
    assert!(out.contains("total slip"), "no summary printed:\n{out}");
    let s = run.summary();
    let distance = s["distance_m"].as_f64().unwrap();
    assert!((distance - 1.0).abs() < 0.05, "distance {distance}");
    let slip = f64s(&s["wheel_slip_m"]);
    assert_eq!(slip.len(), 6);
    assert!(slip.iter().all(|x| x.is_finite() && *x >= 0.0), "{slip:?}");
    assert_eq!(s["controller_mode"], "torque");
    assert_eq!(s["restarts"], 0);
    assert_eq!(s["trace_gaps"], serde_json::json!({}), "{s}");
    assert!(!out.contains("missing from the trace"), "{out}");
    for key in [
        "duration_s",
        "ticks",
        "total_slip_m",
        "final_position_m",
        "missed_deadlines",
        "mcap",
    ] {
        assert!(!s[key].is_null(), "summary lacks {key}");
    }

    let ticks = s["ticks"].as_u64().unwrap();
    let trace = recorder::read_trace(&run.mcap()).expect("readable MCAP");
    for topic in ALL_TOPICS {
        let r = trace.check_ticks(topic.name);
        assert_eq!(r.count as u64, ticks, "{}: {r:?}", topic.name);
        assert_eq!(
            (r.first, r.last),
            (Some(0), Some(ticks - 1)),
            "{}",
            topic.name
        );
        assert!(
            r.is_contiguous() && r.duplicates.is_empty(),
            "{}: {r:?}",
            topic.name
        );
    }
    // The optimiser ran the exact solver on every tick and the trace shows what it achieved.
    let torques = trace.messages("rover/torques");
    for m in torques {
        let v = &m.value;
        assert_eq!(v["solver"], "Exact", "{v}");
        assert_eq!(v["status"], "Optimal", "{v}");
        let mu = v["mu"].as_f64().expect("mu recorded");
        assert!(
            (0.0..0.1).contains(&mu),
            "flat ground needs almost no friction: {mu}"
        );
        assert!(v["solve_ns"].as_u64().unwrap() > 0);
        assert!(v["lower_bound"].as_f64().unwrap() <= mu + 1e-9);
    }
    // Per tick, the five hops from the simulator's sample to the motor command add up to at most
    // the end-to-end latency, which also counts the simulator's sensing before it stamps.
    let hops = recorder::hop_latencies_us(&trace);
    assert_eq!(
        hops.len(),
        6,
        "{:?}",
        hops.iter().map(|h| &h.0).collect::<Vec<_>>()
    );
    let chain = recorder::chain_latencies_us(&trace);
    // A controller that gave up waiting for a starved optimiser (a loaded machine) commands
    // degraded before the optimiser's answer of that tick: that hop has no positive latency.
    let degraded = trace
        .messages("rover/wheel_cmd")
        .iter()
        .filter(|m| m.value["status"] == "Degraded")
        .count() as u64;
    // Likewise a driver that gave up waiting for a starved controller actuates a tick without
    // its command (a missed deadline; before the first command arrives none is counted, so the
    // first tick may be one more): that hop has no latency either.
    let missed = s["missed_deadlines"].as_u64().unwrap();
    for (label, v) in &hops[..5] {
        if label == "optimiser → controller" {
            assert_eq!(v.len() as u64 + degraded, ticks, "{label}");
        } else if label == "controller → motor-driver" {
            let without = ticks - (v.len() as u64).min(ticks);
            assert!(
                v.len() as u64 <= ticks && without <= missed + 1,
                "{label}: {} of {ticks} ticks, {missed} missed deadlines",
                v.len()
            );
        } else {
            assert_eq!(v.len() as u64, ticks, "{label}");
        }
    }
    assert_eq!(hops[5].1.len() as u64, ticks - 1, "the simulator's turn");
    // Tick by tick where every hop has its latency (on a loaded machine a tick may lack one).
    let whole = hops[..5].iter().all(|(_, v)| v.len() as u64 == ticks);
    for (k, total) in chain.iter().enumerate().filter(|_| whole) {
        let sum: f64 = hops[..5].iter().map(|(_, v)| v[k]).sum();
        assert!(
            sum > 0.0 && sum <= total + 1e-6,
            "tick {k}: hops {sum} µs, chain {total} µs"
        );
    }
    let report = common::rover()
        .arg("report")
        .arg(run.mcap())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(report.status.success(), "{text}");
    for line in [
        "per hop",
        "estimator → optimiser",
        "motor-driver → simulator (next tick)",
    ] {
        assert!(text.contains(line), "report lacks {line:?}:\n{text}");
    }
    assert_clean(&run);
}

/// Two runs recorded the same samples on every topic, bit for bit but for wall-clock stamps.
fn assert_same_traces(a: &Run, b: &Run) {
    let ta = recorder::read_trace(&a.mcap()).unwrap();
    let tb = recorder::read_trace(&b.mcap()).unwrap();
    for topic in ALL_TOPICS {
        let pa = recorder::payloads_without_stamps(&ta, topic.name);
        let pb = recorder::payloads_without_stamps(&tb, topic.name);
        assert!(!pa.is_empty(), "{} empty", topic.name);
        assert_eq!(pa.len(), pb.len(), "{}", topic.name);
        for (i, (x, y)) in pa.iter().zip(&pb).enumerate() {
            assert_eq!(x, y, "{} differs at message {i}", topic.name);
        }
    }
}

#[test]
fn lockstep_runs_are_deterministic() {
    let sets = ["stack.distance_m=0.3", "stack.seed=11"];
    let mut a = Run::new("det_a");
    let mut b = Run::new("det_b");
    assert!(a.run(&sets, LIMIT).0);
    assert!(b.run(&sets, LIMIT).0);
    assert_same_traces(&a, &b);
    assert_clean(&a);
    assert_clean(&b);
}

/// Per tick, the torques the simulator reports it applied over the period before (truth of tick
/// k + 1), the motor commands of each tick, and whether the driver was armed (its torques
/// drive the wheels; in its safe state the amplifiers brake).
fn applied_and_commanded(run: &Run) -> (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<bool>) {
    let trace = recorder::read_trace(&run.mcap()).unwrap();
    let of = |topic: &str, field: &str| -> Vec<Vec<f64>> {
        trace
            .messages(topic)
            .iter()
            .map(|m| f64s(&m.value[field]))
            .collect()
    };
    let armed = trace
        .messages("rover/hw/motors")
        .iter()
        .map(|m| m.value["state"] == "Armed")
        .collect();
    (
        of("sim/truth", "applied_torque_nm"),
        of("rover/hw/motors", "torque_nm"),
        armed,
    )
}

/// Equal torques up to the rounding of the simulator's saturation (1e-12 N·m).
fn same(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
}

#[test]
fn delayed_commands_act_one_period_late_and_stay_deterministic() {
    // Without the DC motor curve the simulator applies each command exactly, so the trace shows
    // which tick's command acted over which period.
    let sets = [
        "stack.distance_m=0.3",
        "stack.seed=11",
        "rover.motor_no_load_speed_rad_s=0",
    ];
    let delayed = [&sets[..], &["stack.command_delay_ticks=1"]].concat();
    let (mut now, mut a, mut b) = (
        Run::new("delay_0"),
        Run::new("delay_1a"),
        Run::new("delay_1b"),
    );
    assert!(now.run(&sets, LIMIT).0);
    assert!(a.run(&delayed, LIMIT).0);
    assert!(b.run(&delayed, LIMIT).0);

    let (applied, cmd, armed) = applied_and_commanded(&now);
    assert!(applied.len() > 100 && cmd.len() >= applied.len() - 1);
    for k in (0..applied.len() - 1).filter(|&k| armed[k]) {
        assert!(
            same(&applied[k + 1], &cmd[k]),
            "period {k}: its own tick's command"
        );
    }
    assert!(armed.iter().filter(|a| **a).count() > 100);
    let (applied, cmd, armed) = applied_and_commanded(&a);
    assert!(applied.len() > 100);
    // Period 0 stays braked as the settling was: the brakes hold what they held at tick 0.
    assert!(
        applied[1]
            .iter()
            .zip(&applied[0])
            .all(|(m, settled)| (m - settled).abs() < 0.05),
        "period 0 braked: {:?} after settling at {:?}",
        applied[1],
        applied[0]
    );
    for k in (1..applied.len() - 1).filter(|&k| armed[k - 1]) {
        assert!(
            same(&applied[k + 1], &cmd[k - 1]),
            "period {k}: the previous tick's command"
        );
    }
    assert!(
        cmd.iter().flatten().any(|m| m.abs() > 0.1),
        "the rover was driven"
    );

    assert_same_traces(&a, &b);
    for run in [&now, &a, &b] {
        assert_clean(run);
    }
}

/// The cores a process may run on, from `/proc/PID/status`.
fn cpus_of(pid: u64) -> Option<String> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .map(|v| v.trim().to_string())
}

#[test]
fn processes_run_on_the_cores_their_launch_entry_names() {
    let cores = rover_runtime::allowed_cpus();
    let (physics, chain) = (cores[0], *cores.last().unwrap());
    let mut sets = vec![
        "stack.distance_m=0".to_string(),
        "stack.duration_s=30".into(),
    ];
    for p in rover_config::Process::ALL.map(|p| p.name()) {
        let core = if p == "simulator" { physics } else { chain };
        sets.push(format!("process.{p}.cpus=[{core}]"));
    }
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    let mut run = Run::new("cpus");
    run.spawn(&sets);
    let want = |name: &str| if name == "simulator" { physics } else { chain }.to_string();
    let start = Instant::now();
    let mut seen: std::collections::BTreeMap<String, String> = std::collections::BTreeMap::new();
    // A process pins itself first thing after it starts: read until every one shows its cores
    // (or the time is up), not just once, which can fall before a process has pinned itself.
    while !(seen.len() == 7 && seen.iter().all(|(n, c)| *c == want(n)))
        && start.elapsed() < Duration::from_secs(20)
    {
        if let Some(pids) = run.pids().and_then(|p| p.as_object().cloned()) {
            for (name, pid) in pids {
                if let Some(c) = pid.as_u64().and_then(cpus_of) {
                    seen.insert(name, c);
                }
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let (ok, _, err) = run.wait(LIMIT);
    assert!(ok, "{err}");
    assert_eq!(seen.len(), 7, "{seen:?}");
    for (name, c) in &seen {
        assert_eq!(c, &want(name), "{name} runs on {c}");
    }
    assert_clean(&run);
}

#[test]
fn rover_holds_still_on_a_ten_degree_slope() {
    let mut run = Run::new("hold");
    let (ok, _, err) = run.run(
        &[
            "terrain.kind=slope",
            "terrain.slope_deg=10",
            "terrain.friction=0.7",
            "controller.speed_mps=0.0",
            "stack.distance_m=0",
            "stack.duration_s=5",
        ],
        LIMIT,
    );
    assert!(ok, "{err}");
    let trace = recorder::read_trace(&run.mcap()).unwrap();
    let truth = trace.messages("sim/truth");
    let start = f64s(&truth.first().unwrap().value["position_m"]);
    let end = f64s(&truth.last().unwrap().value["position_m"]);
    let moved =
        ((end[0] - start[0]).powi(2) + (end[1] - start[1]).powi(2) + (end[2] - start[2]).powi(2))
            .sqrt();
    let time = truth.last().unwrap().value["time_s"].as_f64().unwrap();
    assert!(time >= 4.99, "ran only {time} s");
    assert!(moved < 0.002, "moved {moved} m on the slope");
    assert_clean(&run);
}

/// The lockstep run of the kill tests: 2 m, a 20 ms lockstep timeout.
const KILL_RUN: [&str; 2] = ["stack.distance_m=2.0", "stack.lockstep_timeout_ms=20"];

/// A run (`sets`) whose `process` is killed (SIGKILL) once the simulator reached `tick`, at the
/// same point of the run however fast or loaded the machine is; it must finish with that
/// process restarted once.
fn run_killing(name: &str, sets: &[&str], process: &str, tick: u64) -> Run {
    let mut run = Run::new(name);
    run.spawn(sets);
    let start = Instant::now();
    let pid = pid_of(&run, process, start);
    wait_for_tick(&run, tick, start);
    // SAFETY: a process of this test's own run.
    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "run did not finish after the kill\n{out}\n{err}");
    assert_eq!(run.summary()["restarts_by_process"][process], 1);
    run
}

#[test]
fn killed_optimiser_leaves_the_controller_commanding_degraded_until_it_is_back() {
    // Without the optimiser's answer the controller waits one lockstep timeout, then commands
    // degraded (the last optimal torques): within the driver's 2 T and the simulator's 4 T.
    let run = run_killing("kill_opt", &KILL_RUN, "optimiser", 300);
    let s = run.summary();
    assert_eq!(s["missed_commands"], 0, "{s}");

    let trace = recorder::read_trace(&run.mcap()).expect("MCAP stays readable");
    let cmd_ticks = trace.ticks("rover/wheel_cmd");
    assert!(
        cmd_ticks.windows(2).all(|w| w[1] == w[0] + 1),
        "a tick without a command"
    );
    let cmds = trace.messages("rover/wheel_cmd");
    let degraded = cmds
        .iter()
        .filter(|m| m.value["status"] != "Normal")
        .count();
    assert!(
        degraded >= 1,
        "{degraded} degraded commands during the outage"
    );
    // The kill took: a new optimiser answered (how many ticks it missed is the machine's load:
    // a starved controller may wait long enough for the successor to answer the same tick).
    assert_eq!(s["restarts_by_process"]["optimiser"], 1, "{s}");
    assert!(
        cmds.last().is_some_and(|m| m.value["status"] == "Normal"),
        "back to optimal torques once the optimiser was"
    );
    // It starts braked, arms once the estimate is valid, and never leaves that until the end.
    let states: Vec<_> = trace
        .messages("rover/hw/motors")
        .iter()
        .map(|m| m.value["state"].as_str().unwrap_or("").to_string())
        .collect();
    let armed = states.iter().position(|s| s == "Armed").expect("armed");
    assert!(
        states[armed..].iter().all(|s| s == "Armed"),
        "the driver went to its safe state during the optimiser's outage"
    );
    assert_clean(&run);
}

#[test]
fn in_real_time_outputs_without_a_new_command_carry_no_latency_of_their_own() {
    // With the controller killed the driver holds its last command, then its safe state, on
    // its own deadline: those outputs answer no new sensor sample, so they must not enter the
    // latency statistics as ~0 µs (the chain of five processes takes tens of µs).
    let run = run_killing(
        "rt_kill",
        &["stack.mode=\"realtime\"", "stack.distance_m=0.4"],
        "controller",
        150,
    );
    let trace = recorder::read_trace(&run.mcap()).expect("MCAP stays readable");
    let motors = trace.messages("rover/hw/motors");
    let safe = motors
        .iter()
        .filter(|m| m.value["state"].as_str().unwrap_or("").starts_with("Safe"))
        .count();
    assert!(
        safe > 0,
        "the outage never put the driver in its safe state"
    );
    let latencies = recorder::chain_latencies_us(&trace);
    let fastest = latencies.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(fastest > 5.0, "a chain latency of {fastest} µs");
    // The safe state's outputs on the driver's own deadline answer nothing: left out.
    assert!(
        latencies.len() < motors.len(),
        "{} latencies of {} outputs",
        latencies.len(),
        motors.len()
    );
    assert_clean(&run);
}

#[test]
fn killed_controller_is_replaced_while_the_driver_holds_the_safe_state() {
    // Every tick without a controller costs only the driver's 2 × 20 ms wait, so the restart
    // (≥ 100 ms backoff) spans several ticks.
    let run = run_killing("kill", &KILL_RUN, "controller", 500);
    let s = run.summary();
    // The outage shows in the summary as ticks without a command in the trace.
    assert!(
        s["trace_gaps"]["rover/wheel_cmd"].as_u64().unwrap_or(0) > 0,
        "{s}"
    );

    let trace = recorder::read_trace(&run.mcap()).expect("MCAP stays readable");
    let cmd_ticks = trace.ticks("rover/wheel_cmd");
    let gap = cmd_ticks
        .windows(2)
        .find(|w| w[1] > w[0] + 1)
        .map(|w| (w[0], w[1]))
        .expect("the kill left a gap in the controller's commands");
    let last_cmd = gap.0;
    let motors = trace.messages("rover/hw/motors");
    let safe_tick = motors
        .iter()
        .filter(|m| m.value["header"]["tick"].as_u64().unwrap() > last_cmd)
        .find(|m| {
            let st = m.value["state"].as_str().unwrap_or("");
            st.starts_with("Safe")
        })
        .map(|m| m.value["header"]["tick"].as_u64().unwrap())
        .expect("the driver never went to its safe state");
    assert!(
        safe_tick <= last_cmd + 2,
        "safe state at tick {safe_tick}, last command at {last_cmd}"
    );
    assert!(
        gap.1 > last_cmd + 2,
        "outage too short to test the deadline: {gap:?}"
    );
    let rearmed = motors
        .iter()
        .filter(|m| m.value["header"]["tick"].as_u64().unwrap() >= gap.1)
        .find(|m| m.value["state"] == "Armed")
        .map(|m| m.value["header"]["tick"].as_u64().unwrap())
        .expect("the driver re-armed once commands were fresh again");
    let rearm_ticks = 3;
    assert!(
        rearmed >= gap.1 + rearm_ticks - 1,
        "re-armed at {rearmed} after commands resumed at {}",
        gap.1
    );
    let ticks = s["ticks"].as_u64().unwrap();
    assert!(rearmed < ticks - 1, "the run continued after the restart");
    assert_clean(&run);
}

#[test]
fn realtime_run_keeps_the_control_rate() {
    let mut run = Run::new("realtime");
    let (ok, out, err) = run.run(&["stack.mode=realtime"], LIMIT);
    assert!(ok, "{out}\n{err}");
    let s = run.summary();
    let wall = s["wall_time_s"].as_f64().unwrap();
    let sim = s["duration_s"].as_f64().unwrap();
    assert!(
        wall > 0.9 * sim && wall < sim + 10.0,
        "wall {wall} s for {sim} s simulated"
    );
    assert!(s["missed_deadlines"].as_u64().is_some());

    let trace = recorder::read_trace(&run.mcap()).unwrap();
    // The speed is held: the median over the middle half of the run is within 5% of 0.1 m/s,
    // over the ticks whose last half second the driver's torques drove (every deadline a loaded
    // machine misses makes the driver brake, and the rover then speeds up again).
    let truth = trace.messages("sim/truth");
    let commanded: Vec<bool> = truth
        .iter()
        .map(|m| m.value["actuation"] == "Commanded")
        .collect();
    let n = truth.len();
    let mut middle: Vec<f64> = (n / 4..3 * n / 4)
        .filter(|&i| commanded[i.saturating_sub(50)..=i].iter().all(|&c| c))
        .map(|i| truth[i].value["speed_mps"].as_f64().unwrap())
        .collect();
    assert!(
        middle.len() > n / 8,
        "{} of {n} ticks driven throughout",
        middle.len()
    );
    middle.sort_by(f64::total_cmp);
    let median = middle[middle.len() / 2];
    assert!((median - 0.1).abs() < 0.005, "median speed {median} m/s");
    assert!(sim < 20.0, "1 m at 0.1 m/s took {sim} s simulated");
    let stamps: Vec<f64> = trace
        .messages("rover/sensors")
        .iter()
        .map(|m| m.value["header"]["stamp_ns"].as_f64().unwrap())
        .collect();
    let mut dt: Vec<f64> = stamps.windows(2).map(|w| (w[1] - w[0]) * 1e-9).collect();
    dt.sort_by(f64::total_cmp);
    let median = dt[dt.len() / 2];
    assert!(
        (median - 0.01).abs() < 0.0005,
        "median sensor period {median} s"
    );
    assert_clean(&run);
}

#[test]
fn children_die_with_a_killed_launcher() {
    let mut run = Run::new("orphans");
    run.spawn(&["stack.distance_m=5.0"]);
    let start = Instant::now();
    let pids = loop {
        if let Some(p) = run
            .pids()
            .filter(|p| p.as_object().is_some_and(|o| o.len() == 7))
        {
            break p;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no pids.json");
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(500));
    run.kill_launcher();
    let children: Vec<u32> = pids
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap() as u32)
        .collect();
    let deadline = Instant::now() + Duration::from_secs(5);
    let alive = |pid: u32| {
        std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .map(|s| !s.contains(") Z "))
            .unwrap_or(false)
    };
    while children.iter().any(|&p| alive(p)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let left: Vec<u32> = children.into_iter().filter(|&p| alive(p)).collect();
    assert!(left.is_empty(), "children outlived the launcher: {left:?}");
}

#[test]
fn logs_in_files_and_pipes_carry_no_colour_codes() {
    // Debug logging, so that the launcher's stderr (a pipe here) and the children's logs (files
    // in the run directory) have lines in them.
    let run = Run::new("no_ansi");
    let out = run
        .command(&["stack.distance_m=0.1"])
        .env("ROVER_LOG", "debug")
        .output()
        .expect("run rover launch");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "launch failed:\n{stderr}");
    assert!(!stderr.trim().is_empty(), "the launcher logged nothing");
    assert!(
        !stderr.contains("\x1b["),
        "colour codes in a pipe:\n{stderr:?}"
    );
    let mut logged = 0;
    for entry in std::fs::read_dir(run.dir.join("logs")).expect("run directory") {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "log") {
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(
                !text.contains("\x1b["),
                "colour codes in {}:\n{text:?}",
                path.display()
            );
            logged += usize::from(!text.is_empty());
        }
    }
    assert!(logged > 0, "no child logged anything");
    assert_clean(&run);
}
