//! The invariants a campaign checks on each run, from its trace, its summary and the faults as
//! injected.

use super::inject::{Injected, RunResult};
use super::plan::Kind;
use recorder::invariants;
use serde::Serialize;

/// The rover may roll this far against the commanded direction (m).
pub const MAX_BACKWARD_M: f64 = 0.005;
/// Its speed may reach this multiple of `controller.speed_mps`.
pub const MAX_SPEED_FACTOR: f64 = 1.5;
/// In real time a killed recorder takes with it what it had received but not yet written and
/// the publishers' history no longer holds: samples stamped up to this long before the fault
/// (ns) count as its outage.
const RECORDER_BACKLOG_NS: u64 = 1_000_000_000;
/// After the fault ends, the successor may take this long to record again (ns).
const OUTAGE_TAIL_NS: u64 = 1_000_000_000;

/// One broken invariant.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Violation {
    /// The run (0-based).
    pub run: usize,
    /// The fault it follows (0-based), if it belongs to one.
    pub fault: Option<usize>,
    /// The simulator's tick where it shows, if it has one.
    pub tick: Option<u64>,
    /// Which invariant: `safe_state`, `backward`, `speed`, `restart`, `trace`, `outcome`
    /// (every run ends `interrupted` by the injector, or it ended otherwise), `left_behind`,
    /// `campaign`.
    pub invariant: String,
    /// What was seen.
    pub detail: String,
}

/// The figures of one run.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Figures {
    /// Largest ticks from the last command followed to the safe state.
    pub max_time_to_safe_periods: u64,
    /// Largest time from a kill to the successor's first publication (ms).
    pub max_restart_ms: f64,
    /// Largest roll against the commanded direction (m).
    pub max_backward_m: f64,
    /// Largest forward speed (m/s).
    pub max_speed_mps: f64,
    /// Ticks of the simulator's topics missing from the trace outside the recorder's outages.
    pub ticks_lost: u64,
    /// Restarts of the run.
    pub restarts: u64,
    /// The run's outcome.
    pub outcome: String,
}

/// The topic a process publishes, `None` for the recorder (it publishes nothing).
fn output_topic(process: &str) -> Option<&'static str> {
    shm_types::ALL_TOPICS
        .iter()
        .find(|t| t.publisher.name() == process)
        .map(|t| t.name)
}

/// Checks one run; `run` is its index, `deadline` the driver's `deadline_periods`, `speed` the
/// set speed (m/s); `lockstep`: the trace loses nothing, also across a recorder's outage.
pub fn check(
    run: usize,
    r: &RunResult,
    deadline: u64,
    speed: f64,
    lockstep: bool,
) -> (Figures, Vec<Violation>) {
    let mut v = Vec::new();
    let mut f = Figures::default();
    let mut flag = |fault: Option<usize>, tick: Option<u64>, invariant: &str, detail: String| {
        v.push(Violation {
            run,
            fault,
            tick,
            invariant: invariant.into(),
            detail,
        })
    };
    for p in &r.problems {
        flag(None, None, "campaign", p.clone());
    }
    // The injector interrupts every run once its faults are over.
    match &r.summary {
        Some(s) => {
            f.outcome = s["outcome"].as_str().unwrap_or("?").to_string();
            f.restarts = s["restarts"].as_u64().unwrap_or(0);
            if f.outcome != "interrupted" || r.exit_ok {
                let why = s["outcome_reason"].as_str().unwrap_or("");
                flag(None, None, "outcome", format!("{}: {why}", f.outcome));
            }
        }
        None => flag(None, None, "outcome", "no summary written".into()),
    }
    let left = left_behind(r);
    if !left.is_empty() {
        flag(None, None, "left_behind", left.join(", "));
    }
    let trace = match recorder::read_trace(&r.dir.join("trace.mcap")) {
        Ok(t) => t,
        Err(e) => {
            flag(None, None, "trace", format!("unreadable: {e}"));
            return (f, v);
        }
    };
    if let Some(d) = &trace.damage {
        flag(None, None, "trace", format!("damaged: {d}"));
    } else if !trace.complete {
        flag(None, None, "trace", "no summary or footer".into());
    }
    // The trace starts at tick 0 and, interrupted, goes on to the run's last tick.
    let ticks = trace.ticks(shm_types::SIM_TRUTH.name);
    if ticks.first() != Some(&0) {
        flag(
            None,
            ticks.first().copied(),
            "trace",
            format!("the trace starts at tick {:?}, not 0", ticks.first()),
        );
    }
    let last = ticks.last().copied();
    if let (Some(seen), last) = (r.last_tick, last)
        && last.is_none_or(|l| l < seen)
    {
        flag(
            None,
            Some(seen),
            "trace",
            format!("the trace ends at tick {last:?}, the run went on to {seen}"),
        );
    }

    let armed = invariants::armed_without_fresh_command(&trace, deadline);
    if let Some(&first) = armed.first() {
        flag(
            None,
            Some(first),
            "safe_state",
            format!(
                "the driver followed a command {deadline} or more ticks old, or none, at {} \
                 ticks (first {first})",
                armed.len()
            ),
        );
    }
    for (tick, periods) in invariants::time_to_safe_periods(&trace) {
        f.max_time_to_safe_periods = f.max_time_to_safe_periods.max(periods);
        if periods > deadline {
            flag(
                None,
                Some(tick),
                "safe_state",
                format!("safe {periods} periods after the last command (deadline {deadline})"),
            );
        }
    }
    f.max_backward_m = invariants::backward_excursion_m(&trace, speed < 0.0);
    if f.max_backward_m > MAX_BACKWARD_M {
        flag(
            None,
            None,
            "backward",
            format!("rolled back {:.4} m", f.max_backward_m),
        );
    }
    f.max_speed_mps = invariants::max_speed_mps(&trace);
    if f.max_speed_mps > MAX_SPEED_FACTOR * speed.abs() {
        flag(
            None,
            None,
            "speed",
            format!(
                "{:.4} m/s against a set speed of {speed} m/s",
                f.max_speed_mps
            ),
        );
    }

    for (i, inj) in r.injected.iter().enumerate() {
        if matches!(inj.fault.kind, Kind::Stop(_) | Kind::Load(_)) {
            continue;
        }
        for (name, &pid) in inj.fault.targets.iter().zip(&inj.pids) {
            let first = match output_topic(name) {
                Some(topic) => invariants::first_publish_after(&trace, topic, inj.at_ns, pid),
                None => invariants::first_message_after(&trace, inj.at_ns),
            };
            match first {
                // How soon is the machine's load as much as the stack's: reported, not bounded
                // (safety while it is down is the driver's, checked above).
                Some(t) => {
                    let ms = (t - inj.at_ns) as f64 * 1e-6;
                    f.max_restart_ms = f.max_restart_ms.max(ms);
                }
                None => flag(
                    Some(i),
                    Some(inj.tick),
                    "restart",
                    format!("{name}'s successor never published"),
                ),
            }
        }
    }

    // No process restarts that no kill (or stop, which the launcher may take for a hang) hit.
    if let Some(by) = r.summary.as_ref().map(|s| &s["restarts_by_process"])
        && let Some(by) = by.as_object()
    {
        for (name, n) in by {
            let n = n.as_u64().unwrap_or(0);
            let hit = r
                .injected
                .iter()
                .filter(|inj| !matches!(inj.fault.kind, Kind::Load(_)))
                .filter(|inj| inj.fault.targets.contains(&name.as_str()))
                .count() as u64;
            if n > hit {
                flag(
                    None,
                    None,
                    "restart",
                    format!("{name} restarted {n} times, killed or stopped {hit} times"),
                );
            }
        }
    }

    // The simulator publishes every tick and is never faulted: what its topics lack, the
    // recorder lost; in real time only its own outages may explain it, in lockstep nothing.
    let outages: Vec<(u64, u64)> = r
        .injected
        .iter()
        .filter(|_| !lockstep)
        .filter(|inj| {
            inj.fault
                .targets
                .contains(&rover_config::Process::Recorder.name())
        })
        .map(|inj| {
            (
                inj.at_ns.saturating_sub(RECORDER_BACKLOG_NS),
                inj.end_ns + OUTAGE_TAIL_NS,
            )
        })
        .collect();
    for topic in [shm_types::SIM_TRUTH.name, shm_types::HW_SENSORS.name] {
        let lost: Vec<u64> = invariants::missing_ticks(&trace, topic)
            .into_iter()
            .filter(|(_, at)| !outages.iter().any(|(a, b)| (*a..=*b).contains(at)))
            .map(|(k, _)| k)
            .collect();
        f.ticks_lost += lost.len() as u64;
        if let Some(&first) = lost.first() {
            flag(
                None,
                Some(first),
                "trace",
                format!(
                    "{} ticks of {topic} missing outside the recorder's outages",
                    lost.len()
                ),
            );
        }
    }
    let counter = |k: &str| r.summary.as_ref().and_then(|s| s[k].as_u64());
    if let (Some(ticks), Some(missed)) = (counter("ticks"), counter("missed_commands"))
        && let Some(n) = invariants::command_tail_lost(&trace, ticks, missed)
    {
        f.ticks_lost += n;
        flag(
            None,
            Some(ticks.saturating_sub(n)),
            "trace",
            format!(
                "the last {n} ticks of {} missing",
                shm_types::HW_MOTORS.name
            ),
        );
    }
    (f, v)
}

/// Processes, shared-memory files and the lock the run left behind.
fn left_behind(r: &RunResult) -> Vec<String> {
    let mut left: Vec<String> = rover_runtime::processes_naming(&r.dir)
        .into_iter()
        .map(|pid| format!("process {pid}"))
        .collect();
    for f in rover_runtime::run_files(&r.prefix) {
        left.push(f.display().to_string());
    }
    let lock = crate::launcher::lock_path(&r.prefix);
    if lock.exists() {
        left.push(lock.display().to_string());
    }
    left
}

/// A fault's description for the table.
pub fn describe(inj: &Injected) -> String {
    format!("{} {}", inj.fault.kind.name(), inj.fault.targets.join("+"))
}
