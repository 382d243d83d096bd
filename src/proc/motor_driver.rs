//! The motor-driver process: owns actuator safety. It follows fresh wheel commands within torque
//! and slew limits; when none arrives within its deadline it outputs its safe state (brake or zero
//! torque), latched until commands are fresh again, whatever else is alive.

use super::Ctx;
use anyhow::Result;
use motor_driver::{MotorDriver, wait_for_command_ns};
use rover_runtime::{monotonic_ns, terminating};
use shm_types::{HW_MOTORS, HW_SENSORS, HwMotors, HwSensors, WHEEL_CMD, WheelCmd};
use std::time::Duration;

pub fn main(ctx: &Ctx) -> Result<()> {
    let mut driver = MotorDriver::new(&ctx.cfg);
    let mut cmd_in = ctx.rt.input::<WheelCmd>(&WHEEL_CMD)?;
    let mut hw_in = ctx.rt.input::<HwSensors>(&HW_SENSORS)?;
    let out = ctx.rt.output::<HwMotors>(&HW_MOTORS)?;
    let dt = ctx.cfg.stack.control_dt();
    let mut last_hw: Option<HwSensors> = None;
    let mut motors = HwMotors::default();
    let mut last_out: Option<u64> = None;
    let period_ns = ctx.period().as_nanos() as u64;
    let mut last_cmd_at: Option<(u64, u64)> = None; // (tick, arrival ns), real time
    let deadline = ctx.cfg.motor_driver.deadline_periods;
    while !terminating() {
        // Lockstep: the command of the tick after the last one actuated. Real time: any command
        // newer than the last one received, also one that comes after its tick was actuated
        // with the held command, until the next command is overdue or the held one stale.
        let got = if ctx.lockstep() {
            cmd_in.wait_until(2 * ctx.timeout(), |c| {
                last_out.is_none_or(|t| c.header.tick > t)
            })?
        } else {
            let since = last_cmd_at.map(|(_, at)| monotonic_ns().saturating_sub(at));
            let wait = wait_for_command_ns(since, period_ns, deadline);
            cmd_in.wait_until(Duration::from_nanos(wait), |c| {
                last_cmd_at.is_none_or(|(t, _)| c.header.tick > t)
            })?
        };
        if let Some(hw) = hw_in.latest()? {
            last_hw = Some(hw);
        }
        // The sensor sample the output answers (`None`: the driver's own answer, below).
        let (tick, origin) = match (&got, ctx.lockstep()) {
            (Some(c), _) => {
                last_cmd_at = Some((c.header.tick, monotonic_ns()));
                (c.header.tick, Some(c.header.origin_ns))
            }
            // Lockstep: the simulator waits for the tick it last published.
            (None, true) => match last_hw {
                Some(hw) if last_out.is_none_or(|t| hw.header.tick > t) => {
                    (hw.header.tick, Some(hw.header.stamp_ns))
                }
                _ => continue,
            },
            // Real time: the tick the command stream should have reached by now.
            (None, false) => match last_cmd_at {
                Some((t, at)) => (t + (monotonic_ns() - at) / period_ns, None),
                None => continue,
            },
        };
        if terminating() {
            break;
        }
        driver.update(got.as_ref(), tick, dt, &mut motors);
        // Without a new command in real time the output answers the sample behind the command
        // it holds (none in its safe state), not the present moment: a latency of ~0 µs would
        // hide the late command in the trace's statistics.
        let origin = origin.unwrap_or(motors.header.origin_ns);
        motors.header = ctx.rt.header(tick, origin);
        out.publish(&motors)?;
        last_out = Some(tick);
    }
    Ok(())
}
