//! Roll and pitch from the IMU: a complementary filter.
//!
//! The gyro is integrated (good at high frequency, drifts with its bias) and pulled towards the
//! accelerometer's gravity direction (good at low frequency, disturbed by accelerations) with
//! time constant τ: per step `angle ← angle + k·(accel_angle − angle)` after the gyro
//! prediction, `k = dt/(τ + dt)`. The steady error from a gyro bias b is about b·τ.
//!
//! Conventions (shared with the simulator): body x forward, y left, z up; roll about +x (left side
//! up positive), pitch nose-up positive; at rest the accelerometer reads
//! `g·(sin p, sin r cos p, cos r cos p)`.

use shm_types::{GRAVITY, wrap_pi};
use std::f64::consts::FRAC_PI_2;

/// Accelerometer corrections are skipped when the specific force's magnitude differs from g by
/// more than this fraction (bumps, impacts): the reading is then mostly not gravity.
pub const ACCEL_GATE: f64 = 0.15;

/// Largest |pitch| used in the Euler-rate singularity (rad): 85°.
const PITCH_LIMIT: f64 = 85.0 * std::f64::consts::PI / 180.0;

/// Roll and pitch (rad) of the gravity direction in a specific-force reading, or `None` when the
/// reading is not finite or (nearly) zero.
pub fn accel_attitude(f: [f64; 3]) -> Option<(f64, f64)> {
    if f.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let horiz = f[1].hypot(f[2]);
    if horiz.hypot(f[0]) < 1e-6 {
        return None;
    }
    Some((f[1].atan2(f[2]), f[0].atan2(horiz)))
}

/// Roll and pitch rates (rad/s) from body angular rates (ZYX Euler kinematics in this frame:
/// nose-up pitch is rotation about −y).
pub fn euler_rates(roll: f64, pitch: f64, w: [f64; 3]) -> (f64, f64) {
    let (sr, cr) = roll.sin_cos();
    let tp = pitch.clamp(-PITCH_LIMIT, PITCH_LIMIT).tan();
    let roll_rate = w[0] - tp * (sr * w[1] + cr * w[2]);
    let pitch_rate = -cr * w[1] + sr * w[2];
    (roll_rate, pitch_rate)
}

/// Complementary roll/pitch filter.
#[derive(Debug, Clone)]
pub struct AttitudeFilter {
    tau: f64,
    roll: f64,
    pitch: f64,
    initialised: bool,
}

impl AttitudeFilter {
    /// A filter with time constant `tau_s` (s); starts level until the first accelerometer
    /// reading, which it takes as is.
    pub fn new(tau_s: f64) -> Self {
        Self {
            tau: if tau_s.is_finite() && tau_s > 0.0 {
                tau_s
            } else {
                0.5
            },
            roll: 0.0,
            pitch: 0.0,
            initialised: false,
        }
    }

    /// Roll (rad).
    pub fn roll(&self) -> f64 {
        self.roll
    }

    /// Pitch (rad).
    pub fn pitch(&self) -> f64 {
        self.pitch
    }

    /// Whether an accelerometer reading has initialised the filter.
    pub fn initialised(&self) -> bool {
        self.initialised
    }

    /// Starts the filter again from the given attitude (rad), e.g. the mean of a steady window
    /// of accelerometer readings; non-finite values leave it uninitialised.
    pub fn reset(&mut self, roll: f64, pitch: f64) {
        *self = Self::new(self.tau);
        if roll.is_finite() && pitch.is_finite() {
            self.roll = wrap_pi(roll);
            self.pitch = pitch.clamp(-FRAC_PI_2, FRAC_PI_2);
            self.initialised = true;
        }
    }

    /// One step. `accel` and `gyro` are `None` when invalid this sample; `speed` (m/s, body x)
    /// removes the centripetal part `ω × v` from the specific force before it is read as
    /// gravity; `dt` (s) is 0 when unknown (then only an initialisation can happen).
    pub fn update(&mut self, accel: Option<[f64; 3]>, gyro: Option<[f64; 3]>, speed: f64, dt: f64) {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let gyro = gyro.filter(|w| w.iter().all(|x| x.is_finite()));
        let accel = accel.filter(|f| f.iter().all(|x| x.is_finite()));
        let speed = if speed.is_finite() { speed } else { 0.0 };

        if !self.initialised {
            if let Some((r, p)) = accel.and_then(accel_attitude) {
                self.roll = r;
                self.pitch = p;
                self.initialised = true;
            }
            return;
        }
        if let Some(w) = gyro {
            let (rr, pr) = euler_rates(self.roll, self.pitch, w);
            self.roll = wrap_pi(self.roll + rr * dt);
            self.pitch = (self.pitch + pr * dt).clamp(-FRAC_PI_2, FRAC_PI_2);
        }
        if let Some(mut f) = accel {
            if let Some(w) = gyro {
                // a = v̇ + ω × v with v = (V, 0, 0): (0, ω_z V, −ω_y V).
                f[1] -= w[2] * speed;
                f[2] += w[1] * speed;
            }
            let mag = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            let gravity_like = (mag - GRAVITY).abs() <= ACCEL_GATE * GRAVITY;
            if let (true, Some((r, p))) = (gravity_like, accel_attitude(f)) {
                let k = dt / (self.tau + dt);
                self.roll = wrap_pi(self.roll + k * wrap_pi(r - self.roll));
                self.pitch = (self.pitch + k * (p - self.pitch)).clamp(-FRAC_PI_2, FRAC_PI_2);
            }
        }
        if !self.roll.is_finite() || !self.pitch.is_finite() {
            // Cannot happen with finite inputs; never let it out.
            *self = Self::new(self.tau);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::Rng;

    fn specific_force(roll: f64, pitch: f64) -> [f64; 3] {
        [
            GRAVITY * pitch.sin(),
            GRAVITY * roll.sin() * pitch.cos(),
            GRAVITY * roll.cos() * pitch.cos(),
        ]
    }

    #[test]
    fn accel_attitude_inverts_the_gravity_convention() {
        for (r, p) in [
            (0.0, 0.0),
            (0.3, -0.2),
            (-0.5, 0.4),
            (1.0, 1.2),
            (-2.5, 0.1),
        ] {
            let (er, ep) = accel_attitude(specific_force(r, p)).unwrap();
            assert!((er - r).abs() < 1e-12 && (ep - p).abs() < 1e-12, "{r} {p}");
        }
        assert_eq!(accel_attitude([0.0; 3]), None);
        assert_eq!(accel_attitude([f64::NAN, 0.0, 9.81]), None);
    }

    #[test]
    fn converges_on_static_noisy_data_with_gyro_bias() {
        let (roll, pitch) = (8f64.to_radians(), -12f64.to_radians());
        let mut rng = Rng::new(3);
        let mut f = AttitudeFilter::new(0.5);
        let dt = 0.01;
        let bias = [0.002, -0.002, 0.0015];
        // Start from a wrong initial reading (as if the rover was bumped at power-up).
        f.update(Some(specific_force(0.0, 0.0)), None, 0.0, dt);
        let mut sq = 0.0;
        let mut n = 0;
        for k in 0..1000 {
            let mut a = specific_force(roll, pitch);
            for x in &mut a {
                *x += 0.02 * rng.normal();
            }
            let w = [
                bias[0] + 0.002 * rng.normal(),
                bias[1] + 0.002 * rng.normal(),
                bias[2] + 0.002 * rng.normal(),
            ];
            f.update(Some(a), Some(w), 0.0, dt);
            if k >= 500 {
                sq += (f.roll() - roll).powi(2) + (f.pitch() - pitch).powi(2);
                n += 2;
            }
        }
        let rms = (sq / f64::from(n)).sqrt();
        assert!(rms < 0.1f64.to_radians(), "rms {} deg", rms.to_degrees());
    }

    #[test]
    fn gyro_tracks_rotation_between_accel_updates() {
        // Pitching nose up at 0.2 rad/s is a rotation about −y.
        let mut f = AttitudeFilter::new(1e6); // accelerometer practically ignored
        f.update(Some(specific_force(0.0, 0.0)), None, 0.0, 0.01);
        for _ in 0..100 {
            f.update(
                Some(specific_force(0.0, 0.0)),
                Some([0.0, -0.2, 0.0]),
                0.0,
                0.01,
            );
        }
        assert!((f.pitch() - 0.2).abs() < 1e-6, "{}", f.pitch());
        assert!(f.roll().abs() < 1e-9);
        // Rolling left side up is rotation about +x.
        for _ in 0..50 {
            f.update(None, Some([0.1, 0.0, 0.0]), 0.0, 0.01);
        }
        assert!((f.roll() - 0.05).abs() < 1e-3, "{}", f.roll());
    }

    #[test]
    fn centripetal_force_is_not_read_as_tilt() {
        // Level, turning left at 0.4 rad/s while driving at 0.5 m/s: the accelerometer sees the
        // centripetal ω_z·V to the left, which must not be read as roll.
        let mut f = AttitudeFilter::new(0.1);
        f.update(Some(specific_force(0.0, 0.0)), None, 0.0, 0.01);
        let (v, wz) = (0.5, 0.4);
        for _ in 0..200 {
            f.update(Some([0.0, wz * v, GRAVITY]), Some([0.0, 0.0, wz]), v, 0.01);
        }
        assert!(f.roll().abs() < 1e-9, "{}", f.roll());
        assert!(f.pitch().abs() < 1e-9, "{}", f.pitch());
    }

    #[test]
    fn invalid_inputs_hold_and_never_nan() {
        let mut f = AttitudeFilter::new(0.5);
        f.update(None, Some([f64::NAN; 3]), f64::NAN, f64::NAN);
        assert!(!f.initialised());
        f.update(Some(specific_force(0.1, 0.2)), None, 0.0, 0.01);
        let (r, p) = (f.roll(), f.pitch());
        f.update(
            Some([f64::NAN, 0.0, 1.0]),
            Some([f64::INFINITY; 3]),
            1.0,
            0.01,
        );
        assert_eq!((f.roll(), f.pitch()), (r, p));
        f.update(
            Some([1e300, 1e300, 1e300]),
            Some([1e300, 0.0, 0.0]),
            1e300,
            1e300,
        );
        assert!(f.roll().is_finite() && f.pitch().is_finite());
    }
}
