//! Heading hold: the rover has no steering here, so the left and right bogie wheels' torques
//! are shared unequally to turn it back to the heading it started on, and it does not slide off
//! sideways where one side grips better than the other.
//!
//! The heading is the gyro's yaw rate integrated (world yaw rate from the body rates with the
//! state's roll and pitch); the correction is a PD on its error, `ΔM = kp·(ψ_ref − ψ) − kp·τ_d·ψ̇`,
//! added to the right wheels and taken from the left ones: more torque on the right turns the
//! rover left (yaw positive about z up), whichever way it drives.

/// Derivative time of the heading loop (s): damps the yaw rate the correction itself starts.
pub const DERIVATIVE_S: f64 = 0.5;

/// The rate of the world yaw (rad/s) of body rates `gyro` (rad/s, body frame) at `roll` and
/// `pitch` (rad): `(sin φ·ω_y + cos φ·ω_z)/cos θ`.
pub fn world_yaw_rate(gyro: &[f64; 3], roll: f64, pitch: f64) -> f64 {
    let c = pitch.cos().max(0.1);
    (roll.sin() * gyro[1] + roll.cos() * gyro[2]) / c
}

/// The integrated heading and its correction.
#[derive(Debug, Clone)]
pub struct HeadingHold {
    yaw: f64,
    rate: f64,
    kp: f64,
    max_nm: f64,
}

impl HeadingHold {
    /// Gain `kp` (N·m per rad), correction within ±`max_nm` (N·m); the reference heading is
    /// the one at the start.
    pub fn new(kp: f64, max_nm: f64) -> Self {
        Self {
            yaw: 0.0,
            rate: 0.0,
            kp: kp.max(0.0),
            max_nm: max_nm.max(0.0),
        }
    }

    /// Integrates one gyro sample: the world yaw rate (rad/s) over `dt` (s).
    pub fn observe(&mut self, yaw_rate: f64, dt: f64) {
        if yaw_rate.is_finite() && dt.is_finite() && dt > 0.0 {
            self.yaw += yaw_rate * dt;
            self.rate = yaw_rate;
        }
    }

    /// The heading relative to the reference (rad).
    pub fn yaw(&self) -> f64 {
        self.yaw
    }

    /// The torque to add to the right wheels and take from the left ones (N·m).
    pub fn correction(&self) -> f64 {
        (self.kp * (-self.yaw - DERIVATIVE_S * self.rate)).clamp(-self.max_nm, self.max_nm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_heading_off_to_the_right_puts_more_torque_on_the_right() {
        let mut h = HeadingHold::new(2.0, 0.3);
        // Turned right (clockwise seen from above) by 0.05 rad and now at rest.
        for _ in 0..10 {
            h.observe(-0.5, 0.01);
        }
        h.observe(0.0, 0.01);
        assert!((h.yaw() + 0.05).abs() < 1e-12);
        let c = h.correction();
        assert!((c - 0.1).abs() < 1e-12, "{c}: right +, left −");
        // Turned left: the other way, and never beyond the limit.
        h.observe(2.0, 0.5);
        assert!(h.correction() < 0.0);
        assert_eq!(h.correction(), -0.3);
        // On a side slope the body's z gyro is not the world yaw rate alone.
        let r = world_yaw_rate(&[0.0, 0.1, 0.0], 0.3, 0.0);
        assert!((r - 0.3f64.sin() * 0.1).abs() < 1e-12);
    }
}
