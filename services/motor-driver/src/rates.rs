//! Wheel rates for the brake, straight from the raw encoders (the driver must not depend on the
//! sensor process being alive).

use sensor::{MAX_WHEEL_RATE_RAD_S, encoder_rad_per_count};
use shm_types::{HwSensors, WHEELS};

/// Differences consecutive raw encoder samples into wheel rates.
#[derive(Debug, Clone)]
pub struct EncoderRates {
    rad_per_count: f64,
    prev: Option<(u64, [i64; WHEELS])>,
}

impl EncoderRates {
    /// For encoders of `cpr` counts per wheel revolution (`sensors.encoder_cpr`).
    pub fn new(cpr: u32) -> Self {
        Self {
            rad_per_count: encoder_rad_per_count(cpr),
            prev: None,
        }
    }

    /// Rates (rad/s) from a raw sample, `dt` (s) after the previous one given here. `None` on
    /// the first sample, a repeated or backwards tick, or a bad `dt`; an implausible wheel
    /// (glitch) reads `NaN`, which [`MotorDriver::update`](crate::MotorDriver::update) treats as
    /// unknown (not braked).
    pub fn update(&mut self, raw: &HwSensors, dt: f64) -> Option<[f64; WHEELS]> {
        let tick = raw.header.tick;
        let prev = self.prev.replace((tick, raw.encoder_counts));
        let (ptick, pcounts) = prev?;
        if tick <= ptick || !dt.is_finite() || dt <= 0.0 {
            return None;
        }
        Some(std::array::from_fn(|i| {
            let r = raw.encoder_counts[i].wrapping_sub(pcounts[i]) as f64 * self.rad_per_count / dt;
            if r.is_finite() && r.abs() <= MAX_WHEEL_RATE_RAD_S {
                r
            } else {
                f64::NAN
            }
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_from_counts() {
        let mut r = EncoderRates::new(4096);
        let mut raw = sensor::blank_hw_sensors();
        assert_eq!(r.update(&raw, 0.01), None);
        raw.header.tick = 1;
        raw.encoder_counts = [41, -41, 0, 0, 0, i64::MAX];
        let w = r.update(&raw, 0.01).unwrap();
        let q = std::f64::consts::TAU / 4096.0;
        assert!((w[0] - 41.0 * q / 0.01).abs() < 1e-9);
        assert!((w[1] + 41.0 * q / 0.01).abs() < 1e-9);
        assert!(w[5].is_nan());
        assert_eq!(r.update(&raw, 0.01), None, "repeated tick");
        raw.header.tick = 2;
        assert_eq!(r.update(&raw, f64::NAN), None);
    }
}
