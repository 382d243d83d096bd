//! The numbers every process shares: the gravity the world has, one angle wrap and one
//! fallback for a value that is not finite. Kept beside the contract so that producers and
//! consumers agree.

use std::f64::consts::{PI, TAU};

/// Gravity (m/s²) of the simulated world, of the accelerometer's specific force and of the
/// model's weights: one value, so an estimate never removes a different g than the physics adds.
pub const GRAVITY: f64 = 9.81;

/// Wraps an angle into (−π, π]; a value that is not finite is returned as it is.
pub fn wrap_pi(a: f64) -> f64 {
    if !a.is_finite() {
        return a;
    }
    let w = a.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}

/// `x` if it is finite, else `fallback`.
pub fn finite_or(x: f64, fallback: f64) -> f64 {
    if x.is_finite() { x } else { fallback }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_wrap_into_the_half_open_turn() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-0.5) + 0.5).abs() < 1e-15);
        assert!((wrap_pi(TAU + 0.25) - 0.25).abs() < 1e-12);
        assert!((wrap_pi(3.5) - (3.5 - TAU)).abs() < 1e-12);
        assert!(wrap_pi(f64::NAN).is_nan());
        assert_eq!(finite_or(f64::INFINITY, 2.0), 2.0);
        assert_eq!(finite_or(-1.5, 2.0), -1.5);
    }
}
