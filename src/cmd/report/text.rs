//! The report as text for a person: one line per fact, labels in one column, numbers with their
//! units, enum values in words (`optimal 328`, `safe brake 12`), and nothing of Rust's debug
//! formatting.

use super::model::{Quantiles, Report, TopicTicks};
use std::collections::BTreeMap;
use std::fmt::Write;

/// Width of the label column.
const LABEL: usize = 28;

/// The text of one trace's report, ending in a newline.
pub fn render(r: &Report) -> String {
    let mut s = String::new();
    match &r.damage {
        Some(d) => line(&mut s, format!("{}: damaged: {d}", r.path)),
        None if r.trace_status == "incomplete" => line(
            &mut s,
            format!(
                "{}: incomplete: its writer did not finish it (no footer)",
                r.path
            ),
        ),
        None => line(&mut s, format!("{}: complete", r.path)),
    }
    line(&mut s, format!("run: {}", run_line(r)));
    topics(&mut s, r);
    optimiser(&mut s, r);
    commands(&mut s, r);
    slip(&mut s, r);
    latency(&mut s, r);
    s
}

fn line(s: &mut String, text: impl AsRef<str>) {
    s.push_str(text.as_ref());
    s.push('\n');
}

/// `label:` padded to the label column, then `value`.
fn labelled(s: &mut String, label: &str, value: impl AsRef<str>) {
    let _ = writeln!(s, "{:<LABEL$}{}", format!("{label}:"), value.as_ref());
}

fn run_line(r: &Report) -> String {
    let run = &r.run;
    let mut parts = Vec::new();
    if let Some(m) = &run.controller_mode {
        parts.push(format!("{m} control"));
    }
    if let Some(m) = &run.stack_mode {
        parts.push(m.clone());
    }
    if let Some(t) = &run.terrain {
        parts.push(format!("terrain {t}"));
    }
    if let Some(f) = run.friction {
        parts.push(format!("friction {f}"));
    }
    if let Some(seed) = run.seed {
        parts.push(format!("seed {seed}"));
    }
    if let Some(solver) = &run.solver {
        parts.push(format!("solver {solver}"));
    }
    if parts.is_empty() {
        format!("no `{}` metadata in the trace", recorder::RUN_METADATA)
    } else {
        parts.join(", ")
    }
}

fn topics(s: &mut String, r: &Report) {
    line(s, "topics:");
    let width = r
        .topics
        .iter()
        .map(|t| t.topic.chars().count())
        .chain(r.other_channels.iter().map(|c| c.topic.chars().count()))
        .max()
        .unwrap_or(0)
        + 2;
    for t in &r.topics {
        let _ = writeln!(s, "  {:<width$}{}", t.topic, topic_line(t));
    }
    if !r.other_channels.is_empty() {
        line(s, "other channels (not analysed):");
    }
    for c in &r.other_channels {
        let schema = if c.schema.is_empty() {
            "no schema".to_owned()
        } else {
            format!("schema {}", c.schema)
        };
        let _ = writeln!(s, "  {:<width$}{}, {schema}", c.topic, messages(c.messages));
    }
}

/// `328 messages, ticks 0..327, no gaps, no duplicates` and what else is wrong.
fn topic_line(t: &TopicTicks) -> String {
    if !t.recorded {
        return "not recorded".to_owned();
    }
    let ticks = match (t.first_tick, t.last_tick) {
        (Some(a), Some(b)) => format!("ticks {a}..{b}"),
        _ => "no ticks".to_owned(),
    };
    let gaps = match t.gaps.len() {
        0 => "no gaps".to_owned(),
        n => {
            let shown: Vec<String> = t
                .gaps
                .iter()
                .take(4)
                .map(|g| match g.first_tick == g.last_tick {
                    true => g.first_tick.to_string(),
                    false => format!("{}..{}", g.first_tick, g.last_tick),
                })
                .collect();
            let more = if n > 4 { ", …" } else { "" };
            format!(
                "{n} {} ({} ticks missing: {}{more})",
                plural(n, "gap", "gaps"),
                t.missing_ticks,
                shown.join(", ")
            )
        }
    };
    let dups = match t.duplicate_ticks.len() {
        0 => "no duplicates".to_owned(),
        n => {
            let shown: Vec<String> = t
                .duplicate_ticks
                .iter()
                .take(4)
                .map(u64::to_string)
                .collect();
            let more = if n > 4 { ", …" } else { "" };
            format!(
                "{n} duplicate {} ({}{more})",
                plural(n, "tick", "ticks"),
                shown.join(", ")
            )
        }
    };
    let mut out = format!("{}, {ticks}, {gaps}, {dups}", messages(t.messages));
    if t.out_of_order > 0 {
        let _ = write!(out, ", {} out of order", t.out_of_order);
    }
    if t.without_tick > 0 {
        let _ = write!(out, ", {} without a tick", t.without_tick);
    }
    out
}

/// `   328 messages`, `     1 message`: a count of messages, right-aligned.
fn messages(n: usize) -> String {
    format!("{n:6} {}", plural(n, "message", "messages"))
}

fn plural<'a>(n: usize, one: &'a str, many: &'a str) -> &'a str {
    if n == 1 { one } else { many }
}

/// `median 0.002, p99 0.017, max 0.017` with `decimals` and `unit` (`none` without values).
fn spread(q: Option<Quantiles>, decimals: usize, unit: &str) -> String {
    match q {
        Some(q) => format!(
            "median {:.decimals$}{unit}, p99 {:.decimals$}{unit}, max {:.decimals$}{unit}",
            q.p50, q.p99, q.max
        ),
        None => "none".to_owned(),
    }
}

/// `optimal 320, infeasible 8`: counts per value, in words.
fn counts(c: &BTreeMap<String, usize>) -> String {
    if c.is_empty() {
        return "none".to_owned();
    }
    c.iter()
        .map(|(name, n)| format!("{} {n}", name.replace('_', " ")))
        .collect::<Vec<_>>()
        .join(", ")
}

fn optimiser(s: &mut String, r: &Report) {
    let o = &r.optimiser;
    labelled(s, "optimiser µ", spread(o.mu, 3, ""));
    let source = match o.friction_source {
        "run" => "the run's",
        "--friction" => "from --friction",
        _ => "default",
    };
    labelled(
        s,
        "optimiser µ above friction",
        format!(
            "{} of {} ticks ({:.1} %) above µ = {} ({source}), {} without a finite µ",
            o.ticks_above_friction,
            o.ticks - o.ticks_without_finite_mu,
            o.ticks_above_friction_pct,
            o.friction,
            o.ticks_without_finite_mu
        ),
    );
    labelled(s, "optimiser solve time", spread(o.solve_time_us, 1, " µs"));
    labelled(s, "optimiser status per tick", counts(&o.status_ticks));
}

fn commands(s: &mut String, r: &Report) {
    let c = &r.controller;
    let controller = match (c.ticks, c.not_normal_ticks) {
        (0, _) => "no commands".to_owned(),
        (n, 0) => format!("all {n} ticks normal"),
        (n, bad) => {
            let other: BTreeMap<String, usize> = c
                .status_ticks
                .iter()
                .filter(|(k, _)| *k != "normal")
                .map(|(k, v)| (k.clone(), *v))
                .collect();
            format!("{bad} of {n} ticks not normal: {}", counts(&other))
        }
    };
    labelled(s, "controller", controller);
    let e = &r.readiness;
    let readiness = match (e.ticks, e.first_valid_tick) {
        (0, _) => "no state samples".to_owned(),
        (n, None) => format!("never valid in {n} ticks"),
        (n, Some(t)) => format!(
            "valid from tick {t}; {} of {n} ticks not valid",
            e.not_valid_ticks
        ),
    };
    labelled(s, "estimator", readiness);
    for w in &e.warnings {
        labelled(
            s,
            "readiness warning",
            format!(
                "tick {}: not valid for {:.2} s: {} ({:.4} {})",
                w.tick, w.not_valid_s, w.criterion, w.value, w.unit
            ),
        );
    }
    traction(s, r);
    let d = &r.driver;
    let driver = match d.ticks {
        0 => "no driver samples".to_owned(),
        n => format!(
            "{} of {n} ticks in its safe state ({})",
            d.safe_state_ticks,
            counts(&d.state_ticks)
        ),
    };
    labelled(s, "motor driver", driver);
}

fn traction(s: &mut String, r: &Report) {
    let Some(t) = &r.traction else { return };
    let wheels = |v: Vec<String>| v.join(", ");
    labelled(
        s,
        "traction spin",
        format!(
            "{} of {} ticks a wheel spinning, {} spin-limited, {} a wheel stalled",
            t.spin_ticks, t.ticks, t.spin_limited_ticks, t.stall_ticks
        ),
    );
    labelled(
        s,
        "traction capped per wheel",
        wheels(
            t.spin_limited_wheel_ticks
                .iter()
                .map(|(w, n)| format!("{w} {n}"))
                .collect(),
        ),
    );
    labelled(
        s,
        "traction µ estimate at end",
        wheels(
            t.mu_hat_final
                .iter()
                .map(|(w, m)| m.map_or(format!("{w} none"), |m| format!("{w} {m:.3}")))
                .collect(),
        ),
    );
    let min = t
        .setpoint_scale_min
        .map_or("none".to_owned(), |m| format!("{m:.3}"));
    labelled(
        s,
        "traction set-point",
        format!(
            "lowest scale {min}, below full speed in {} ticks",
            t.slowed_ticks
        ),
    );
    labelled(
        s,
        "traction recoveries",
        format!(
            "{} started; {} ticks backing off, {} retrying, {} of them on wheel rates",
            t.recoveries,
            t.backing_off_ticks,
            t.retrying_ticks + t.rate_retry_ticks,
            t.rate_retry_ticks
        ),
    );
    labelled(
        s,
        "traction heading",
        spread(t.heading_correction_nm, 3, " N·m"),
    );
}

fn slip(s: &mut String, r: &Report) {
    let Some(slip) = &r.slip else {
        labelled(s, "slip S", "no ground-truth sample");
        return;
    };
    let mut at = Vec::new();
    if let Some(t) = slip.time_s {
        at.push(format!("{t:.2} s"));
    }
    if let Some(d) = slip.distance_m {
        at.push(format!("{d:.3} m"));
    }
    let over = if at.is_empty() {
        String::new()
    } else {
        format!(" over {}", at.join(" and "))
    };
    labelled(s, "slip S", format!("{:.4} m{over}", slip.total_slip_m));
    for (wheel, v) in slip.wheel_slip_m.iter() {
        let value = v.map_or("not recorded".to_owned(), |v| format!("{v:.4} m"));
        let _ = writeln!(s, "  {:<w$}{value}", wheel, w = LABEL - 2);
    }
}

fn latency(s: &mut String, r: &Report) {
    let l = &r.latency;
    // The label column: wide enough for every hop under its heading, numbers aligned below
    // the headings.
    let width = l
        .hops
        .iter()
        .map(|h| h.label.chars().count() + 6)
        .chain([LABEL + 6])
        .max()
        .unwrap_or(LABEL);
    let row = |s: &mut String, indent: usize, label: &str, q: Quantiles| {
        let w = width - indent;
        let _ = writeln!(
            s,
            "{:indent$}{label:<w$}{:>8.0}{:>8.0}{:>8.0}",
            "", q.p50, q.p99, q.max
        );
    };
    let _ = writeln!(
        s,
        "{:<width$}{:>8}{:>8}{:>8}",
        "latency (µs):", "median", "p99", "max"
    );
    match l.end_to_end_us {
        Some(q) => row(s, 2, "sensor sample to motor command", q),
        None => line(s, "  sensor sample to motor command: none"),
    }
    if l.hops.is_empty() {
        line(s, "  per hop: none (only a lockstep trace has them)");
        return;
    }
    line(s, "  per hop (publisher to publisher, each tick):");
    for h in &l.hops {
        row(s, 4, &h.label, h.latency_us);
    }
}
