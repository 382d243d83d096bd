//! Running a campaign's planned runs as whole stacks, `jobs` at a time, each result saved the
//! moment it exists so that a re-run skips what is done.

use super::row::RunRow;
use super::spec::PlannedRun;
use crate::launcher::{self, Options, Outcome, Summary};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use rover_config::LaunchConfig;
use serde::{Deserialize, Serialize};
use shm_types::WHEEL_NAMES;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What `DIR/runs/<id>.json` holds: the row of `runs.csv` and the whole launch summary.
#[derive(Debug, Serialize, Deserialize)]
pub struct SavedRun {
    /// The row.
    pub row: RunRow,
    /// The launch summary, as `rover launch --summary-json` writes it.
    pub summary: serde_json::Value,
}

/// Where a run's result lives.
pub fn result_path(dir: &Path, id: &str) -> PathBuf {
    dir.join("runs").join(format!("{id}.json"))
}

/// Where a kept trace lives.
pub fn trace_path(dir: &Path, id: &str) -> PathBuf {
    dir.join("traces").join(format!("{id}.mcap"))
}

/// The saved row of a run, if it has one that reads.
pub fn saved_row(dir: &Path, id: &str) -> Option<RunRow> {
    let text = std::fs::read_to_string(result_path(dir, id)).ok()?;
    serde_json::from_str::<SavedRun>(&text).ok().map(|s| s.row)
}

/// The row of `runs.csv` of a run's summary.
pub fn row_of(run: &PlannedRun, s: &Summary) -> RunRow {
    let w = s.wheel_slip_m;
    debug_assert_eq!(WHEEL_NAMES[0], "front");
    RunRow {
        terrain: run.terrain.clone(),
        seed: run.seed,
        friction: run.friction,
        mode: run.label.clone(),
        replicate: run.replicate,
        outcome: s.outcome.as_str().to_string(),
        total_slip_m: s.total_slip_m,
        slip_front_m: w[0],
        slip_left_front_m: w[1],
        slip_left_rear_m: w[2],
        slip_right_front_m: w[3],
        slip_right_rear_m: w[4],
        slip_rear_m: w[5],
        contact_slip_m: s.contact_slip_m,
        distance_m: s.distance_m,
        final_x_m: s.final_position_m[0],
        final_y_m: s.final_position_m[1],
        final_z_m: s.final_position_m[2],
        duration_s: s.duration_s,
        energy_j: s.motor_energy_j,
    }
}

/// The launch description of one run: the campaign's base file and overrides, the run's own
/// keys, a prefix of its own, and the recorder on only for a kept trace.
pub fn run_config(
    base: &crate::cmd::common::LaunchArgs,
    run: &PlannedRun,
    prefix: &str,
    dir: &Path,
) -> Result<LaunchConfig> {
    let mut args = base.clone();
    // The spec's keys first, the command line's last: `--set` wins.
    let cli = std::mem::take(&mut args.set);
    args.set = run.set.clone();
    args.set.extend(cli);
    args.set.push(format!("stack.prefix=\"{prefix}\""));
    let trace = trace_path(dir, &run.id);
    args.set.push(format!(
        "recorder.path={}",
        toml::Value::String(trace.to_string_lossy().to_string())
    ));
    let mut cfg = args
        .load()
        .with_context(|| format!("the launch description of run {}", run.id))?;
    if !run.keep_trace {
        cfg.processes = cfg.process_table();
        for p in &mut cfg.processes {
            if p.name == rover_config::Process::Recorder {
                p.enabled = false;
            }
        }
    }
    Ok(cfg)
}

/// Counts of one execution.
#[derive(Debug, Default)]
pub struct Executed {
    /// Runs that ran now.
    pub ran: usize,
    /// Runs that could not be run (their errors, by id).
    pub failed: Vec<(String, String)>,
    /// Whether SIGINT/SIGTERM stopped the campaign early.
    pub interrupted: bool,
}

/// Runs every run of `pending`, `jobs` at a time, saving each result under `dir`.
pub fn execute(
    base: &crate::cmd::common::LaunchArgs,
    pending: &[PlannedRun],
    dir: &Path,
    jobs: usize,
    quiet: bool,
) -> Result<Executed> {
    std::fs::create_dir_all(dir.join("runs"))
        .with_context(|| format!("creating {}", dir.join("runs").display()))?;
    std::fs::create_dir_all(dir.join("traces"))
        .with_context(|| format!("creating {}", dir.join("traces").display()))?;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(pending.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs [{elapsed_precise} < {eta_precise}] {msg}",
        )
        .expect("a valid template"),
    );
    rover_runtime::install_termination_handler();
    let next = AtomicUsize::new(0);
    let result = Mutex::new(Executed::default());
    let token = std::process::id() % 100_000;
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(|| {
                loop {
                    if rover_runtime::terminating() {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(run) = pending.get(i) else { break };
                    let prefix = format!("cp{token}_{i}");
                    // Every message of the launcher about this run names it.
                    let span = tracing::error_span!("run", id = %run.id).entered();
                    let outcome = run_one(base, run, &prefix, dir);
                    drop(span);
                    let mut r = result.lock().unwrap_or_else(|e| e.into_inner());
                    match outcome {
                        Ok(Some(o)) => {
                            r.ran += 1;
                            if o != Outcome::Finished {
                                bar.set_message(format!("{}: {}", run.id, o.as_str()));
                            }
                        }
                        Ok(None) => r.interrupted = true,
                        Err(e) => r.failed.push((run.id.clone(), format!("{e:#}"))),
                    }
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let mut r = result.into_inner().unwrap_or_else(|e| e.into_inner());
    r.interrupted |= rover_runtime::terminating();
    Ok(r)
}

/// One run; `None` when it was interrupted (nothing is saved: it runs again next time).
fn run_one(
    base: &crate::cmd::common::LaunchArgs,
    run: &PlannedRun,
    prefix: &str,
    dir: &Path,
) -> Result<Option<Outcome>> {
    let cfg = run_config(base, run, prefix, dir)?;
    let summary = launcher::execute(
        &cfg,
        &Options {
            run_dir: None,
            quiet: true,
            inputs: base.path().into_iter().collect(),
        },
    )?;
    if summary.outcome == Outcome::Interrupted {
        return Ok(None);
    }
    let saved = SavedRun {
        row: row_of(run, &summary),
        summary: serde_json::to_value(&summary)?,
    };
    let path = result_path(dir, &run.id);
    let tmp = path.with_extension("json.part");
    std::fs::write(&tmp, serde_json::to_string_pretty(&saved)?)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    Ok(Some(summary.outcome))
}
