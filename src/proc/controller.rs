//! The controller process: on each state, the torque controller (optimal torques plus the
//! velocity PID distributed by normal force) or the speed-control baseline, as configured.

use super::Ctx;
use anyhow::Result;
use controller::Controller;
use rover_runtime::{Wake, terminating};
use shm_types::{
    HW_MOTORS, HwMotors, Process, SENSORS, STATE, Sensors, State, TORQUES, Torques, WHEEL_CMD,
    WheelCmd,
};
use std::time::Duration;

pub fn main(ctx: &Ctx) -> Result<()> {
    let mut ctl = Controller::new(&ctx.cfg);
    let mut state_in = ctx.rt.input::<State>(&STATE)?;
    let mut torques_in = ctx.rt.input::<Torques>(&TORQUES)?;
    // Wheel rates for the speed modes' per-wheel loops.
    let mut sensors_in = ctx.rt.input::<Sensors>(&SENSORS)?;
    // Whether the driver follows the commands, read when the controller chooses (no wake-up).
    let mut driver_in = ctx.rt.reader::<HwMotors>(&HW_MOTORS, 4)?;
    let out = ctx.rt.output::<WheelCmd>(&WHEEL_CMD)?;
    let mut cmd = WheelCmd::default();
    let dt = ctx.cfg.stack.control_dt();
    let wants_torques = ctx.cfg.enabled(Process::Optimiser);
    let mut optimiser_answers = true;
    // One control tick on the state `s`; `newest`: no later state is waiting (only then is the
    // optimiser's answer worth a wait: a backlog is behind already).
    let mut step = |s: &State, newest: bool| -> Result<()> {
        let tick = s.header.tick;
        while let Some(raw) = sensors_in.take()? {
            ctl.observe_sensors(&raw);
        }
        if let Some(m) = driver_in.latest()? {
            ctl.observe_driver(&m);
        }
        // In lockstep the optimiser's answer for this very tick is worth a bounded wait, while it
        // answers: after a wait that timed out (stopped, dead, gone for good) the controller
        // drives degraded without waiting until a sample arrives again. In real time the newest
        // one is used and the controller judges its age.
        let torques = if !newest {
            // A state of the backlog: what has arrived, untouched for the newest's wait.
            torques_in.cached()
        } else if ctx.lockstep() && wants_torques && optimiser_answers {
            let t = torques_in.wait_until(ctx.timeout(), |t| t.header.tick >= tick)?;
            optimiser_answers = t.is_some();
            t.or(torques_in.cached())
        } else {
            let mut arrived = false;
            while torques_in.take()?.is_some() {
                arrived = true;
            }
            optimiser_answers |= arrived;
            torques_in.cached()
        };
        ctl.update(s, torques.as_ref(), tick, dt, &mut cmd);
        cmd.header = ctx.rt.header(tick, s.header.origin_ns);
        out.publish(&cmd)?;
        Ok(())
    };
    while !terminating() {
        if state_in.wait(Duration::from_secs(1))? != Wake::Input {
            continue;
        }
        // Lockstep: every state in order, so that a controller starved past the driver's wait
        // catches up and every tick has its command in the trace. Real time: the newest only.
        let mut newest = None;
        while let Some(s) = state_in.take()? {
            if let Some(older) = newest.replace(s)
                && ctx.lockstep()
            {
                step(&older, false)?;
            }
        }
        if let Some(s) = newest {
            step(&s, true)?;
        }
    }
    Ok(())
}
