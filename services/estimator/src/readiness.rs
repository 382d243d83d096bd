//! When an estimate may be acted on: after `estimator.settle_samples` consecutive steady
//! samples since the estimator, or its input, started or resumed.
//!
//! A filter that starts from one sample starts from whatever that sample happened to be: an
//! accelerometer read while the brake decelerates the rover tilts the attitude by
//! atan(a/g) and, through the gravity term, corrupts the speed. So the estimate is
//! [`EstimateStatus::Initialising`] until a window of samples is steady: the specific force
//! is gravity-sized and keeps its direction, the body does not rotate, and the wheels agree on
//! a speed that does not change. An attitude more than 1° from the window's mean specific force
//! then starts again from it, a speed more than 0.02 m/s from the wheels' from theirs. Until
//! then the controller holds the rover, which makes the samples steady.
//!
//! The window starts again on a new input incarnation (the sensor process restarted), a tick
//! that does not advance, or a gap of more than [`GAP_TICKS`] ticks (the estimator or its input
//! stopped for a while): what the filters hold is then from another moment. A valid estimate
//! also lapses when the wheels give no speed for more than [`LOST_ODOMETRY_TICKS`] samples in
//! a row; single samples without one (a repeated encoder reading in real time) do not matter.

use crate::attitude::{G, accel_attitude};
use shm_types::EstimateStatus;

/// Largest deviation of the specific force's magnitude from g in a steady sample (fraction of g).
pub const STEADY_GRAVITY_TOL: f64 = 0.03;
/// Largest body rate in a steady sample (rad/s).
pub const STEADY_GYRO_RAD_S: f64 = 0.05;
/// Largest angle between a steady sample's specific force and the window's mean (rad): 1°, the
/// tilt a forward acceleration of 0.17 m/s² gives.
pub const STEADY_DIRECTION_RAD: f64 = 0.0175;
/// Largest spread of the wheels' agreed speed over the window (m/s), beyond two encoder quanta:
/// a rover slowing down is not steady.
pub const STEADY_SPEED_SPREAD_MPS: f64 = 0.01;
/// A jump of more than this many ticks between two inputs starts the window again.
pub const GAP_TICKS: u64 = 10;
/// A valid estimate whose wheels have agreed on no speed for more than this many consecutive
/// samples is dead-reckoning on the accelerometer alone: it is no longer valid.
pub const LOST_ODOMETRY_TICKS: u32 = 20;

/// What one sample offers the readiness check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The input's tick.
    pub tick: u64,
    /// The input producer's incarnation.
    pub incarnation: u64,
    /// Specific force (m/s², body frame), if the accelerometer is valid.
    pub accel: Option<[f64; 3]>,
    /// Body rates (rad/s), if the gyro is valid.
    pub gyro: Option<[f64; 3]>,
    /// The wheels' agreed speed (m/s), if they agree.
    pub odometry: Option<f64>,
    /// The speed of one encoder count per tick (m/s).
    pub quantum: f64,
}

/// What the filters start from once the window is steady.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    /// Roll (rad) of the window's mean specific force.
    pub roll: f64,
    /// Pitch (rad) of the window's mean specific force.
    pub pitch: f64,
    /// The wheels' agreed speed in the last sample (m/s).
    pub speed: f64,
}

/// The readiness gate of one estimator.
#[derive(Debug, Clone)]
pub struct Readiness {
    needed: u32,
    status: EstimateStatus,
    last: Option<(u64, u64)>,
    count: u32,
    without_odometry: u32,
    force_sum: [f64; 3],
    speed_range: (f64, f64),
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

impl Readiness {
    /// A gate that needs `settle_samples` steady samples (at least one).
    pub fn new(settle_samples: u32) -> Self {
        Self {
            needed: settle_samples.max(1),
            status: EstimateStatus::Initialising,
            last: None,
            count: 0,
            without_odometry: 0,
            force_sum: [0.0; 3],
            speed_range: (f64::INFINITY, f64::NEG_INFINITY),
        }
    }

    /// The status after the last [`Readiness::update`].
    pub fn status(&self) -> EstimateStatus {
        self.status
    }

    fn restart_window(&mut self) {
        self.count = 0;
        self.force_sum = [0.0; 3];
        self.speed_range = (f64::INFINITY, f64::NEG_INFINITY);
    }

    /// Whether `s` continues the window as a steady sample.
    fn steady(&self, s: &Sample, f: [f64; 3], v: f64) -> bool {
        let mag = norm(f);
        if (mag - G).abs() > STEADY_GRAVITY_TOL * G {
            return false;
        }
        // A non-finite rate is not steady either.
        if !s.gyro.is_some_and(|w| norm(w) <= STEADY_GYRO_RAD_S) {
            return false;
        }
        if self.count == 0 {
            return true;
        }
        let m = self.force_sum;
        let cos = (m[0] * f[0] + m[1] * f[1] + m[2] * f[2]) / (norm(m) * mag);
        let (lo, hi) = self.speed_range;
        cos >= STEADY_DIRECTION_RAD.cos()
            && v.max(hi) - v.min(lo) <= 2.0 * s.quantum + STEADY_SPEED_SPREAD_MPS
    }

    /// One input sample. Returns where the filters start when the window has just become
    /// steady (the status turns [`EstimateStatus::Valid`] with it); `None` otherwise.
    pub fn update(&mut self, s: &Sample) -> Option<Start> {
        let resumed = match self.last {
            None => true,
            Some((tick, inc)) => {
                inc != s.incarnation || s.tick <= tick || s.tick - tick > GAP_TICKS
            }
        };
        self.last = Some((s.tick, s.incarnation));
        if resumed {
            self.status = EstimateStatus::Initialising;
            self.restart_window();
        }
        let accel = s.accel.filter(|f| f.iter().all(|x| x.is_finite()));
        let odometry = s.odometry.filter(|v| v.is_finite());
        self.without_odometry = if odometry.is_some() {
            0
        } else {
            self.without_odometry.saturating_add(1)
        };
        if self.status == EstimateStatus::Valid {
            if self.without_odometry > LOST_ODOMETRY_TICKS {
                self.status = EstimateStatus::Initialising;
                self.restart_window();
            }
            return None;
        }
        let (Some(f), Some(v)) = (accel, odometry) else {
            self.restart_window();
            return None;
        };
        if !self.steady(s, f, v) {
            self.restart_window();
            if !self.steady(s, f, v) {
                return None;
            }
        }
        self.count += 1;
        for (sum, x) in self.force_sum.iter_mut().zip(f) {
            *sum += x;
        }
        self.speed_range = (self.speed_range.0.min(v), self.speed_range.1.max(v));
        if self.count < self.needed {
            return None;
        }
        let (roll, pitch) = accel_attitude(self.force_sum)?;
        self.status = EstimateStatus::Valid;
        Some(Start {
            roll,
            pitch,
            speed: v,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at_rest(tick: u64, pitch: f64) -> Sample {
        Sample {
            tick,
            incarnation: 7,
            accel: Some([G * pitch.sin(), 0.0, G * pitch.cos()]),
            gyro: Some([0.0; 3]),
            odometry: Some(0.0),
            quantum: 0.0115,
        }
    }

    #[test]
    fn valid_after_the_settle_samples_with_the_attitude_of_their_mean() {
        let mut r = Readiness::new(10);
        let pitch = 0.2;
        for k in 0..9 {
            assert_eq!(r.update(&at_rest(k, pitch)), None);
            assert_eq!(r.status(), EstimateStatus::Initialising);
        }
        let start = r.update(&at_rest(9, pitch)).expect("steady after 10");
        assert_eq!(r.status(), EstimateStatus::Valid);
        assert!((start.pitch - pitch).abs() < 1e-12 && start.roll.abs() < 1e-12);
        assert_eq!(r.update(&at_rest(10, pitch)), None);
        assert_eq!(r.status(), EstimateStatus::Valid);
    }

    #[test]
    fn a_braking_rover_is_not_steady_until_it_has_stopped() {
        // Decelerating at 2 m/s² from 0.3 m/s: the specific force tilts by 11.5°, the speed
        // falls. Only the samples after the stop count.
        let mut r = Readiness::new(10);
        let mut v: f64 = 0.3;
        let mut k = 0;
        while v > 0.0 {
            let mut s = at_rest(k, 0.0);
            s.accel = Some([-2.0, 0.0, G]);
            s.odometry = Some(v);
            assert_eq!(r.update(&s), None, "tick {k}");
            v -= 0.02;
            k += 1;
        }
        for j in 0..9 {
            assert_eq!(r.update(&at_rest(k + j, 0.0)), None);
        }
        let start = r.update(&at_rest(k + 9, 0.0)).expect("steady at rest");
        assert!(start.pitch.abs() < 1e-12, "pitch {}", start.pitch);
    }

    #[test]
    fn rotation_a_bump_or_missing_wheels_restart_the_window() {
        for spoil in 0..3 {
            let mut r = Readiness::new(5);
            for k in 0..4 {
                r.update(&at_rest(k, 0.0));
            }
            let mut s = at_rest(4, 0.0);
            match spoil {
                0 => s.gyro = Some([0.0, 0.2, 0.0]),
                1 => s.accel = Some([0.0, 0.0, 1.2 * G]),
                _ => s.odometry = None,
            }
            assert_eq!(r.update(&s), None);
            for k in 5..9 {
                assert_eq!(r.update(&at_rest(k, 0.0)), None, "spoil {spoil} tick {k}");
            }
            assert!(r.update(&at_rest(9, 0.0)).is_some(), "spoil {spoil}");
        }
    }

    #[test]
    fn a_new_input_incarnation_a_gap_or_a_repeated_tick_start_again() {
        for resume in 0..3 {
            let mut r = Readiness::new(3);
            for k in 0..3 {
                r.update(&at_rest(k, 0.0));
            }
            assert_eq!(r.status(), EstimateStatus::Valid);
            let mut s = at_rest(3, 0.0);
            match resume {
                0 => s.incarnation = 8,
                1 => s.tick = 3 + GAP_TICKS,
                _ => s.tick = 2,
            }
            r.update(&s);
            assert_eq!(r.status(), EstimateStatus::Initialising, "resume {resume}");
        }
        // A gap of exactly GAP_TICKS is still continuous.
        let mut r = Readiness::new(3);
        for k in 0..3 {
            r.update(&at_rest(k, 0.0));
        }
        r.update(&at_rest(2 + GAP_TICKS, 0.0));
        assert_eq!(r.status(), EstimateStatus::Valid);
    }

    #[test]
    fn a_valid_estimate_lapses_only_when_the_wheels_stay_silent() {
        let mut r = Readiness::new(3);
        for k in 0..3 {
            r.update(&at_rest(k, 0.0));
        }
        let silent = |k| Sample {
            odometry: None,
            ..at_rest(k, 0.0)
        };
        // A few samples without odometry now and then: still valid.
        for k in 3..100 {
            let s = if k % 4 == 0 {
                silent(k)
            } else {
                at_rest(k, 0.0)
            };
            r.update(&s);
            assert_eq!(r.status(), EstimateStatus::Valid, "tick {k}");
        }
        for k in 100..100 + u64::from(LOST_ODOMETRY_TICKS) {
            r.update(&silent(k));
            assert_eq!(r.status(), EstimateStatus::Valid, "tick {k}");
        }
        r.update(&silent(100 + u64::from(LOST_ODOMETRY_TICKS)));
        assert_eq!(r.status(), EstimateStatus::Initialising);
    }

    #[test]
    fn steady_driving_is_ready_too() {
        let mut r = Readiness::new(10);
        let mut got = None;
        for k in 0..10 {
            let mut s = at_rest(k, 0.05);
            s.odometry = Some(0.1 + if k % 2 == 0 { 0.0 } else { 0.0115 });
            got = r.update(&s);
        }
        let start = got.expect("a rover at a steady 0.1 m/s is steady");
        assert!((start.speed - 0.1115).abs() < 1e-12);
    }
}
