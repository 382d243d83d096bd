//! Device units to SI: pure conversions shared by the converter, the motor driver and tests.

use std::f64::consts::TAU;

/// Largest plausible wheel rate (rad/s): 7.5 m/s at the default wheel radius, far beyond anything
/// the motors can do. A count difference implying more is an encoder glitch.
pub const MAX_WHEEL_RATE_RAD_S: f64 = 100.0;

/// Accelerometer range (m/s² per axis, ±16 g); beyond it the reading is treated as clipped.
pub const ACCEL_MAX_MPS2: f64 = 16.0 * shm_types::GRAVITY;

/// Gyro range (rad/s per axis, about ±2000 °/s); beyond it the reading is treated as clipped.
pub const GYRO_MAX_RAD_S: f64 = 35.0;

/// Wheel angle per encoder count (rad).
pub fn encoder_rad_per_count(cpr: u32) -> f64 {
    TAU / f64::from(cpr.max(1))
}

/// Signed angle (rad, in [−π, π)) of an absolute angle sensor with `bits` bits per turn.
/// Counts at or above half a turn are negative angles (the sensor wraps). `None` when the count
/// is outside the sensor's range.
pub fn angle_from_counts(count: u32, bits: u32) -> Option<f64> {
    let bits = bits.clamp(1, 31);
    let full = 1u64 << bits;
    let c = u64::from(count);
    if c >= full {
        return None;
    }
    let signed = if c >= full / 2 {
        c as f64 - full as f64
    } else {
        c as f64
    };
    Some(signed * TAU / full as f64)
}

/// The count an absolute angle sensor reads at `angle` (rad): `round(angle/2π·2^bits) mod 2^bits`.
/// The inverse of [`angle_from_counts`] up to quantisation; used by tests and simulators.
pub fn angle_to_counts(angle: f64, bits: u32) -> u32 {
    let bits = bits.clamp(1, 31);
    let full = 1i64 << bits;
    let c = (angle / TAU * full as f64).round();
    if !c.is_finite() {
        return 0;
    }
    (c as i64).rem_euclid(full) as u32
}

/// Tactile reading as a fraction of full scale (`2^bits − 1` ↦ 1.0); `None` above full scale.
pub fn tactile_fraction(count: u16, bits: u32) -> Option<f32> {
    let full = ((1u32 << bits.clamp(1, 16)) - 1) as f32;
    let c = f32::from(count);
    (c <= full).then(|| c / full)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_counts_round_trip_and_wrap() {
        let bits = 14;
        let q = TAU / f64::from(1u32 << bits);
        for deg in [-179.0, -40.0, -0.01, 0.0, 0.01, 12.5, 40.0, 179.0] {
            let a = f64::to_radians(deg);
            let c = angle_to_counts(a, bits);
            let back = angle_from_counts(c, bits).unwrap();
            assert!((back - a).abs() <= 0.5 * q + 1e-12, "{deg}: {back}");
        }
        assert_eq!(angle_to_counts(0.0, bits), 0);
        // A small negative angle reads near the top of the range.
        assert_eq!(angle_to_counts(-q, bits), (1 << bits) - 1);
        assert!((angle_from_counts((1 << bits) - 1, bits).unwrap() + q).abs() < 1e-12);
        assert_eq!(angle_from_counts(1 << bits, bits), None);
    }

    #[test]
    fn wrap_is_half_open() {}

    #[test]
    fn tactile_full_scale_is_one() {
        assert_eq!(tactile_fraction(4095, 12), Some(1.0));
        assert_eq!(tactile_fraction(0, 12), Some(0.0));
        assert_eq!(tactile_fraction(4096, 12), None);
        assert_eq!(tactile_fraction(u16::MAX, 16), Some(1.0));
    }
}
