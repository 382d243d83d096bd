//! `rover report TRACE.mcap`: what a recorded run did, read back from its trace.
//!
//! Per topic: messages and tick continuity; the optimiser's achieved friction demand µ and solve
//! time; the controller's degraded ticks; the driver's safe-state ticks; slip per wheel and the
//! sensor-to-motor latency, and in lockstep the latency of each hop of the chain. Works on a trace
//! whose recorder was killed (every closed chunk).

use crate::launcher::quantiles;
use anyhow::{Context, Result};
use recorder::Trace;
use recorder::{chain_latencies_us, hop_latencies_us};
use shm_types::{ALL_TOPICS, WHEEL_NAMES};
use std::path::PathBuf;

/// `rover report TRACE.mcap [--friction MU]`
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// The MCAP trace of a run.
    trace: PathBuf,
    /// Friction coefficient to compare the optimiser's µ against (default: the run's own, from
    /// the trace's metadata, else 0.7).
    #[arg(long)]
    friction: Option<f64>,
}

fn field(trace: &Trace, topic: &str, key: &str) -> Vec<f64> {
    trace
        .messages(topic)
        .iter()
        .filter_map(|m| m.value[key].as_f64())
        .collect()
}

fn count_str(trace: &Trace, topic: &str, key: &str, pred: impl Fn(&str) -> bool) -> usize {
    trace
        .messages(topic)
        .iter()
        .filter(|m| m.value[key].as_str().is_some_and(&pred))
        .count()
}

fn run_friction(trace: &Trace) -> Option<f64> {
    let launch = trace.metadata(recorder::RUN_METADATA)?.get("launch_toml")?;
    let cfg: rover_config::LaunchConfig = toml::from_str(launch).ok()?;
    Some(cfg.terrain.friction)
}

/// Entry point of `rover report`.
pub fn run(args: &ReportArgs) -> Result<()> {
    let trace = recorder::read_trace(&args.trace)
        .with_context(|| format!("reading {}", args.trace.display()))?;
    println!(
        "{}: {}{}",
        args.trace.display(),
        if trace.complete {
            "complete"
        } else {
            "not finished by its writer"
        },
        trace
            .damage
            .as_ref()
            .map_or(String::new(), |d| format!(" ({d})"))
    );
    for t in ALL_TOPICS {
        let r = trace.check_ticks(t.name);
        println!(
            "  {:<18} {:6} messages, ticks {:?}..{:?}, {} gaps, {} duplicates",
            t.name,
            r.count,
            r.first,
            r.last,
            r.gaps.len(),
            r.duplicates.len()
        );
    }

    let friction = args
        .friction
        .or_else(|| run_friction(&trace))
        .unwrap_or(0.7);
    let mu = field(&trace, "rover/torques", "mu");
    let infinite = trace.messages("rover/torques").len() - mu.len();
    if let Some((med, p99, max)) = quantiles(mu.clone()) {
        let above = mu.iter().filter(|m| **m > friction).count();
        println!(
            "optimiser µ: median {med:.3}, p99 {p99:.3}, max {max:.3}; {above} ticks above the friction {friction} ({:.1}%), {infinite} without a finite µ",
            100.0 * above as f64 / mu.len().max(1) as f64
        );
    }
    let solve: Vec<f64> = field(&trace, "rover/torques", "solve_ns")
        .into_iter()
        .map(|n| n * 1e-3)
        .collect();
    if let Some((med, p99, max)) = quantiles(solve) {
        println!("optimiser solve time: median {med:.1} µs, p99 {p99:.1} µs, max {max:.1} µs");
    }
    let mut statuses = std::collections::BTreeMap::new();
    for m in trace.messages("rover/torques") {
        let s = m.value["status"].as_str().unwrap_or("?").to_string();
        *statuses.entry(s).or_insert(0usize) += 1;
    }
    println!("optimiser status per tick: {statuses:?}");
    let degraded = count_str(&trace, "rover/wheel_cmd", "status", |s| s != "Normal");
    println!("controller ticks degraded or without state: {degraded}");
    let safe = count_str(&trace, "rover/hw/motors", "state", |s| {
        s.starts_with("Safe")
    });
    println!("motor driver ticks in its safe state: {safe}");

    if let Some(last) = trace.messages("sim/truth").last() {
        let slip = &last.value["wheel_slip_total_m"];
        let total: f64 = (0..WHEEL_NAMES.len())
            .filter_map(|i| slip[i].as_f64())
            .sum();
        println!(
            "slip S {total:.4} m over {:.2} s and {:.3} m:",
            last.value["time_s"].as_f64().unwrap_or(0.0),
            last.value["distance_m"].as_f64().unwrap_or(0.0)
        );
        for (i, w) in WHEEL_NAMES.iter().enumerate() {
            println!("  {w:<12} {:.4} m", slip[i].as_f64().unwrap_or(f64::NAN));
        }
    }
    let lat = chain_latencies_us(&trace);
    if let Some((med, p99, max)) = quantiles(lat) {
        println!(
            "sensor sample to motor command: median {med:.0} µs, p99 {p99:.0} µs, max {max:.0} µs"
        );
    }
    let hops = hop_latencies_us(&trace);
    if !hops.is_empty() {
        println!("per hop (publisher to publisher, each tick):");
    }
    for (label, v) in hops {
        if let Some((med, p99, max)) = quantiles(v) {
            println!("  {label:<38} median {med:>6.0} µs, p99 {p99:>6.0} µs, max {max:>7.0} µs");
        }
    }
    Ok(())
}
