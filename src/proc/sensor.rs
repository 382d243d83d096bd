//! The sensor process: raw device readings to validated SI units. In lockstep it converts every
//! raw sample as it arrives; in real time it is the stack's metronome at the control rate.

use super::Ctx;
use anyhow::Result;
use rover_runtime::{Metronome, Wake, monotonic_ns, terminating};
use sensor::SensorConverter;
use shm_types::{HW_SENSORS, HwSensors, SENSORS, Sensors};
use std::time::Duration;

pub fn main(ctx: &Ctx) -> Result<()> {
    let mut conv = SensorConverter::new(&ctx.cfg);
    let mut raw_in = ctx.rt.input::<HwSensors>(&HW_SENSORS)?;
    let out = ctx.rt.output::<Sensors>(&SENSORS)?;
    let mut sample = Sensors::default();
    let dt = ctx.cfg.stack.control_dt();

    if ctx.lockstep() {
        while !terminating() {
            if raw_in.wait(Duration::from_secs(1))? != Wake::Input {
                continue;
            }
            while let Some(raw) = raw_in.take()? {
                conv.convert(&raw, dt, &mut sample);
                sample.header = ctx.rt.header(raw.header.tick, raw.header.stamp_ns);
                out.publish(&sample)?;
            }
        }
        return Ok(());
    }

    // Real time: wait for the hardware to speak, then tick on our own clock. A restarted sensor
    // goes on from its predecessor's tick count, as if it had kept ticking: consumers that
    // accept only newer ticks then accept this incarnation's at once.
    while !terminating() && raw_in.wait(Duration::from_millis(100))? != Wake::Input {}
    let period_ns = ctx.period().as_nanos() as u64;
    let mut metronome = Metronome::new(ctx.period());
    let mut tick = rover_runtime::first_tick(period_ns, monotonic_ns() + period_ns);
    let mut last_raw: Option<u64> = None;
    let mut passed = sensor::PassedOver::default();
    let mut skipped = 0;
    while !terminating() {
        if metronome.wait().is_none() {
            continue;
        }
        // Every period has its tick number, also one the metronome skipped or had no sample
        // for.
        tick += metronome.missed() - skipped;
        skipped = metronome.missed();
        let this = tick;
        tick += 1;
        let origin = monotonic_ns();
        // The newest raw sample, with what the ones before it since the last read reported.
        while let Some(r) = raw_in.take()? {
            passed.see(&r);
        }
        let Some(mut raw) = raw_in.cached() else {
            continue;
        };
        passed.apply(&mut raw);
        // Rates over the hardware's own time base: the periods between its samples, not the
        // time between two of our reads (a lagging device, or this process starved, would
        // otherwise scale every wheel rate).
        let periods = sensor::hw_periods(last_raw, raw.header.tick);
        last_raw = Some(raw.header.tick);
        conv.convert(&raw, periods as f64 * dt, &mut sample);
        if origin.saturating_sub(raw.header.stamp_ns) > 3 * ctx.period().as_nanos() as u64 {
            // The hardware has gone quiet: nothing in this sample is current.
            sample.valid = 0;
        }
        sample.missed_periods = metronome.missed() as u32;
        sample.header = ctx.rt.header(this, origin);
        out.publish(&sample)?;
    }
    Ok(())
}
