//! `rover chaos`: a seeded fault campaign against whole stacks, with the safety invariants
//! checked from each run's trace and summary.
//!
//! It runs `--runs` stacks (lockstep and real time in turn, or one of them: `--mode`) of the
//! launch description (`--set terrain.kind=slope` and the like for other ground) and
//! injects `--faults` faults in all into them by PID: SIGKILL, SIGSTOP for a while then SIGCONT,
//! SIGKILL of two processes at once, and a busy machine with one process squeezed onto a core
//! (`--kinds`), going round the sensor, estimator, optimiser, controller, motor driver and
//! recorder ([`plan`]). Then, per run ([`check`]):
//! - the driver is never armed past its deadline, and safe within `deadline_periods` of the
//!   last fresh command;
//! - the rover never rolls back more than 5 mm, nor goes faster than 1.5× the set speed;
//! - a killed process's successor publishes (the recorder: records) before the run ends; how
//!   soon is reported, not bounded, since on a busy machine it is the load's as much as the
//!   stack's (while it is down the driver's safe state is what is checked);
//! - the trace reads to its end and lacks nothing of the simulator's ticks (in real time:
//!   outside the recorder's own outages);
//! - no process restarts more often than kills and stops hit it;
//! - the run ends as it was ended: the injector interrupts it (SIGINT, as Ctrl-C) once its
//!   faults are over, the summary says `interrupted`, the trace reaches the last tick, and
//!   nothing (process, shared memory, lock) is left behind.
//!
//! Each process's restart budget is raised to twice the run's faults, so that the budget (which
//! has a test of its own) never ends a campaign's run.

mod check;
mod inject;
mod plan;

use crate::cmd::common::LaunchArgs;
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Duration;

/// `rover chaos [FILE] --runs N --faults K --seed S [--set k=v]... [--summary-json OUT]`
#[derive(clap::Args, Debug)]
pub struct ChaosArgs {
    #[command(flatten)]
    launch: LaunchArgs,
    /// Stacks to run, in the time modes of `--mode` in turn.
    #[arg(long, default_value_t = 2)]
    runs: usize,
    /// Time modes of the runs: `both` alternates lockstep and real time.
    #[arg(long, value_enum, default_value_t = ModeChoice::Both)]
    mode: ModeChoice,
    /// Faults to inject in all, shared out over the runs.
    #[arg(long, default_value_t = 12)]
    faults: usize,
    /// Seed of the fault plan (and, plus the run's index, of each run's sensor noise).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The kinds of fault, comma-separated (every kind by default).
    #[arg(long, value_enum, value_delimiter = ',', value_name = "KIND,...")]
    kinds: Vec<plan::KindChoice>,
    /// Every stop lasts this long (s); random within 0.1–2.5 s otherwise.
    #[arg(long, value_name = "SECONDS")]
    stop_s: Option<f64>,
    /// Directory for each run's trace, summary and logs.
    #[arg(long, value_name = "DIR", default_value = "runs/chaos")]
    out: PathBuf,
    /// Also write the campaign's results as JSON to this file.
    #[arg(long, value_name = "PATH")]
    summary_json: Option<PathBuf>,
}

/// `--mode`: which time modes the runs use.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeChoice {
    /// Every run lockstep.
    Lockstep,
    /// Every run real time.
    Realtime,
    /// Lockstep and real time in turn.
    Both,
}

impl ModeChoice {
    fn modes(self) -> Vec<rover_config::TimeMode> {
        use rover_config::TimeMode::{Lockstep, Realtime};
        match self {
            Self::Lockstep => vec![Lockstep],
            Self::Realtime => vec![Realtime],
            Self::Both => vec![Lockstep, Realtime],
        }
    }
}

/// One run's line of the results.
#[derive(Debug, Serialize)]
struct RunReport {
    run: usize,
    mode: String,
    dir: String,
    faults: Vec<String>,
    wall_s: f64,
    #[serde(flatten)]
    figures: check::Figures,
}

/// The campaign's results: what `--summary-json` writes.
#[derive(Debug, Serialize)]
struct Campaign {
    runs: usize,
    faults: usize,
    restarts: u64,
    violations: Vec<check::Violation>,
    max_time_to_safe_periods: u64,
    max_restart_ms: f64,
    max_backward_m: f64,
    max_speed_mps: f64,
    ticks_lost: u64,
    seed: u64,
    by_run: Vec<RunReport>,
}

/// Entry point of `rover chaos`: exits non-zero on any violation.
pub fn run(args: &ChaosArgs) -> Result<()> {
    if args.runs == 0 {
        bail!("--runs must be at least 1");
    }
    if let Some(s) = args.stop_s
        && !(s.is_finite() && s > 0.0 && s <= 60.0)
    {
        bail!("--stop-s must be in (0, 60] seconds, got {s}");
    }
    let cfg = args.launch.load()?;
    let stop = args.stop_s.map(Duration::from_secs_f64);
    let plans = plan::plan(
        args.runs,
        args.faults,
        args.seed,
        stop,
        &args.mode.modes(),
        &args.kinds,
    );
    let mut launch: Vec<String> = args
        .launch
        .path()
        .map(|p| vec![p.display().to_string()])
        .unwrap_or_default();
    for s in &args.launch.set {
        launch.push("--set".into());
        launch.push(s.clone());
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let out = std::fs::canonicalize(&args.out)?;
    let mut campaign = Campaign {
        runs: args.runs,
        faults: 0,
        restarts: 0,
        violations: Vec::new(),
        max_time_to_safe_periods: 0,
        max_restart_ms: 0.0,
        max_backward_m: 0.0,
        max_speed_mps: 0.0,
        ticks_lost: 0,
        seed: args.seed,
        by_run: Vec::new(),
    };
    crate::cmd::output::print(&format!(
        "{:>3}  {:<8}  {:>6}  {:>8}  {:>11}  {:>10}  {:>10}  {:>9}  {:>6}  {:>10}  {}\n",
        "run",
        "mode",
        "faults",
        "restarts",
        "outcome",
        "backward",
        "top speed",
        "restart",
        "safe",
        "ticks lost",
        "violations"
    ))?;
    for (i, plan) in plans.iter().enumerate() {
        let dir = out.join(format!("run{i}"));
        let sets = inject::overrides(plan, i, args.seed, &dir);
        // Below the table's level: a line between its rows would break it up.
        tracing::debug!(
            "run {i}: {} faults, {}, in {}",
            plan.faults.len(),
            plan.mode.name(),
            dir.display()
        );
        let prefix = inject::run_prefix(i, args.seed);
        let result = inject::run_one(&launch, &sets, &prefix, plan, &dir)?;
        let mut c = cfg.clone();
        c.stack.mode = plan.mode;
        let (figures, violations) = check::check(
            i,
            &result,
            c.motor_driver.deadline_periods,
            c.controller.speed_mps,
            plan.mode == rover_config::TimeMode::Lockstep,
        );
        crate::cmd::output::print(&format!(
            "{i:>3}  {:<8}  {:>6}  {:>8}  {:>11}  {:>8.2} mm  {:>6.3} m/s  {:>6.0} ms  {:>6}  {:>10}  {}\n",
            plan.mode.name(),
            result.injected.len(),
            figures.restarts,
            figures.outcome,
            figures.max_backward_m * 1000.0,
            figures.max_speed_mps,
            figures.max_restart_ms,
            figures.max_time_to_safe_periods,
            figures.ticks_lost,
            violations.len()
        ))?;
        for v in &violations {
            crate::cmd::output::print(&format!(
                "       {} (fault {}, tick {}): {}\n",
                v.invariant,
                v.fault.map_or("-".into(), |f| f.to_string()),
                v.tick.map_or("-".into(), |t| t.to_string()),
                v.detail
            ))?;
        }
        campaign.faults += result.injected.len();
        campaign.restarts += figures.restarts;
        campaign.max_time_to_safe_periods = campaign
            .max_time_to_safe_periods
            .max(figures.max_time_to_safe_periods);
        campaign.max_restart_ms = campaign.max_restart_ms.max(figures.max_restart_ms);
        campaign.max_backward_m = campaign.max_backward_m.max(figures.max_backward_m);
        campaign.max_speed_mps = campaign.max_speed_mps.max(figures.max_speed_mps);
        campaign.ticks_lost += figures.ticks_lost;
        campaign.violations.extend(violations);
        campaign.by_run.push(RunReport {
            run: i,
            mode: plan.mode.name().to_owned(),
            dir: dir.display().to_string(),
            faults: result.injected.iter().map(check::describe).collect(),
            wall_s: result.wall_s,
            figures,
        });
    }
    crate::cmd::output::print(
        "outcome `interrupted`: the injector ends every run once its faults are over (expected)\n",
    )?;
    crate::cmd::output::print(&format!(
        "{} runs, {} faults, {} restarts: {} violations; safe within {} periods, successors \
         within {:.0} ms, rolled back at most {:.2} mm, at most {:.3} m/s, {} ticks lost\n",
        campaign.runs,
        campaign.faults,
        campaign.restarts,
        campaign.violations.len(),
        campaign.max_time_to_safe_periods,
        campaign.max_restart_ms,
        campaign.max_backward_m * 1000.0,
        campaign.max_speed_mps,
        campaign.ticks_lost
    ))?;
    if let Some(p) = &args.summary_json {
        crate::launcher::write_json(p, &campaign)?;
    }
    if !campaign.violations.is_empty() {
        bail!(
            "{} violations (traces and logs in {})",
            campaign.violations.len(),
            out.display()
        );
    }
    Ok(())
}
