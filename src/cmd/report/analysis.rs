//! What a trace says about its run: the [`Report`] of a [`Loaded`] trace, from the recorder's
//! analyses (ticks, latency) and the payloads' own fields.

use super::model::*;
use super::read::{Loaded, OtherChannel};
use crate::cmd::compare::InOrder;
use recorder::{TickReport, Trace, chain_latencies_us, hop_latencies_us};
use shm_types::{ALL_TOPICS, HW_MOTORS, SIM_TRUTH, STATE, TORQUES, WHEEL_CMD, WHEEL_NAMES};
use std::collections::BTreeMap;

/// The report of `loaded`, its µ compared with `friction` when given.
pub fn analyse(loaded: &Loaded, friction: Option<f64>) -> Report {
    let trace = &loaded.trace;
    let run = run_info(loaded);
    let (friction, friction_source) = match (friction, run.friction) {
        (Some(f), _) => (f, "--friction"),
        (None, Some(f)) => (f, "run"),
        (None, None) => (DEFAULT_FRICTION, "default"),
    };
    Report {
        path: loaded.path.display().to_string(),
        trace_status: match (&trace.damage, trace.complete) {
            (Some(_), _) => "damaged",
            (None, false) => "incomplete",
            (None, true) => "complete",
        },
        damage: trace.damage.clone(),
        topics: ALL_TOPICS
            .iter()
            .map(|t| topic_ticks(trace, t.name))
            .collect(),
        other_channels: loaded.other.iter().map(other_channel).collect(),
        optimiser: optimiser(trace, friction, friction_source),
        controller: status_counts(trace, WHEEL_CMD.name, "status"),
        readiness: readiness(trace),
        traction: traction(trace),
        driver: driver_counts(trace),
        slip: slip(trace),
        latency: latency(trace),
        run,
    }
}

fn run_info(loaded: &Loaded) -> RunInfo {
    let text = |k: &str| loaded.run_metadata(k).map(str::to_owned);
    let terrain = loaded
        .terrain_config()
        .and_then(|r| r.map_err(|e| tracing::warn!("{e:#}")).ok());
    RunInfo {
        controller_mode: text("controller_mode"),
        stack_mode: text("stack_mode"),
        seed: loaded.run_metadata("seed").and_then(|s| s.parse().ok()),
        solver: text("solver"),
        terrain: terrain.as_ref().map(terrain_name),
        friction: terrain.as_ref().map(|t| t.friction),
    }
}

/// A terrain as the report names it: its kind, with the seed of a generated one and the file
/// of a loaded one.
pub fn terrain_name(t: &rover_config::Terrain) -> String {
    use rover_config::TerrainKind as K;
    match t.kind {
        K::Flat => "flat".to_owned(),
        K::Slope => format!("slope {}°", t.slope_deg),
        K::Type1 => format!("type1 seed {}", t.seed),
        K::Type2 => format!("type2 seed {}", t.seed),
        K::Profile => format!("profile {}", t.file),
        K::Heightmap => format!("heightmap {}", t.file),
    }
}

fn topic_ticks(trace: &Trace, topic: &'static str) -> TopicTicks {
    let r: TickReport = trace.check_ticks(topic);
    TopicTicks {
        topic,
        recorded: trace.topics.contains_key(topic),
        messages: r.count,
        first_tick: r.first,
        last_tick: r.last,
        gaps: r
            .gaps
            .iter()
            .map(|g| Gap {
                first_tick: *g.start(),
                last_tick: *g.end(),
            })
            .collect(),
        missing_ticks: r.missing,
        duplicate_ticks: r.duplicates,
        out_of_order: r.out_of_order,
        without_tick: r.without_tick,
    }
}

fn other_channel(c: &OtherChannel) -> OtherChannelReport {
    OtherChannelReport {
        topic: c.topic.clone(),
        schema: c.schema.clone(),
        messages: c.messages,
    }
}

/// The finite values of `key` of every message of `topic`.
fn finite(trace: &Trace, topic: &str, key: &str) -> Vec<f64> {
    trace
        .messages(topic)
        .iter()
        .filter_map(|m| m.value[key].as_f64())
        .filter(|v| v.is_finite())
        .collect()
}

/// `EqualTorques` → `equal_torques`: an enum value as the report's keys name it.
pub fn snake_case(name: &str) -> String {
    let mut out = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.extend(c.to_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// Messages of `topic` per value of the string field `key` (`unknown` where it is missing).
fn counts(trace: &Trace, topic: &str, key: &str) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for m in trace.messages(topic) {
        let name = m.value[key]
            .as_str()
            .map_or("unknown".to_owned(), snake_case);
        *out.entry(name).or_insert(0) += 1;
    }
    out
}

fn optimiser(trace: &Trace, friction: f64, friction_source: &'static str) -> Optimiser {
    let ticks = trace.messages(TORQUES.name).len();
    let mu = finite(trace, TORQUES.name, "mu");
    let above = mu.iter().filter(|m| **m > friction).count();
    Optimiser {
        ticks,
        ticks_above_friction: above,
        ticks_above_friction_pct: 100.0 * above as f64 / mu.len().max(1) as f64,
        ticks_without_finite_mu: ticks - mu.len(),
        mu: Quantiles::of(mu),
        friction,
        friction_source,
        solve_time_us: Quantiles::of(
            finite(trace, TORQUES.name, "solve_ns")
                .into_iter()
                .map(|ns| ns * 1e-3)
                .collect(),
        ),
        status_ticks: counts(trace, TORQUES.name, "status"),
    }
}

fn status_counts(trace: &Trace, topic: &str, key: &str) -> StatusCounts {
    let status_ticks = counts(trace, topic, key);
    StatusCounts {
        ticks: trace.messages(topic).len(),
        not_normal_ticks: status_ticks
            .iter()
            .filter(|(s, _)| *s != "normal")
            .map(|(_, n)| n)
            .sum(),
        status_ticks,
    }
}

/// The estimate's readiness from `rover/state`: the first valid tick, and a warning where a
/// spell without a valid state first carries `ready_warning` (once per spell).
fn readiness(trace: &Trace) -> Readiness {
    let states = trace.messages(STATE.name);
    let valid = |m: &serde_json::Value| m["status"].as_str() == Some("Valid");
    let mut warnings = Vec::new();
    let mut warned = false;
    for m in states {
        let v = &m.value;
        if valid(v) {
            warned = false;
            continue;
        }
        if warned || v["ready_warning"].as_u64().unwrap_or(0) == 0 {
            continue;
        }
        warned = true;
        let criterion = shm_types::NotReady::ALL
            .into_iter()
            .find(|n| serde_json::to_value(n).ok().as_ref() == Some(&v["not_ready"]))
            .unwrap_or_default();
        let (what, unit) = criterion.describe();
        warnings.push(ReadinessWarning {
            tick: v["header"]["tick"].as_u64().unwrap_or(0),
            not_valid_s: v["not_ready_s"].as_f64().unwrap_or(f64::NAN),
            criterion: what.to_owned(),
            value: v["not_ready_value"].as_f64().unwrap_or(f64::NAN),
            unit: unit.to_owned(),
        });
    }
    Readiness {
        ticks: states.len(),
        not_valid_ticks: states.iter().filter(|m| !valid(&m.value)).count(),
        first_valid_tick: states
            .iter()
            .find(|m| valid(&m.value))
            .and_then(|m| m.value["header"]["tick"].as_u64()),
        warnings,
    }
}

/// Bits of `spin_flags`: spinning wheels in bits 0..6, stalled ones from bit 8, capped ones
/// from bit 16 (as the controller sets them).
const SPIN_MASK: u64 = 0x3f;
const STALL_SHIFT: u64 = 8;
const CAPPED_SHIFT: u64 = 16;

fn traction(trace: &Trace) -> Option<TractionDecisions> {
    let cmds: Vec<&serde_json::Value> = trace
        .messages(WHEEL_CMD.name)
        .iter()
        .map(|m| &m.value)
        .filter(|v| v["mode"].as_str() == Some("Traction"))
        .collect();
    let last = cmds.last()?;
    let flags = |v: &serde_json::Value| v["spin_flags"].as_u64().unwrap_or(0);
    let count = |f: &dyn Fn(&serde_json::Value) -> bool| cmds.iter().filter(|v| f(v)).count();
    let scale = |v: &serde_json::Value| v["setpoint_scale"].as_f64();
    let phase = |v: &serde_json::Value| v["recovery_phase"].as_u64();
    // `recovery` counts per incarnation: a drop is a restarted controller counting afresh.
    let mut recoveries = 0;
    let mut prev = 0;
    for v in &cmds {
        let n = v["recovery"].as_u64().unwrap_or(prev);
        recoveries += if n >= prev { n - prev } else { n };
        prev = n;
    }
    Some(TractionDecisions {
        ticks: cmds.len(),
        spin_ticks: count(&|v| flags(v) & SPIN_MASK != 0),
        spin_limited_ticks: count(&|v| flags(v) >> CAPPED_SHIFT & SPIN_MASK != 0),
        spin_limited_wheel_ticks: InOrder(
            WHEEL_NAMES
                .iter()
                .enumerate()
                .map(|(i, w)| {
                    let n = count(&|v| flags(v) >> (CAPPED_SHIFT + i as u64) & 1 != 0);
                    ((*w).to_owned(), n)
                })
                .collect(),
        ),
        stall_ticks: count(&|v| flags(v) >> STALL_SHIFT & SPIN_MASK != 0),
        mu_hat_final: InOrder(
            WHEEL_NAMES
                .iter()
                .enumerate()
                .map(|(i, w)| ((*w).to_owned(), last["mu_hat"][i].as_f64()))
                .collect(),
        ),
        setpoint_scale_min: cmds
            .iter()
            .filter_map(|v| scale(v))
            .filter(|s| *s > 0.0)
            .reduce(f64::min),
        slowed_ticks: count(&|v| scale(v).is_some_and(|s| s < 1.0)),
        recoveries,
        backing_off_ticks: count(&|v| phase(v) == Some(1)),
        retrying_ticks: count(&|v| phase(v) == Some(2)),
        rate_retry_ticks: count(&|v| phase(v) == Some(3)),
        heading_correction_nm: Quantiles::of(
            cmds.iter()
                .filter_map(|v| v["heading_correction_nm"].as_f64())
                .filter(|x| x.is_finite())
                .map(f64::abs)
                .collect(),
        ),
    })
}

fn driver_counts(trace: &Trace) -> DriverCounts {
    let state_ticks = counts(trace, HW_MOTORS.name, "state");
    DriverCounts {
        ticks: trace.messages(HW_MOTORS.name).len(),
        safe_state_ticks: state_ticks
            .iter()
            .filter(|(s, _)| s.starts_with("safe"))
            .map(|(_, n)| n)
            .sum(),
        state_ticks,
    }
}

fn slip(trace: &Trace) -> Option<Slip> {
    let last = trace.messages(SIM_TRUTH.name).last()?;
    let v = &last.value;
    let per_wheel: Vec<Option<f64>> = (0..WHEEL_NAMES.len())
        .map(|i| v["wheel_slip_total_m"][i].as_f64())
        .collect();
    Some(Slip {
        tick: v.pointer("/header/tick").and_then(|t| t.as_u64()),
        time_s: v["time_s"].as_f64(),
        distance_m: v["distance_m"].as_f64(),
        total_slip_m: per_wheel.iter().flatten().sum(),
        wheel_slip_m: InOrder(
            WHEEL_NAMES
                .iter()
                .map(|w| (*w).to_owned())
                .zip(per_wheel)
                .collect(),
        ),
    })
}

fn latency(trace: &Trace) -> Latency {
    let hops = hop_latencies_us(trace)
        .into_iter()
        .filter_map(|(label, v)| {
            let latency_us = Quantiles::of(v)?;
            let next_tick = label.ends_with("(next tick)");
            let ends = label.trim_end_matches("(next tick)").trim();
            let (from, to) = ends.split_once('→').unwrap_or((ends, ""));
            Some(Hop {
                from: from.trim().to_owned(),
                to: to.trim().to_owned(),
                next_tick,
                label,
                latency_us,
            })
        })
        .collect();
    Latency {
        end_to_end_us: Quantiles::of(chain_latencies_us(trace)),
        hops,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enum_names_become_snake_case() {
        assert_eq!(snake_case("Optimal"), "optimal");
        assert_eq!(snake_case("EqualTorques"), "equal_torques");
        assert_eq!(snake_case("SafeZeroTorque"), "safe_zero_torque");
    }
}
