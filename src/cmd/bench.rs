//! `rover bench`: how fast the stack runs, against its own baseline measured in the same run.
//!
//! The baseline is the simulator alone in this process (no IPC, a simple speed-hold torque law);
//! the measurement is the whole stack in lockstep on the same terrain and scenario, once with
//! each motor command acting over its own tick and once with commands one tick late (the
//! simulator then steps while the stack computes). Their ratio to the baseline is what the seven
//! processes and shared memory cost; the stack's sensor-to-motor latency comes from its trace.

use crate::cmd::common::LaunchArgs;
use crate::cmd::output::outln;
use crate::launcher::{self, Options, Summary};
use anyhow::{Result, bail};
use rover_config::TimeMode;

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
        let stack = launcher::execute(
            &c,
            &Options {
                run_dir: None,
                quiet: true,
            },
        )?;
        if !stack.finished() {
            bail!("the stack run did not finish: {}", stack.outcome_reason);
        }
        runs.push((delay, stack));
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
    for (delay, stack) in &runs {
        print_stack(*delay, stack, alone.real_time_factor)?;
    }
    Ok(())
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
