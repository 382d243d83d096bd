//! The estimator process: the state vector s (contact angles, bogie and fork angles, roll, pitch)
//! and the rover speed Vr, once per sensor sample.

use super::Ctx;
use anyhow::Result;
use estimator::Estimator;
use rover_runtime::{Wake, terminating};
use shm_types::{SENSORS, STATE, Sensors, State};
use std::time::Duration;

pub fn main(ctx: &Ctx) -> Result<()> {
    let mut est = Estimator::new(&ctx.cfg);
    let mut sensors_in = ctx.rt.input::<Sensors>(&SENSORS)?;
    let out = ctx.rt.output::<State>(&STATE)?;
    let mut state = State::default();
    while !terminating() {
        if sensors_in.wait(Duration::from_secs(1))? != Wake::Input {
            continue;
        }
        while let Some(s) = sensors_in.take()? {
            let warned = state.ready_warning != 0;
            est.update(&s, &mut state);
            state.header = ctx.rt.header(s.header.tick, s.header.origin_ns);
            out.publish(&state)?;
            if state.ready_warning != 0 && !warned {
                tracing::warn!("{}", state.not_ready_text());
            }
        }
    }
    Ok(())
}
