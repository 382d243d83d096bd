//! `rover bench`: how fast the stack runs, against its own baseline measured in the same run.
//!
//! The baseline is the simulator alone in this process (no IPC, a simple speed-hold torque law);
//! the measurement is the whole stack in lockstep on the same terrain and scenario. Their
//! ratio is what the seven processes and shared memory cost; the stack's sensor-to-motor latency
//! comes from its trace.

use crate::cmd::common::LaunchArgs;
use crate::launcher::{self, Options};
use anyhow::{Result, bail};

/// `rover bench [FILE] [--set k=v]...` (the scenario's distance or duration bounds both runs)
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    launch: LaunchArgs,
}

/// Entry point of `rover bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    let cfg = args.launch.load()?;
    println!(
        "scenario: terrain {:?}, {} m / {} s, control {} Hz, physics {} Hz, {} solver iterations",
        cfg.terrain.kind,
        cfg.stack.distance_m,
        cfg.stack.duration_s,
        cfg.stack.control_hz,
        cfg.stack.physics_hz,
        cfg.sim.solver_iterations
    );
    let stack = launcher::execute(
        &cfg,
        &Options {
            run_dir: None,
            quiet: true,
        },
    )?;
    if !stack.finished {
        bail!("the stack run did not finish: {}", stack.end_reason);
    }
    let alone = simulator::perf::measure_speed(&cfg, stack.duration_s)?;
    println!(
        "simulator alone : {:8.2} s simulated in {:6.2} s wall  ({:5.1}x real time, {:6.1} µs per physics step, build {:.2} s)",
        alone.sim_s, alone.wall_s, alone.real_time_factor, alone.us_per_step, alone.build_s
    );
    let stack_rtf = stack.duration_s / stack.wall_time_s;
    println!(
        "whole stack     : {:8.2} s simulated in {:6.2} s wall  ({:5.1}x real time, start-up and stop included)",
        stack.duration_s, stack.wall_time_s, stack_rtf
    );
    if let Some(ticking) = stack.ticking_wall_s {
        let ticks_s =
            stack.duration_s * (stack.ticks.saturating_sub(1)) as f64 / stack.ticks.max(1) as f64;
        println!(
            "  while ticking : {:8.2} s simulated in {:6.2} s wall  ({:5.1}x real time, first to last tick of the trace)",
            ticks_s,
            ticking,
            ticks_s / ticking.max(1e-9)
        );
    }
    println!(
        "stack / alone   : {:5.2} of the simulator's own speed",
        stack_rtf / alone.real_time_factor.max(1e-9)
    );
    if let Some([med, p99, max]) = stack.latency_us {
        println!(
            "latency         : sensor sample to motor command median {med:.0} µs, p99 {p99:.0} µs, max {max:.0} µs"
        );
    }
    Ok(())
}
