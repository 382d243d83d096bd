//! `rover bench`: how fast the stack runs, against its own baseline measured in the same run.
//!
//! The baseline is the simulator alone in this process (no IPC, a simple speed-hold torque law);
//! the measurement is the whole stack in lockstep on the same terrain and scenario, once with
//! each motor command acting over its own tick and once with commands one tick late (the
//! simulator then steps while the stack computes). Their ratio to the baseline is what the seven
//! processes and shared memory cost; the stack's sensor-to-motor latency comes from its trace.
//!
//! Each stack run records its own trace, never the launch file's `runs/latest.mcap`:
//! `runs/bench/delay0.mcap` and `runs/bench/delay1.mcap` (by `stack.command_delay_ticks`), or,
//! with `--set recorder.path=DIR/NAME.mcap`, `DIR/NAME-delay0.mcap` and `DIR/NAME-delay1.mcap`.
//! A run replaces its own previous bench trace, and the output says so.

use crate::cmd::common::LaunchArgs;
use crate::cmd::output::outln;
use crate::launcher::{self, Options, Summary};
use anyhow::{Result, bail};
use rover_config::TimeMode;
use std::path::{Path, PathBuf};

/// Directory of the bench's traces unless `--set recorder.path` names another place.
pub const BENCH_DIR: &str = "runs/bench";

/// `rover bench [FILE] [--set k=v]...` (the scenario's distance or duration bounds both runs)
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    launch: LaunchArgs,
}

/// Entry point of `rover bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    let cfg = args.launch.load()?;
    if cfg.stack.mode != TimeMode::Lockstep {
        bail!("rover bench measures lockstep runs: leave stack.mode = \"lockstep\"");
    }
    outln!(
        "scenario: terrain {}, {} m / {} s, control {} Hz, physics {} Hz, {} solver iterations",
        format!("{:?}", cfg.terrain.kind).to_lowercase(),
        cfg.stack.distance_m,
        cfg.stack.duration_s,
        cfg.stack.control_hz,
        cfg.stack.physics_hz,
        cfg.sim.solver_iterations
    )?;
    let mut runs = Vec::new();
    for delay in [0, 1] {
        let mut c = cfg.clone();
        c.stack.command_delay_ticks = delay;
        let trace = trace_path(&args.launch, &cfg.recorder.path, delay);
        let replaces = trace.exists();
        c.recorder.path = trace.to_string_lossy().into_owned();
        let stack = launcher::execute(
            &c,
            &Options {
                run_dir: None,
                quiet: true,
                inputs: args.launch.path().into_iter().collect(),
            },
        )?;
        if !stack.finished() {
            bail!("the stack run did not finish: {}", stack.outcome_reason);
        }
        runs.push((delay, stack, replaces));
    }
    let alone = simulator::perf::measure_speed(&cfg, runs[0].1.duration_s)?;
    outln!(
        "simulator alone : {:8.2} s simulated in {:6.2} s wall  ({:5.1}x real time, {:6.1} µs per physics step = {:.0} steps/s, build {:.2} s)",
        alone.sim_s,
        alone.wall_s,
        alone.real_time_factor,
        alone.us_per_step,
        alone.steps_per_s,
        alone.build_s
    )?;
    for (delay, stack, replaces) in &runs {
        print_stack(*delay, stack, alone.real_time_factor)?;
        if !stack.mcap.is_empty() {
            let note = if *replaces {
                " (replaced the previous bench trace)"
            } else {
                ""
            };
            outln!("  trace         : {}{note}", stack.mcap)?;
        }
    }
    Ok(())
}

/// Whether the command line sets `recorder.path` with `--set`.
fn sets_recorder_path(launch: &LaunchArgs) -> bool {
    launch
        .set
        .iter()
        .any(|s| s.split_once('=').map_or(s.as_str(), |(k, _)| k).trim() == "recorder.path")
}

/// The trace of the run with `delay` (see the [module docs](self)); `recorder_path` is the
/// launch description's, used only when `--set` names it.
fn trace_path(launch: &LaunchArgs, recorder_path: &str, delay: u32) -> PathBuf {
    if !sets_recorder_path(launch) {
        return Path::new(BENCH_DIR).join(format!("delay{delay}.mcap"));
    }
    let path = Path::new(recorder_path);
    let stem = path
        .file_stem()
        .map_or("bench".into(), |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}-delay{delay}.mcap"))
}

/// One whole-stack run: its speed with and without start-up, against the simulator alone, and
/// its latency.
fn print_stack(delay: u32, stack: &Summary, alone_rtf: f64) -> Result<()> {
    let how = if delay == 0 {
        "each command acts over its own tick"
    } else {
        "each command acts one tick late, the simulator steps while the stack computes"
    };
    outln!("whole stack, stack.command_delay_ticks = {delay} ({how}):")?;
    let stack_rtf = stack.duration_s / stack.wall_time_s;
    outln!(
        "  with start-up : {:8.2} s simulated in {:6.2} s wall  ({:5.1}x real time, start-up and stop included)",
        stack.duration_s,
        stack.wall_time_s,
        stack_rtf
    )?;
    if let Some(ticking) = stack.ticking_wall_s {
        let ticks_s =
            stack.duration_s * (stack.ticks.saturating_sub(1)) as f64 / stack.ticks.max(1) as f64;
        outln!(
            "  while ticking : {:8.2} s simulated in {:6.2} s wall  ({:5.1}x real time, first to last tick of the trace)",
            ticks_s,
            ticking,
            ticks_s / ticking.max(1e-9)
        )?;
    }
    outln!(
        "  stack / alone : {:5.2} of the simulator's own speed",
        stack_rtf / alone_rtf.max(1e-9)
    )?;
    if let Some([med, p99, max]) = stack.latency_us {
        outln!(
            "  latency       : sensor sample to motor command median {med:.0} µs, p99 {p99:.0} µs, max {max:.0} µs"
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn launch(set: &[&str]) -> LaunchArgs {
        LaunchArgs {
            set: set.iter().map(|s| s.to_string()).collect(),
            ..LaunchArgs::default()
        }
    }

    #[test]
    fn bench_traces_never_take_the_launch_files_path() {
        let plain = launch(&["stack.seed=3"]);
        assert_eq!(
            trace_path(&plain, "runs/latest.mcap", 0),
            Path::new("runs/bench/delay0.mcap")
        );
        assert_eq!(
            trace_path(&plain, "runs/latest.mcap", 1),
            Path::new("runs/bench/delay1.mcap")
        );
        let set = launch(&["recorder.path = \"out/speed.mcap\""]);
        assert_eq!(
            trace_path(&set, "out/speed.mcap", 1),
            Path::new("out/speed-delay1.mcap")
        );
    }
}
