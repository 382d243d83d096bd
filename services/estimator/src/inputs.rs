//! The plausibility of a sensor sample: which of its channels the estimator may use, and the
//! sample interval it may integrate over. The sensor process checks the same ranges; a sample
//! from anywhere else is checked again here.

use shm_types::GRAVITY;
use shm_types::{Sensors, WHEELS, sensor_valid};
use std::f64::consts::PI;

/// Plausibility limits of the inputs: wheel rate (rad/s), specific force (m/s²), angular rate
/// (rad/s), link angle (rad), tactile reading (fraction of full scale), sample interval (s).
const MAX_WHEEL_RATE: f64 = 100.0;
const MAX_ACCEL: f64 = 16.0 * GRAVITY;
const MAX_GYRO: f64 = 35.0;
const MAX_LINK: f64 = PI;
const MAX_TACTILE: f32 = 1.5;
const MAX_DT: f64 = 1.0;

/// The sample interval (s) to integrate over: `dt_s` when it is finite, positive and at most
/// `MAX_DT`, else 0 (nothing is integrated).
pub fn sample_dt(dt_s: f64) -> f64 {
    if dt_s.is_finite() && dt_s > 0.0 && dt_s <= MAX_DT {
        dt_s
    } else {
        0.0
    }
}

/// The input's validity bits ([`sensor_valid`]), cleared further for any channel whose values
/// are not finite or beyond physical limits.
pub fn valid_channels(s: &Sensors) -> u32 {
    let mut v = s.valid & sensor_valid::ALL;
    let within = |x: &[f64], lim: f64| x.iter().all(|a| a.is_finite() && a.abs() <= lim);
    for i in 0..WHEELS {
        if !within(&[s.wheel_rate_rad_s[i]], MAX_WHEEL_RATE) {
            v &= !sensor_valid::encoder(i);
        }
        if !s.tactile[i]
            .iter()
            .all(|x| x.is_finite() && x.abs() <= MAX_TACTILE)
        {
            v &= !sensor_valid::tactile(i);
        }
    }
    if !within(&s.bogie_rad, MAX_LINK) {
        v &= !sensor_valid::BOGIE;
    }
    if !within(&[s.fork_rad], MAX_LINK) {
        v &= !sensor_valid::FORK;
    }
    if !within(&s.accel_mps2, MAX_ACCEL) {
        v &= !sensor_valid::ACCEL;
    }
    if !within(&s.gyro_rad_s, MAX_GYRO) {
        v &= !sensor_valid::GYRO;
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spoils one channel of a sample.
    type Spoil = fn(&mut Sensors);

    fn good() -> Sensors {
        Sensors {
            accel_mps2: [0.0, 0.0, GRAVITY],
            dt_s: 0.01,
            valid: sensor_valid::ALL,
            ..Default::default()
        }
    }

    #[test]
    fn a_bad_value_clears_only_its_own_channel() {
        assert_eq!(valid_channels(&good()), sensor_valid::ALL);
        let cases: [(Spoil, u32); 7] = [
            (
                |s| s.wheel_rate_rad_s[2] = f64::NAN,
                sensor_valid::encoder(2),
            ),
            (|s| s.tactile[4][7] = 2.0, sensor_valid::tactile(4)),
            (|s| s.bogie_rad[1] = -4.0, sensor_valid::BOGIE),
            (|s| s.fork_rad = f64::INFINITY, sensor_valid::FORK),
            (|s| s.accel_mps2[0] = 17.0 * GRAVITY, sensor_valid::ACCEL),
            (|s| s.gyro_rad_s[2] = -36.0, sensor_valid::GYRO),
            (|s| s.wheel_rate_rad_s[0] = 101.0, sensor_valid::encoder(0)),
        ];
        for (spoil, bit) in cases {
            let mut s = good();
            spoil(&mut s);
            assert_eq!(valid_channels(&s), sensor_valid::ALL & !bit, "bit {bit:#x}");
        }
    }

    #[test]
    fn a_channel_flagged_bad_stays_bad_and_unknown_bits_are_dropped() {
        let mut s = good();
        s.valid = !sensor_valid::GYRO;
        assert_eq!(valid_channels(&s), sensor_valid::ALL & !sensor_valid::GYRO);
    }

    #[test]
    fn only_a_plausible_interval_is_integrated() {
        assert_eq!(sample_dt(0.01), 0.01);
        assert_eq!(sample_dt(1.0), 1.0);
        for bad in [0.0, -0.01, 1.5, f64::NAN, f64::INFINITY] {
            assert_eq!(sample_dt(bad), 0.0, "{bad}");
        }
    }
}
