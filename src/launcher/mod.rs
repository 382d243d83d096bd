//! `rover launch`: run a scenario from a launch description and report on it.
//!
//! The launcher checks what the launch description names on this machine (terrain, start
//! footprint, trace path, cores), spawns `rover run <name>` per enabled process (own process
//! group, killed with the launcher), watches progress on `sim/truth` and each child's heartbeat,
//! restarts children by policy (a hung child is killed first), and ends the run with a true
//! outcome: the simulator's end (finished, time limit, fell off), a required process gone for
//! good (aborted), or SIGINT/SIGTERM (interrupted). It then stops everything without losing
//! the trace's tail, removes the run's shared-memory resources and prints the summary.

mod lock;
mod rundir;
mod runlog;
mod starvation;
mod summary;
mod supervisor;
mod trace_path;
mod watch;

pub use lock::lock_path;
pub use summary::{Outcome, RunEvent, Summary, quantiles};

use crate::cmd::common::LaunchArgs;
use anyhow::{Context, Result, bail};
use rover_config::{LaunchConfig, Process, TerrainKind};
use rover_runtime::{Runtime, alive_nodes, cleanup_dead_nodes, cleanup_run, terminating};
use shm_types::{LogLevel, RunEnd};
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use supervisor::{Event, Supervisor};
use watch::Watch;

/// How often the launcher looks at its children and the run's progress. It reads the topics it
/// watches without being woken by them: a wake-up of its own every control tick took CPU from
/// the control chain (2–3% of a lockstep run).
const SUPERVISE_PERIOD: Duration = Duration::from_millis(10);
/// After the clock is paused at the end, the time the chain gets to answer the last tick before
/// the recorder drains and stops.
const DRAIN: Duration = Duration::from_millis(50);
/// SIGTERM to SIGKILL.
const GRACE: Duration = Duration::from_secs(3);
/// The file in the run directory that says the simulator has published its first tick.
pub const TICKING: &str = "ticking";

/// `rover launch [FILE] [--set k=v]... [--summary-json PATH]`
#[derive(clap::Args, Debug)]
pub struct LaunchCmd {
    #[command(flatten)]
    launch: LaunchArgs,
    /// Also write the summary as JSON to this file.
    #[arg(long, value_name = "PATH")]
    summary_json: Option<PathBuf>,
    /// Directory for the resolved launch file, the children's logs, their PIDs (`pids.json`) and
    /// `ticking`, written once the simulator has published its first tick: a tool that joins
    /// the run with a node of its own waits for it, since an extra subscriber before the start
    /// could let the simulator start before the recorder is listening (default: a fresh
    /// directory under the system temp dir, removed after a finished run).
    #[arg(long, value_name = "DIR")]
    run_dir: Option<PathBuf>,
    /// No live status line.
    #[arg(long)]
    quiet: bool,
}

/// How to run a scenario.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// See [`LaunchCmd::run_dir`].
    pub run_dir: Option<PathBuf>,
    /// No live status line.
    pub quiet: bool,
    /// Files the run reads besides the terrain (the launch file): the trace may not be one.
    pub inputs: Vec<PathBuf>,
}

/// Entry point of `rover launch`: fails unless the run finished, and with [`IncompleteTrace`]
/// when it finished but its trace does not hold all of it.
pub fn run(c: &LaunchCmd) -> Result<()> {
    let cfg = c.launch.load()?;
    let summary = execute(
        &cfg,
        &Options {
            run_dir: c.run_dir.clone(),
            quiet: c.quiet,
            inputs: c.launch.path().into_iter().collect(),
        },
    )?;
    crate::cmd::output::print(&summary.render())?;
    if let Some(path) = &c.summary_json {
        write_json(path, &summary)?;
    }
    if !summary.finished() {
        bail!(
            "run {}: {}",
            summary.outcome.as_str(),
            summary.outcome_reason
        );
    }
    if let Some(why) = &summary.trace_incomplete {
        return Err(IncompleteTrace(why.clone()).into());
    }
    Ok(())
}

/// The run finished but its trace lacks part of it: `rover launch` then exits with
/// [`IncompleteTrace::EXIT_CODE`], so a script sees it without reading the summary.
#[derive(Debug)]
pub struct IncompleteTrace(pub String);

impl IncompleteTrace {
    /// The exit code of a finished run with an incomplete trace (1 is any other failure).
    pub const EXIT_CODE: u8 = 3;
}

impl std::fmt::Display for IncompleteTrace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "run finished, but its trace is incomplete: {}", self.0)
    }
}

impl std::error::Error for IncompleteTrace {}

/// Writes a value as pretty JSON, creating the parent directory.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}

/// Checks what the launch description names on this machine before anything starts: the
/// terrain (its file, and that it covers the rover's start footprint), the trace's path, the
/// CPU cores.
fn check_machine(cfg: &LaunchConfig, inputs: &[PathBuf]) -> Result<()> {
    if matches!(
        cfg.terrain.kind,
        TerrainKind::Profile | TerrainKind::Heightmap
    ) && !Path::new(&cfg.terrain.file).is_file()
    {
        bail!(
            "terrain.file: `{}` does not exist or is not a file",
            cfg.terrain.file
        );
    }
    if cfg.enabled(Process::Simulator) {
        let terrain = simulator::Terrain::from_config(&cfg.terrain)?;
        simulator::check_start_on_terrain(cfg, &terrain)?;
    }
    let allowed = rover_runtime::allowed_cpus();
    for (i, p) in cfg.processes.iter().enumerate() {
        if let Some(c) = p.cpus.iter().find(|c| !allowed.contains(c)) {
            bail!(
                "process[{i}].cpus ({}): core {c} is not available here (cores {allowed:?})",
                p.name
            );
        }
    }
    if cfg.enabled(Process::Recorder) {
        let mut inputs = inputs.to_vec();
        if matches!(
            cfg.terrain.kind,
            TerrainKind::Profile | TerrainKind::Heightmap
        ) {
            inputs.push(PathBuf::from(&cfg.terrain.file));
        }
        trace_path::check(Path::new(&cfg.recorder.path), &inputs)?;
    }
    Ok(())
}

/// Runs one scenario to its end and returns its summary.
pub fn execute(cfg: &LaunchConfig, opts: &Options) -> Result<Summary> {
    let prefix = cfg.stack.prefix.as_str();
    check_machine(cfg, &opts.inputs)?;
    // Held until the run's resources are gone: of two launches with one prefix, one runs.
    let lock = lock::RunLock::acquire(prefix)?;
    tracing::debug!("holding {}", lock.path().display());
    // Held until the trace is finalized: of two launches with one trace path, one writes it.
    let _trace_lock = if cfg.enabled(Process::Recorder) {
        Some(lock::RunLock::acquire_trace(
            Path::new(&cfg.recorder.path),
            prefix,
        )?)
    } else {
        None
    };
    if alive_nodes(prefix) > 0 {
        bail!("another run with stack.prefix = \"{prefix}\" is active; choose another prefix");
    }
    cleanup_run(prefix);

    let dir = rundir::RunDir::create(opts.run_dir.as_deref(), prefix)?;
    let run_dir = dir.path().to_path_buf();
    let resolved = run_dir.join("launch.resolved.toml");
    std::fs::write(&resolved, toml::to_string(cfg)?)
        .with_context(|| format!("writing {}", resolved.display()))?;

    if cfg.enabled(Process::Recorder) {
        // A new run replaces the previous one's trace at the same path, with all its segments.
        recorder::clear(Path::new(&cfg.recorder.path))?;
    }

    rover_runtime::install_termination_handler();
    let rt = Runtime::new(prefix, Process::Launcher.name())?;
    let mut watch = Watch::new(&rt)?;
    let mut log = runlog::RunLog::new(&rt)?;
    let start_utc_ns = crate::proc::log_time::utc_now_ns();

    let entries: Vec<_> = cfg
        .process_table()
        .into_iter()
        .filter(|p| p.enabled)
        .collect();
    let startup = Duration::from_secs_f64(cfg.stack.startup_timeout_s);
    let mut sup = Supervisor::new(entries, &resolved, &run_dir, startup)?.with_env(vec![
        (
            crate::proc::log_time::RUN_START_ENV.into(),
            start_utc_ns.to_string(),
        ),
        (
            crate::proc::run_info::COMMAND_LINE_ENV.into(),
            crate::proc::run_info::command_line(),
        ),
    ]);
    let started = Instant::now();
    sup.start_all()?;
    write_pids(&run_dir, &sup)?;
    let launched = format!(
        "launched {} processes (prefix {prefix}, logs in {})",
        sup.procs.len(),
        run_dir.display()
    );
    if opts.quiet {
        tracing::debug!("{launched}");
    } else {
        tracing::info!("{launched}");
    }

    let mut events = Vec::new();
    let end = supervise(
        cfg,
        &mut sup,
        &mut watch,
        &mut log,
        &run_dir,
        opts.quiet,
        &mut events,
        started,
    )?;
    let tick = watch.truth.map_or(0, |t| t.header.tick);
    let level = match end.0 {
        Outcome::Finished => LogLevel::Info,
        Outcome::TimeLimit | Outcome::Interrupted => LogLevel::Warning,
        _ => LogLevel::Error,
    };
    let outcome = match end.1.as_str() {
        same if same == end.0.as_str() => same.to_string(),
        reason => format!("{}: {reason}", end.0.as_str()),
    };
    log.say(tick, level, "run", &outcome);
    // A process that dies while the run stops (the recorder during its final drain takes the
    // run's tail with it) is in the summary: the trace no longer can say so.
    for (name, how) in sup.stop_all(DRAIN, GRACE) {
        tracing::warn!("{name} ended uncleanly while the run stopped: {how}");
        events.push(RunEvent {
            t_s: started.elapsed().as_secs_f64(),
            process: name.to_string(),
            event: "exited".into(),
            detail: format!("{how}, while the run stopped"),
        });
    }
    let wall = started.elapsed().as_secs_f64();
    watch.look()?;
    let restarts: BTreeMap<String, u32> = sup
        .procs
        .iter()
        .map(|p| (p.entry.name.to_string(), p.restarts))
        .collect();
    drop(sup);
    let finished = end.0 == Outcome::Finished;
    let mut summary = Summary::new(cfg, &watch, restarts, wall, end, events);
    drop(watch);
    drop(rt);
    let removed = cleanup_run(prefix);
    tracing::debug!("removed {removed} leftover files of the run");
    if cfg.enabled(Process::Recorder) {
        // Every recorder incarnation wrote its own segment, the last may have been killed: one
        // complete file of all of them, in place of the path.
        let path = Path::new(&cfg.recorder.path);
        match recorder::finalize(path, cfg.recorder.compression, cfg.recorder.chunk_kib) {
            Ok(done) => {
                if done.action != recorder::FinalizeAction::Untouched {
                    tracing::warn!("trace {done}");
                }
                summary.trace = done.to_string();
            }
            Err(e) => {
                tracing::warn!("cannot finalize the trace: {e}");
                summary.trace = format!("not finalized: {e}");
            }
        }
        match recorder::read_trace(path) {
            Ok(trace) => {
                summary.add_trace_stats(&trace);
                if let (None, Some(damage)) = (&summary.trace_incomplete, &trace.damage) {
                    summary.trace_incomplete = Some(format!("it is damaged: {damage}"));
                }
            }
            Err(e) => {
                tracing::warn!("cannot read the trace for its statistics: {e}");
                summary.trace_incomplete = Some(format!("it cannot be read: {e}"));
            }
        }
        if let Err(e) = attach_run_files(cfg, &summary, &run_dir, start_utc_ns) {
            tracing::warn!("cannot attach the run's files to the trace: {e:#}");
        }
    }
    // Last: the attachments are drawn in the run directory.
    if let Some(kept) = dir.close(!finished)
        && !finished
    {
        tracing::warn!(
            "{}: process logs kept in {}",
            summary.outcome.as_str(),
            kept.display()
        );
    }
    Ok(summary)
}

/// Attaches the resolved launch file, the summary (JSON) and a picture of the terrain (PNG,
/// where it can be drawn) to the finished trace.
fn attach_run_files(
    cfg: &LaunchConfig,
    summary: &Summary,
    run_dir: &Path,
    start_utc_ns: u64,
) -> Result<()> {
    let mut files = vec![
        recorder::Attachment::new(
            "launch.toml",
            "application/toml",
            toml::to_string(cfg)?.into_bytes(),
        ),
        recorder::Attachment::new(
            "summary.json",
            "application/json",
            serde_json::to_vec_pretty(summary)?,
        ),
    ];
    let png = run_dir.join("terrain.png");
    match simulator::preview(cfg, &png).map(|_| std::fs::read(&png)) {
        Ok(Ok(data)) => files.push(recorder::Attachment::new("terrain.png", "image/png", data)),
        Ok(Err(e)) => tracing::debug!("no terrain picture: {e}"),
        Err(e) => tracing::debug!("no terrain picture: {e}"),
    }
    let _ = std::fs::remove_file(&png);
    let r = &cfg.recorder;
    recorder::attach(
        Path::new(&r.path),
        r.compression,
        r.chunk_kib,
        start_utc_ns,
        &files,
    )
    .with_context(|| format!("recorder.path = {}", r.path))?;
    Ok(())
}

fn write_pids(run_dir: &Path, sup: &Supervisor) -> Result<()> {
    let pids: BTreeMap<String, u32> = sup
        .pids()
        .into_iter()
        .map(|(p, pid)| (p.to_string(), pid))
        .collect();
    let tmp = run_dir.join("pids.json.tmp");
    std::fs::write(&tmp, serde_json::to_string(&pids)?)?;
    std::fs::rename(&tmp, run_dir.join("pids.json"))?;
    Ok(())
}

/// Watches the run until it ends; returns the outcome and why.
#[allow(clippy::too_many_arguments)]
fn supervise(
    cfg: &LaunchConfig,
    sup: &mut Supervisor,
    watch: &mut Watch,
    log: &mut runlog::RunLog,
    run_dir: &Path,
    quiet: bool,
    events: &mut Vec<RunEvent>,
    started: Instant,
) -> Result<(Outcome, String)> {
    let prefix = cfg.stack.prefix.clone();
    let startup = Duration::from_secs_f64(cfg.stack.startup_timeout_s);
    let stall = Duration::from_secs_f64((8.0 * cfg.stack.lockstep_timeout_ms / 1000.0).max(10.0));
    let period_ns = (cfg.stack.control_dt() * 1e9) as u64;
    let tty = !quiet && std::io::stderr().is_terminal();
    let mut last_tick: Option<u64> = None;
    let mut last_progress = Instant::now();
    let mut ended_at: Option<Instant> = None;
    let mut last_status = Instant::now();
    let mut last_log = Instant::now();
    let end = loop {
        if terminating() {
            break (
                Outcome::Interrupted,
                "SIGINT or SIGTERM stopped the launcher".to_string(),
            );
        }
        std::thread::sleep(SUPERVISE_PERIOD);
        watch.look()?;
        let sensors = watch.sensors;
        let polled = sup.poll(|name| {
            cleanup_dead_nodes(&prefix);
            // A restarted metronome goes on from its predecessor's tick count.
            match (name, sensors) {
                (Process::Sensor, Some(s)) if period_ns > 0 => vec![(
                    rover_runtime::RESUME_TICK_ENV.to_string(),
                    format!("{}@{}", s.header.tick, s.header.stamp_ns),
                )],
                _ => Vec::new(),
            }
        })?;
        let tick = last_tick.unwrap_or(0);
        for ev in polled {
            let t_s = started.elapsed().as_secs_f64();
            let (process, event, detail) = match &ev {
                Event::Exited {
                    name,
                    status,
                    will_restart,
                } => {
                    tracing::warn!(
                        "{name} exited ({status}){}",
                        if *will_restart { "; restarting" } else { "" }
                    );
                    (name, "exited", status.clone())
                }
                Event::Hung {
                    name,
                    pid,
                    silent,
                    why,
                } => {
                    tracing::warn!(
                        "{name} (pid {pid}) made no progress for {} ms ({why}): killing it",
                        silent.as_millis()
                    );
                    (
                        name,
                        "hung",
                        format!("pid {pid}, {} ms, {why}", silent.as_millis()),
                    )
                }
                Event::Starved {
                    name,
                    pid,
                    silent,
                    ran,
                } => {
                    let detail = format!(
                        "pid {pid}, {} ms without progress, {} ms of it on a CPU: a busy machine",
                        silent.as_millis(),
                        ran.as_millis()
                    );
                    tracing::warn!("{name} starved ({detail}): not killed");
                    (name, "starved", detail)
                }
                Event::Restarted { name, pid, count } => {
                    tracing::warn!("restarted {name} (pid {pid}, restart {count})");
                    write_pids(run_dir, sup)?;
                    (name, "restarted", format!("pid {pid}, restart {count}"))
                }
            };
            let level = match &ev {
                Event::Restarted { .. } => LogLevel::Info,
                Event::Exited {
                    will_restart: false,
                    ..
                } => LogLevel::Error,
                _ => LogLevel::Warning,
            };
            let text = match &ev {
                Event::Exited {
                    will_restart: true, ..
                } => format!("exited ({detail}); restarting"),
                Event::Exited { .. } => format!("exited ({detail})"),
                Event::Hung { .. } => format!("made no progress ({detail}): killed"),
                Event::Starved { .. } => format!("starved ({detail}): not killed"),
                Event::Restarted { .. } => format!("restarted ({detail})"),
            };
            log.say(tick, level, process.name(), &text);
            events.push(RunEvent {
                t_s,
                process: process.to_string(),
                event: event.into(),
                detail,
            });
        }
        if let Some((name, why)) = sup.required_gone() {
            let reason = format!("{name} is gone for good: {why}");
            log.say(
                last_tick.unwrap_or(0),
                LogLevel::Error,
                name.name(),
                &format!("gone for good: {why}"),
            );
            events.push(RunEvent {
                t_s: started.elapsed().as_secs_f64(),
                process: name.to_string(),
                event: "gave_up".into(),
                detail: why.to_string(),
            });
            break (Outcome::Aborted, reason);
        }

        if let Some(t) = &watch.truth {
            if last_tick.is_none() {
                std::fs::write(run_dir.join(TICKING), format!("{}\n", t.header.tick))
                    .with_context(|| format!("writing {}", run_dir.join(TICKING).display()))?;
                for (name, pid) in sup.pids() {
                    let text = format!("running (pid {pid}) at the first tick");
                    log.say(t.header.tick, LogLevel::Info, name.name(), &text);
                }
            }
            if last_tick != Some(t.header.tick) {
                last_tick = Some(t.header.tick);
                last_progress = Instant::now();
            }
            if t.end != RunEnd::Running {
                let since = *ended_at.get_or_insert_with(Instant::now);
                let chain_done = watch.motors.is_some_and(|m| m.header.tick >= t.header.tick)
                    || !sup.running(Process::MotorDriver);
                if chain_done || since.elapsed() > Duration::from_secs(1) {
                    break match t.end {
                        RunEnd::Finished => (Outcome::Finished, "finished".to_string()),
                        RunEnd::TimeLimit => (
                            Outcome::TimeLimit,
                            format!(
                                "stack.duration_s = {} s ran out at {:.3} m of stack.distance_m = {} m",
                                cfg.stack.duration_s, t.distance_m, cfg.stack.distance_m
                            ),
                        ),
                        _ => (
                            Outcome::FellOff,
                            format!(
                                "the rover left the terrain at [{:.3}, {:.3}, {:.3}] m after {:.3} m",
                                t.position_m[0], t.position_m[1], t.position_m[2], t.distance_m
                            ),
                        ),
                    };
                }
            }
            if tty && last_status.elapsed() > Duration::from_millis(200) {
                last_status = Instant::now();
                let slip: f64 = t.wheel_slip_total_m.iter().sum();
                eprint!(
                    "\r  tick {:6}  t {:7.2} s  distance {:6.3} m  speed {:6.3} m/s  slip {:7.4} m  restarts {}   ",
                    t.header.tick,
                    t.time_s,
                    t.distance_m,
                    t.speed_mps,
                    slip,
                    sup.total_restarts()
                );
                let _ = std::io::stderr().flush();
            } else if !tty && !quiet && last_log.elapsed() > Duration::from_secs(5) {
                last_log = Instant::now();
                tracing::info!(
                    "tick {} t {:.2} s distance {:.3} m",
                    t.header.tick,
                    t.time_s,
                    t.distance_m
                );
            }
        }
        let limit = if last_tick.is_none() { startup } else { stall };
        if last_progress.elapsed() > limit {
            let what = if last_tick.is_none() {
                "no simulator tick arrived within stack.startup_timeout_s".to_string()
            } else {
                format!(
                    "the simulation stalled: no new tick for {:.0} s",
                    limit.as_secs_f64()
                )
            };
            break (Outcome::Aborted, what);
        }
    };
    if tty {
        eprintln!();
    }
    Ok(end)
}
