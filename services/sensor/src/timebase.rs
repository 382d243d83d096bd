//! What a real-time read of raw samples accounts for: the hardware's time base (how many of its
//! sample periods lie between two raw samples the sensor reads, whatever the time between the
//! reads: a lagging device, or the sensor starved on a busy machine, would otherwise scale every
//! wheel rate) and the samples it passes over.

use shm_types::HwSensors;

/// The raw samples a real-time read passes over: it converts only the newest, but an
/// amplifier override in any sample since the last read stays in the one converted (a watchdog
/// brake between two reads stopped the wheels, and the controller must not take the speed it
/// lost for its own doing).
#[derive(Debug, Clone, Copy, Default)]
pub struct PassedOver {
    overridden: u32,
}

impl PassedOver {
    /// A raw sample read (the newest among them included).
    pub fn see(&mut self, raw: &HwSensors) {
        self.overridden |= raw.amplifier_override;
    }

    /// Puts what the samples since the last call reported into `newest`, and starts again.
    pub fn apply(&mut self, newest: &mut HwSensors) {
        newest.amplifier_override |= std::mem::take(&mut self.overridden);
    }
}

/// Periods of the hardware between the raw sample `tick` and the one read before it (`last`):
/// 0 for the same sample read again (no time of the hardware passed: the next new sample's
/// periods span the whole gap), 1 for the first sample or one from a restarted device.
pub fn hw_periods(last: Option<u64>, tick: u64) -> u64 {
    match last {
        Some(t) if tick > t => tick - t,
        Some(t) if tick == t => 0,
        _ => 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SensorConverter;
    use rover_config::LaunchConfig;
    use shm_types::Sensors;

    #[test]
    fn an_override_in_a_sample_passed_over_reaches_the_converted_one() {
        let mut passed = PassedOver::default();
        let braked = HwSensors {
            amplifier_override: 1,
            ..Default::default()
        };
        let mut newest = HwSensors::default();
        passed.see(&braked);
        passed.see(&newest);
        passed.apply(&mut newest);
        assert_eq!(newest.amplifier_override, 1);
        // Once applied it is gone: the next read reports only its own samples.
        let mut next = HwSensors::default();
        passed.see(&next);
        passed.apply(&mut next);
        assert_eq!(next.amplifier_override, 0);
    }

    #[test]
    fn a_sample_read_twice_does_not_halve_the_next_rate() {
        let cfg = LaunchConfig::default();
        let dt = cfg.stack.control_dt();
        let mut conv = SensorConverter::new(&cfg);
        let mut raw = HwSensors::default();
        let mut out = Sensors::default();
        let step = 13i64; // counts per hardware period
        let scale = std::f64::consts::TAU / f64::from(cfg.sensors.encoder_cpr);
        let want = step as f64 * scale / dt;
        let mut last = None;
        // Ticks 0..=3, tick 2 read three times (the sensor woke before the hardware spoke),
        // tick 5 after a skipped 4 (the sensor starved through a period).
        for tick in [0u64, 1, 2, 2, 2, 3, 5, 6] {
            raw.header.tick = tick;
            raw.encoder_counts = [tick as i64 * step; 6];
            let periods = hw_periods(last, tick);
            last = Some(tick);
            conv.convert(&raw, periods as f64 * dt, &mut out);
            if tick >= 1 {
                let rate = out.wheel_rate_rad_s[0];
                assert!(
                    (rate - want).abs() < 1e-9,
                    "tick {tick}: {rate} against {want}"
                );
            }
        }
        assert_eq!(hw_periods(Some(9), 3), 1, "a restarted device");
        assert_eq!(hw_periods(None, 3), 1);
    }
}
