//! The optimiser process: the quasi-static model for the current state and the torques that
//! minimise the largest traction-to-normal-force ratio, every tick.

use super::Ctx;
use anyhow::Result;
use optimiser::{Optimiser, RoverState};
use rover_runtime::{Output, Wake, monotonic_ns, terminating};
use shm_types::{STATE, State, TORQUES, Torques};
use std::time::Duration;

pub fn main(ctx: &Ctx) -> Result<()> {
    let mut opt = Optimiser::from_config(&ctx.cfg);
    let mut state_in = ctx.rt.input::<State>(&STATE)?;
    let out = ctx.rt.output::<Torques>(&TORQUES)?;
    while !terminating() {
        if state_in.wait(Duration::from_secs(1))? != Wake::Input {
            continue;
        }
        if ctx.lockstep() {
            // Every state gets its torques, in order: an optimiser starved past the controller's
            // wait catches up (a solve takes tens of µs) and every tick's torques are in the
            // trace, as the run's other topics are.
            while let Some(s) = state_in.take()? {
                solve(&mut opt, ctx, &s, &out)?;
            }
        } else {
            // Real time: the newest state only, an old state's torques are of no use.
            let mut newest = None;
            while let Some(s) = state_in.take()? {
                newest = Some(s);
            }
            if let Some(s) = newest {
                solve(&mut opt, ctx, &s, &out)?;
            }
        }
    }
    Ok(())
}

/// Solves for `s` and publishes the torques, with the solve's duration.
fn solve(opt: &mut Optimiser, ctx: &Ctx, s: &State, out: &Output<Torques>) -> Result<()> {
    let t0 = monotonic_ns();
    let solution = opt.solve(&RoverState::from(s));
    let solve_ns = monotonic_ns() - t0;
    let torques = solution.to_torques(ctx.rt.header(s.header.tick, s.header.origin_ns), solve_ns);
    out.publish(&torques)?;
    Ok(())
}
