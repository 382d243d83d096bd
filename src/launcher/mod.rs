//! `rover launch`: run a scenario from a launch description and report on it.
//!
//! The launcher spawns `rover run <name>` per enabled process (own process group, killed with
//! the launcher), watches progress on `sim/truth`, restarts children by policy, ends the run when
//! the simulator reports the scenario finished, stops everything, removes the run's shared-memory
//! resources and prints the summary.

mod summary;
mod supervisor;

pub use summary::{Summary, quantiles};

use crate::cmd::common::LaunchArgs;
use anyhow::{Context, Result, bail};
use rover_config::{LaunchConfig, TerrainKind};
use rover_runtime::{Runtime, alive_nodes, cleanup_dead_nodes, cleanup_run, terminating};
use shm_types::{HW_MOTORS, HwMotors, SENSORS, SIM_TRUTH, Sensors, SimTruth};
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use supervisor::{Event, Supervisor};

/// How often the launcher looks at its children and the run's progress. It reads the topics it
/// watches without being woken by them: a wake-up of its own every control tick took CPU from
/// the control chain (2–3% of a lockstep run).
const SUPERVISE_PERIOD: Duration = Duration::from_millis(10);
/// Samples the launcher's watch keeps per topic; it reads only the latest.
const WATCH_BUFFER: usize = 2;

/// `rover launch [FILE] [--set k=v]... [--summary-json PATH]`
#[derive(clap::Args, Debug)]
pub struct LaunchCmd {
    #[command(flatten)]
    launch: LaunchArgs,
    /// Also write the summary as JSON to this file.
    #[arg(long, value_name = "PATH")]
    summary_json: Option<PathBuf>,
    /// Directory for the resolved launch file, the children's logs and their PIDs
    /// (default: a fresh directory under the system temp dir, removed after a clean run).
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
}

/// Entry point of `rover launch`.
pub fn run(c: &LaunchCmd) -> Result<()> {
    let cfg = c.launch.load()?;
    let summary = execute(
        &cfg,
        &Options {
            run_dir: c.run_dir.clone(),
            quiet: c.quiet,
        },
    )?;
    print!("{}", summary.render());
    if let Some(path) = &c.summary_json {
        write_json(path, &summary)?;
    }
    if !summary.finished {
        bail!("run did not finish: {}", summary.end_reason);
    }
    Ok(())
}

/// Writes a value as pretty JSON, creating the parent directory.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}

/// Checks what the launch description names on this machine: files, directories, CPU cores.
fn check_machine(cfg: &LaunchConfig) -> Result<()> {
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
    let allowed = rover_runtime::allowed_cpus();
    for (i, p) in cfg.processes.iter().enumerate() {
        if let Some(c) = p.cpus.iter().find(|c| !allowed.contains(c)) {
            bail!(
                "process[{i}].cpus ({}): core {c} is not available here (cores {allowed:?})",
                p.name
            );
        }
    }
    if cfg.enabled("recorder") {
        let p = Path::new(&cfg.recorder.path);
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| {
                format!("recorder.path: cannot create directory {}", dir.display())
            })?;
        }
    }
    Ok(())
}

/// The latest samples the launcher watches.
struct Watch {
    truth: rover_runtime::Input<SimTruth>,
    motors: rover_runtime::Input<HwMotors>,
    sensors: rover_runtime::Input<Sensors>,
}

/// Runs one scenario to its end and returns its summary.
pub fn execute(cfg: &LaunchConfig, opts: &Options) -> Result<Summary> {
    let prefix = cfg.stack.prefix.as_str();
    check_machine(cfg)?;
    if alive_nodes(prefix) > 0 {
        bail!("another run with stack.prefix = \"{prefix}\" is active; choose another prefix");
    }
    cleanup_run(prefix);

    let (run_dir, temp_dir) = match &opts.run_dir {
        Some(d) => (d.clone(), false),
        None => (
            std::env::temp_dir().join(format!("rover-{prefix}-{}", std::process::id())),
            true,
        ),
    };
    std::fs::create_dir_all(&run_dir)
        .with_context(|| format!("creating run directory {}", run_dir.display()))?;
    let resolved = run_dir.join("launch.resolved.toml");
    std::fs::write(&resolved, toml::to_string(cfg)?)
        .with_context(|| format!("writing {}", resolved.display()))?;

    rover_runtime::install_termination_handler();
    let rt = Runtime::new(prefix, "launcher")?;
    let mut watch = Watch {
        truth: rt.reader(&SIM_TRUTH, WATCH_BUFFER)?,
        motors: rt.reader(&HW_MOTORS, WATCH_BUFFER)?,
        sensors: rt.reader(&SENSORS, WATCH_BUFFER)?,
    };

    let entries: Vec<_> = cfg
        .process_table()
        .into_iter()
        .filter(|p| p.enabled)
        .collect();
    let mut sup = Supervisor::new(entries, &resolved, &run_dir)?;
    let started = Instant::now();
    sup.start_all()?;
    write_pids(&run_dir, &sup)?;
    tracing::info!(
        "launched {} processes (prefix {prefix}, logs in {})",
        sup.procs.len(),
        run_dir.display()
    );

    let (reason, ok) = supervise(cfg, &mut sup, &mut watch, &run_dir, opts.quiet)?;
    sup.stop_all(Duration::from_secs(3));
    let wall = started.elapsed().as_secs_f64();
    let truth = watch.truth.latest()?;
    let motors = watch.motors.latest()?;
    let metronome = watch
        .sensors
        .latest()?
        .map_or(0, |s| s.missed_periods as u64);
    let restarts: BTreeMap<String, u32> = sup
        .procs
        .iter()
        .map(|p| (p.entry.name.clone(), p.restarts))
        .collect();
    drop(sup);
    drop(watch);
    drop(rt);
    let removed = cleanup_run(prefix);
    tracing::debug!("removed {removed} leftover files of the run");
    if ok && temp_dir {
        let _ = std::fs::remove_dir_all(&run_dir);
    } else if !ok {
        tracing::warn!("process logs kept in {}", run_dir.display());
    }
    let mut summary = Summary::new(
        cfg,
        truth.as_ref(),
        motors.as_ref(),
        metronome,
        restarts,
        wall,
        &reason,
    );
    if cfg.enabled("recorder") {
        match recorder::read_trace(Path::new(&cfg.recorder.path)) {
            Ok(trace) => summary.add_trace_stats(&trace),
            Err(e) => tracing::warn!("cannot read the trace for torque statistics: {e}"),
        }
    }
    Ok(summary)
}

fn write_pids(run_dir: &Path, sup: &Supervisor) -> Result<()> {
    let pids: BTreeMap<String, u32> = sup.pids().into_iter().collect();
    let tmp = run_dir.join("pids.json.tmp");
    std::fs::write(&tmp, serde_json::to_string(&pids)?)?;
    std::fs::rename(&tmp, run_dir.join("pids.json"))?;
    Ok(())
}

/// Watches the run until it ends; returns (reason, finished cleanly).
fn supervise(
    cfg: &LaunchConfig,
    sup: &mut Supervisor,
    watch: &mut Watch,
    run_dir: &Path,
    quiet: bool,
) -> Result<(String, bool)> {
    let prefix = cfg.stack.prefix.clone();
    let startup = Duration::from_secs_f64(cfg.stack.startup_timeout_s);
    let stall = Duration::from_secs_f64((8.0 * cfg.stack.lockstep_timeout_ms / 1000.0).max(10.0));
    let tty = !quiet && std::io::stderr().is_terminal();
    let mut last_tick: Option<u64> = None;
    let mut last_progress = Instant::now();
    let mut finished_at: Option<Instant> = None;
    let mut last_status = Instant::now();
    let mut last_log = Instant::now();
    loop {
        if terminating() {
            return Ok(("interrupted".into(), false));
        }
        std::thread::sleep(SUPERVISE_PERIOD);
        let truth = watch.truth.latest()?;
        let motors = watch.motors.latest()?;
        let _ = watch.sensors.latest()?;

        for ev in sup.poll(|_| cleanup_dead_nodes(&prefix))? {
            match ev {
                Event::Exited {
                    name,
                    status,
                    will_restart,
                } => tracing::warn!(
                    "{name} exited ({status}){}",
                    if will_restart { "; restarting" } else { "" }
                ),
                Event::Restarted { name, pid, count } => {
                    tracing::warn!("restarted {name} (pid {pid}, restart {count})");
                    write_pids(run_dir, sup)?;
                }
            }
        }
        if let Some(p) = sup.procs.iter().find(|p| p.entry.name == "simulator")
            && let Some(why) = &p.gave_up
        {
            return Ok((format!("simulator exited ({why})"), false));
        }

        if let Some(t) = &truth {
            if last_tick != Some(t.header.tick) {
                last_tick = Some(t.header.tick);
                last_progress = Instant::now();
            }
            if t.end != shm_types::RunEnd::Running {
                let since = *finished_at.get_or_insert_with(Instant::now);
                let chain_done = motors.is_some_and(|m| m.header.tick >= t.header.tick)
                    || !sup.running("motor-driver");
                if chain_done || since.elapsed() > Duration::from_secs(1) {
                    if tty {
                        eprintln!();
                    }
                    return Ok(("finished".into(), true));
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
                "no simulator tick arrived within stack.startup_timeout_s"
            } else {
                "the simulation stalled"
            };
            return Ok((what.into(), false));
        }
    }
}
