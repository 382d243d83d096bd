//! The optimiser out on a slope: stopped for a while or killed for good, in lockstep and in real
//! time, on 10°, 15° and 20°. The controller drives degraded on the last optimal torques (their
//! mean following the gravity share) and takes the optimiser back bumplessly: the rover neither
//! rolls back nor overspeeds, and it keeps climbing.

mod common;

use common::{LIMIT, Run, assert_clean, pid_of, signal, wait_for_tick};
use recorder::invariants;
use std::time::{Duration, Instant};

/// How far the rover may roll against the commanded direction (m).
const MAX_BACKWARD_M: f64 = 0.005;
/// The set speed (m/s, the launch file's) and the bound on the speed under any fault.
const VD: f64 = 0.1;
const MAX_SPEED: f64 = 1.5 * VD;

#[derive(Debug, Clone, Copy)]
enum Outage {
    /// SIGSTOP for 1.5 s, then SIGCONT (the launcher may replace it as hung meanwhile).
    Stopped,
    /// SIGKILL, never restarted, not required.
    Gone,
}

fn outage_on_slope(name: &str, slope_deg: f64, outage: Outage, realtime: bool) {
    let mut run = Run::new(name);
    let slope = format!("terrain.slope_deg={slope_deg}");
    let mode = format!(
        "stack.mode=\"{}\"",
        if realtime { "realtime" } else { "lockstep" }
    );
    let mut sets = vec![
        "terrain.kind=slope",
        slope.as_str(),
        mode.as_str(),
        "stack.distance_m=0",
        "stack.duration_s=5",
        "stack.lockstep_timeout_ms=20",
    ];
    if let Outage::Gone = outage {
        sets.extend([
            "process.optimiser.restart=\"never\"",
            "process.optimiser.required=false",
        ]);
    }
    run.spawn(&sets);
    let start = Instant::now();
    let pid = pid_of(&run, "optimiser", start);
    // At 1.5 s the rover drives up the slope at its set speed.
    wait_for_tick(&run, 150, start);
    match outage {
        Outage::Stopped => {
            signal(pid, libc::SIGSTOP);
            std::thread::sleep(Duration::from_millis(1500));
            signal(pid, libc::SIGCONT);
        }
        Outage::Gone => signal(pid, libc::SIGKILL),
    }
    let (ok, out, err) = run.wait(LIMIT);
    assert!(ok, "{name}: {out}\n{err}");
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{name}: {s}");
    let t = recorder::read_trace(&run.mcap()).expect("the trace reads");
    let degraded = t
        .messages("rover/wheel_cmd")
        .iter()
        .filter(|m| m.value["status"] == "Degraded")
        .count();
    assert!(
        degraded > 10,
        "{name}: {degraded} degraded commands: no outage"
    );
    let back = invariants::backward_excursion_m(&t, false);
    let top = invariants::max_speed_mps(&t);
    let progress = s["progress_m"].as_f64().unwrap();
    eprintln!(
        "{name}: rolled back {back:.4} m, top speed {top:.3} m/s, climbed {progress:.3} m, \
         {degraded} degraded commands"
    );
    assert!(back < MAX_BACKWARD_M, "{name}: rolled back {back:.4} m");
    assert!(top < MAX_SPEED, "{name}: top speed {top:.3} m/s");
    // It kept climbing: 5 s at 0.1 m/s is 0.5 m less the start; a stalled or held rover climbs
    // nothing, while a real-time run on a loaded machine loses some of its ticks' motion.
    assert!(progress > 0.15, "{name}: climbed only {progress:.3} m");
    assert_clean(&run);
}

#[test]
fn an_optimiser_stopped_on_a_slope_in_lockstep_neither_rolls_back_nor_overspeeds() {
    for deg in [10.0, 15.0, 20.0] {
        outage_on_slope(&format!("deg_stop_ls{deg}"), deg, Outage::Stopped, false);
    }
}

#[test]
fn an_optimiser_gone_for_good_on_a_slope_in_lockstep_neither_rolls_back_nor_overspeeds() {
    for deg in [10.0, 15.0, 20.0] {
        outage_on_slope(&format!("deg_gone_ls{deg}"), deg, Outage::Gone, false);
    }
}

#[test]
fn an_optimiser_stopped_on_a_slope_in_real_time_neither_rolls_back_nor_overspeeds() {
    for deg in [10.0, 15.0, 20.0] {
        outage_on_slope(&format!("deg_stop_rt{deg}"), deg, Outage::Stopped, true);
    }
}

#[test]
fn an_optimiser_gone_for_good_on_a_slope_in_real_time_neither_rolls_back_nor_overspeeds() {
    for deg in [10.0, 15.0, 20.0] {
        outage_on_slope(&format!("deg_gone_rt{deg}"), deg, Outage::Gone, true);
    }
}
