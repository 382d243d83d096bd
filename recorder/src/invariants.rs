//! Safety invariants of a recorded run, read from its trace: how far the rover rolled against
//! the commanded direction, how fast it went, whether the motor driver ever followed a command
//! past its deadline, how long it took to reach its safe state, and when a restarted producer
//! published again. `rover chaos` and the fault tests check runs with these.
//!
//! ```no_run
//! # fn main() -> Result<(), recorder::ReadError> {
//! let trace = recorder::read_trace("runs/latest.mcap".as_ref())?;
//! let back = recorder::invariants::backward_excursion_m(&trace, false);
//! assert!(back < 0.005, "rolled back {back} m");
//! # Ok(()) }
//! ```

use crate::{Trace, TraceMessage};
use serde_json::Value;
use shm_types::{HW_MOTORS, SIM_TRUTH};

fn tick(m: &TraceMessage) -> Option<u64> {
    m.value.pointer("/header/tick").and_then(Value::as_u64)
}

fn f64s<const N: usize>(v: &Value) -> Option<[f64; N]> {
    let a = v.as_array()?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64()?;
    }
    (a.len() == N).then_some(out)
}

/// The body's forward axis (world) of a `[w, x, y, z]` orientation.
fn forward(q: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = q;
    [
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y + w * z),
        2.0 * (x * z - w * y),
    ]
}

/// The largest distance (m) the rover's reference point moved against the commanded direction
/// (`reverse`: the set speed is negative, so backwards is along the body's forward axis) from
/// the furthest point it had reached: the sum of each tick's displacement along the commanded
/// direction is its progress, and this is the deepest dip of progress below its running maximum
/// (0 for a rover that never rolls back).
pub fn backward_excursion_m(trace: &Trace, reverse: bool) -> f64 {
    let sign = if reverse { -1.0 } else { 1.0 };
    let mut progress = 0.0;
    let mut best: f64 = 0.0;
    let mut worst: f64 = 0.0;
    let mut prev: Option<[f64; 3]> = None;
    for m in trace.messages(SIM_TRUTH.name) {
        let (Some(p), Some(q)) = (
            f64s::<3>(&m.value["position_m"]),
            f64s::<4>(&m.value["orientation"]),
        ) else {
            continue;
        };
        if let Some(a) = prev {
            let f = forward(q);
            progress += sign * ((p[0] - a[0]) * f[0] + (p[1] - a[1]) * f[1] + (p[2] - a[2]) * f[2]);
        }
        prev = Some(p);
        best = best.max(progress);
        worst = worst.max(best - progress);
    }
    worst
}

/// The largest forward speed (m/s) in the ground truth.
pub fn max_speed_mps(trace: &Trace) -> f64 {
    trace
        .messages(SIM_TRUTH.name)
        .iter()
        .filter_map(|m| m.value["speed_mps"].as_f64())
        .fold(0.0, f64::max)
}

/// Ticks at which the motor driver was armed without following a fresh command: no command, or
/// one `deadline_periods` or more ticks old. Empty for a driver that keeps its deadline.
pub fn armed_without_fresh_command(trace: &Trace, deadline_periods: u64) -> Vec<u64> {
    trace
        .messages(HW_MOTORS.name)
        .iter()
        .filter(|m| m.value["state"] == "Armed")
        .filter_map(|m| {
            let now = tick(m)?;
            let cmd = m.value["command_tick"].as_u64().unwrap_or(u64::MAX);
            (cmd > now || now - cmd >= deadline_periods).then_some(now)
        })
        .collect()
}

/// For each time the motor driver left its armed state while it kept publishing (within one
/// incarnation, no output missing in between), the ticks from the command it last followed to
/// its first safe output: at most `deadline_periods` for a driver that keeps its deadline (1
/// when a hold request made it safe at once). While the driver itself is stopped or dead it
/// publishes nothing, and the amplifiers' watchdog is what makes the rover safe.
pub fn time_to_safe_periods(trace: &Trace) -> Vec<(u64, u64)> {
    let mut out = Vec::new();
    let mut last_armed: Option<(u64, u64, u64)> = None;
    for m in trace.messages(HW_MOTORS.name) {
        let inc = m.value["header"]["incarnation"].as_u64().unwrap_or(0);
        let Some(now) = tick(m) else { continue };
        if m.value["state"] == "Armed" {
            let cmd = m.value["command_tick"].as_u64().unwrap_or(now);
            last_armed = Some((inc, now, cmd));
        } else if let Some((i, at, cmd)) = last_armed.take()
            && i == inc
            && now == at + 1
        {
            out.push((now, now.saturating_sub(cmd)));
        }
    }
    out
}

/// The publish time (the producer's monotonic stamp, ns) of the first message on `topic`
/// published after `after_ns` by a producer other than process `pid` (the incarnation's high 32
/// bits): when a killed process's successor first published.
pub fn first_publish_after(trace: &Trace, topic: &str, after_ns: u64, pid: u32) -> Option<u64> {
    trace
        .messages(topic)
        .iter()
        .filter(|m| m.publish_time_ns > after_ns)
        .find(|m| {
            let inc = m.value["header"]["incarnation"].as_u64().unwrap_or(0);
            (inc >> 32) as u32 != pid
        })
        .map(|m| m.publish_time_ns)
}

/// The publish time (monotonic, ns) of the first message on any topic published after
/// `after_ns`.
pub fn first_message_after(trace: &Trace, after_ns: u64) -> Option<u64> {
    shm_types::ALL_TOPICS
        .iter()
        .filter_map(|t| {
            trace
                .messages(t.name)
                .iter()
                .map(|m| m.publish_time_ns)
                .find(|&l| l > after_ns)
        })
        .min()
}

/// Ticks between the first and the last of `topic` with no message, each with the stamp (ns)
/// of the topic's last message before it: when the gap it belongs to began.
pub fn missing_ticks(trace: &Trace, topic: &str) -> Vec<(u64, u64)> {
    let stamps: std::collections::BTreeMap<u64, u64> = trace
        .messages(topic)
        .iter()
        .filter_map(|m| Some((tick(m)?, m.publish_time_ns)))
        .collect();
    trace
        .check_ticks(topic)
        .gaps
        .into_iter()
        .flatten()
        .filter_map(|k| Some((k, *stamps.range(..k).next_back()?.1)))
        .collect()
}

/// Periods at the end of a run the simulator may step without a recorded command and without
/// counting it missed: the stack stopping around its last tick.
pub const COMMAND_TAIL_SLACK: u64 = 3;

/// Ticks at the end of the run (`ticks` of the simulator, `missed` commands it counted) that
/// the trace lacks motor commands for and nothing explains, if any: the simulator steps every
/// period on a command or counts a missed one, so a command topic that ends earlier than that
/// lost its tail in the recorder. `None` also for a trace without any command.
pub fn command_tail_lost(trace: &Trace, ticks: u64, missed: u64) -> Option<u64> {
    let last = trace.check_ticks(HW_MOTORS.name).last?;
    let tail = ticks.checked_sub(1)?.saturating_sub(last);
    (tail > missed + COMMAND_TAIL_SLACK).then_some(tail)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples;

    fn trace_of(truth: Vec<shm_types::SimTruth>, motors: Vec<shm_types::HwMotors>) -> Trace {
        let dir = std::env::temp_dir().join(format!(
            "rover-inv-{}-{}",
            std::process::id(),
            truth.len() + 1000 * motors.len()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        let path = dir.join("t.mcap");
        let mut rec =
            crate::McapRecorder::create(&path, rover_config::Compression::None, 64).unwrap();
        let t = rec
            .add_topic::<shm_types::SimTruth>(SIM_TRUTH.name)
            .unwrap();
        let h = rec
            .add_topic::<shm_types::HwMotors>(HW_MOTORS.name)
            .unwrap();
        for (i, s) in truth.iter().enumerate() {
            rec.write(t, i as u64, 0, i as u32, s).unwrap();
        }
        for (i, s) in motors.iter().enumerate() {
            rec.write(h, i as u64, 0, i as u32, s).unwrap();
        }
        rec.finish().unwrap();
        let trace = crate::read_trace(&path).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        trace
    }

    /// Ground truth along x, facing along `orientation`.
    fn along_x(xs: &[f64], orientation: [f64; 4]) -> Vec<shm_types::SimTruth> {
        xs.iter()
            .enumerate()
            .map(|(k, &x)| {
                let mut s = samples::sim_truth(k as u64);
                s.position_m = [x, 0.0, 0.1];
                s.orientation = orientation;
                s
            })
            .collect()
    }

    #[test]
    fn a_dip_below_the_furthest_point_is_the_backward_excursion() {
        let xs = [0.0, 0.01, 0.02, 0.017, 0.015, 0.03];
        let ahead = trace_of(along_x(&xs, [1.0, 0.0, 0.0, 0.0]), vec![]);
        let back = backward_excursion_m(&ahead, false);
        assert!((back - 0.005).abs() < 1e-12, "{back}");
        // Commanded in reverse, the same motion is against it from the start.
        let back = backward_excursion_m(&ahead, true);
        assert!((back - 0.03).abs() < 1e-12, "{back}");
        // Facing −x, the same motion is backwards from the start.
        let facing_back = trace_of(along_x(&xs, [0.0, 0.0, 0.0, 1.0]), vec![]);
        let back = backward_excursion_m(&facing_back, false);
        assert!((back - 0.03).abs() < 1e-12, "{back}");
    }

    #[test]
    fn an_armed_driver_past_its_deadline_is_found_and_the_time_to_safe_measured() {
        use shm_types::DriverState;
        let motors: Vec<_> = (0..8u64)
            .map(|k| {
                let mut m = samples::hw_motors(k);
                // Commands stop after tick 3; the driver stays armed one tick too long.
                m.command_tick = k.min(3);
                m.state = if k <= 5 {
                    DriverState::Armed
                } else {
                    DriverState::SafeBrake
                };
                m
            })
            .collect();
        let t = trace_of(vec![], motors);
        assert_eq!(armed_without_fresh_command(&t, 2), vec![5]);
        assert_eq!(time_to_safe_periods(&t), vec![(6, 3)]);
    }

    #[test]
    fn commands_that_end_before_the_run_are_a_lost_tail_unless_counted_missed() {
        let t = trace_of(vec![], (0..90u64).map(samples::hw_motors).collect());
        // The run went on to tick 99: ten ticks without a command.
        assert_eq!(command_tail_lost(&t, 100, 0), Some(10));
        // Seven of them counted missed by the simulator: within the slack.
        assert_eq!(command_tail_lost(&t, 100, 7), None);
        // Commands to the end.
        assert_eq!(command_tail_lost(&t, 91, 0), None);
        assert_eq!(command_tail_lost(&t, 90 + COMMAND_TAIL_SLACK, 0), None);
        assert_eq!(command_tail_lost(&trace_of(vec![], vec![]), 100, 0), None);
    }
}
