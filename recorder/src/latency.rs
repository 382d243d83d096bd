//! Latencies read back from a trace's sample headers: end to end (sensor sample to motor
//! command) and per hop of the lockstep chain (each process's wake-up, work and publish).

use crate::{RUN_METADATA, Trace};
use shm_types::{HW_MOTORS, HW_SENSORS, SENSORS, STATE, TORQUES, Topic, WHEEL_CMD};
use std::collections::HashMap;

/// The control chain in the order its samples are published within one lockstep tick.
pub const CHAIN: [Topic; 6] = [HW_SENSORS, SENSORS, STATE, TORQUES, WHEEL_CMD, HW_MOTORS];

/// Sensor sample to motor command latency of every tick of a trace (µs): each motor sample's
/// stamp minus the origin stamp it carries.
pub fn chain_latencies_us(trace: &Trace) -> Vec<f64> {
    trace
        .messages(HW_MOTORS.name)
        .iter()
        .filter_map(|m| {
            let h = &m.value["header"];
            let (stamp, origin) = (h["stamp_ns"].as_f64()?, h["origin_ns"].as_f64()?);
            (origin > 0.0 && stamp >= origin).then_some((stamp - origin) * 1e-3)
        })
        .collect()
}

/// Per-hop latencies of a lockstep trace (µs), labelled by the two publishers, in [`CHAIN`]
/// order, then the simulator's turn: from the motor command of tick k to the simulator's sample
/// of tick k + 1 (its physics step). Empty for a real-time trace, whose simulator counts its own
/// ticks.
pub fn hop_latencies_us(trace: &Trace) -> Vec<(String, Vec<f64>)> {
    let lockstep = trace
        .metadata(RUN_METADATA)
        .and_then(|m| m.get("stack_mode"))
        .is_some_and(|m| m == "lockstep");
    if !lockstep {
        return Vec::new();
    }
    let stamps: Vec<HashMap<u64, f64>> = CHAIN
        .iter()
        .map(|t| {
            trace
                .messages(t.name)
                .iter()
                .filter_map(|m| {
                    let h = &m.value["header"];
                    Some((h["tick"].as_u64()?, h["stamp_ns"].as_f64()?))
                })
                .collect()
        })
        .collect();
    let labels = (1..CHAIN.len())
        .map(|i| format!("{} → {}", CHAIN[i - 1].publisher, CHAIN[i].publisher))
        .chain([format!(
            "{} → {} (next tick)",
            HW_MOTORS.publisher, HW_SENSORS.publisher
        )]);
    labels.zip(hops_us(&stamps)).collect()
}

/// The hops between consecutive stamp maps (tick → ns) of one tick, then from the last map to
/// the first one of the next tick; each in tick order, ticks missing on either side skipped.
fn hops_us(stamps: &[HashMap<u64, f64>]) -> Vec<Vec<f64>> {
    let hop = |from: &HashMap<u64, f64>, to: &HashMap<u64, f64>, next: u64| {
        let mut d: Vec<(u64, f64)> = from
            .iter()
            .filter_map(|(k, a)| {
                let b = to.get(&(k + next))?;
                (b >= a).then_some((*k, (b - a) * 1e-3))
            })
            .collect();
        d.sort_by_key(|(k, _)| *k);
        d.into_iter().map(|(_, v)| v).collect()
    };
    let n = stamps.len();
    let mut out: Vec<Vec<f64>> = (1..n).map(|i| hop(&stamps[i - 1], &stamps[i], 0)).collect();
    if n > 0 {
        out.push(hop(&stamps[n - 1], &stamps[0], 1));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hops_follow_the_chain_and_wrap_to_the_next_tick() {
        let map = |v: &[(u64, f64)]| v.iter().copied().collect::<HashMap<_, _>>();
        let stamps = [
            map(&[(0, 1_000.0), (1, 10_000.0), (2, 20_000.0)]),
            map(&[(0, 3_000.0), (1, 14_000.0)]),
            map(&[(0, 4_000.0), (1, 15_000.0), (2, 26_000.0)]),
        ];
        let hops = hops_us(&stamps);
        assert_eq!(hops.len(), 3);
        assert_eq!(hops[0], vec![2.0, 4.0], "tick 2 has no second sample");
        assert_eq!(hops[1], vec![1.0, 1.0]);
        assert_eq!(
            hops[2],
            vec![6.0, 5.0],
            "last of tick k to first of tick k + 1"
        );
    }
}
