//! The slip-aware body speed of the traction mode's velocity loop and slip detection.
//!
//! The mean of the wheels is what a spinning wheel corrupts, and the estimator's odometry vote
//! (`State::speed_mps`) survives one or two slipping wheels but not a majority. A wheel that is
//! driven only ever reads fast when it slips, so the wheels that read slowest in the direction
//! of travel are the ones that grip: the measurement is the lower (in that direction) of the
//! state's speed and the second-slowest wheel's kinematic body speed ([`low_slip_speed`]; the
//! second rather than the slowest, so one blocked or skidding wheel does not drag it to zero).
//! The accelerometer's forward acceleration (gravity removed with the state's pitch) is the fast
//! input of a complementary filter around that measurement, as in the estimator: the filter
//! follows a true acceleration at once, and the slow wheels hold it to the ground.

use shm_types::WHEELS;

/// The second-slowest of the usable wheel body speeds in `direction` (+1 forwards, −1
/// backwards): the slowest when only one or two are usable, `None` without any.
pub fn low_slip_speed(speeds: &[Option<f64>; WHEELS], direction: f64) -> Option<f64> {
    let d = if direction < 0.0 { -1.0 } else { 1.0 };
    let mut v = [f64::INFINITY; WHEELS];
    let mut n = 0;
    for x in speeds.iter().flatten().filter(|x| x.is_finite()) {
        v[n] = x * d;
        n += 1;
    }
    let v = &mut v[..n];
    v.sort_unstable_by(f64::total_cmp);
    let pick = if n > 2 { 1 } else { 0 };
    v.get(pick).map(|x| x * d)
}

/// Complementary filter of the measured speed (slow) and the forward acceleration (fast).
#[derive(Debug, Clone)]
pub struct SpeedEstimate {
    v: Option<f64>,
    tau_s: f64,
}

impl SpeedEstimate {
    /// A filter whose measurement has time constant `tau_s` (s).
    pub fn new(tau_s: f64) -> Self {
        Self {
            v: None,
            tau_s: tau_s.max(0.0),
        }
    }

    /// Forgets the estimate (after a hold): the next update starts at its measurement.
    pub fn reset(&mut self) {
        self.v = None;
    }

    /// One step: `state_speed` (m/s), the lowest-slip wheel speed `wheels` (m/s, `None`: none
    /// usable), the forward acceleration `accel` (m/s², `None`: no accelerometer), the
    /// `direction` of travel (sign) and `dt` (s; 0: the estimate jumps to its measurement).
    /// Returns the estimate (m/s).
    pub fn update(
        &mut self,
        state_speed: f64,
        wheels: Option<f64>,
        accel: Option<f64>,
        direction: f64,
        dt: f64,
    ) -> f64 {
        let d = if direction < 0.0 { -1.0 } else { 1.0 };
        let measured = match wheels.filter(|w| w.is_finite()) {
            Some(w) if w * d < state_speed * d => w,
            _ => state_speed,
        };
        let v = match (self.v, dt > 0.0) {
            (Some(v), true) => {
                let predicted = v + accel.filter(|a| a.is_finite()).unwrap_or(0.0) * dt;
                let k = dt / (self.tau_s + dt);
                predicted + k * (measured - predicted)
            }
            _ => measured,
        };
        self.v = Some(v);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spinning_wheels_do_not_drag_the_speed_up() {
        // Four of six wheels spin at three times the body speed: their mean reads 0.23 m/s
        // and a median vote 0.3 m/s; the second-slowest wheel still reads the ground's 0.1.
        let w = [
            Some(0.3),
            Some(0.1),
            Some(0.3),
            Some(0.1),
            Some(0.3),
            Some(0.3),
        ];
        assert_eq!(low_slip_speed(&w, 1.0), Some(0.1));
        // One blocked wheel is not the estimate either.
        let w = [Some(0.0), Some(0.1), Some(0.1), Some(0.11), None, Some(0.1)];
        assert_eq!(low_slip_speed(&w, 1.0), Some(0.1));
        // Backwards, the slowest is the one least negative.
        let w = [
            Some(-0.3),
            Some(-0.05),
            Some(-0.3),
            Some(-0.05),
            Some(-0.3),
            Some(-0.3),
        ];
        assert_eq!(low_slip_speed(&w, -1.0), Some(-0.05));
        assert_eq!(low_slip_speed(&[None; WHEELS], 1.0), None);

        let mut f = SpeedEstimate::new(0.05);
        // A state speed corrupted by a slipping majority (0.3) gives way to the wheels' 0.1.
        assert_eq!(f.update(0.3, Some(0.1), None, 1.0, 0.01), 0.1);
        // A wheel estimate above the state's is not taken.
        let mut f = SpeedEstimate::new(0.05);
        assert_eq!(f.update(0.08, Some(0.1), None, 1.0, 0.01), 0.08);
    }

    #[test]
    fn the_accelerometer_leads_and_the_measurement_holds_it() {
        let mut f = SpeedEstimate::new(0.1);
        f.update(0.0, Some(0.0), Some(0.0), 1.0, 0.01);
        // A true acceleration of 1 m/s² seen first by the accelerometer alone: after 50 ms the
        // estimate has followed it (0.05 m/s) to within the measurement's pull.
        let mut v = 0.0;
        for _ in 0..5 {
            v = f.update(0.0, Some(0.0), Some(1.0), 1.0, 0.01);
        }
        assert!(v > 0.02 && v < 0.05, "{v}");
        // A steady measurement wins in the end, whatever a small accelerometer bias says.
        for _ in 0..500 {
            v = f.update(0.1, Some(0.1), Some(0.01), 1.0, 0.01);
        }
        assert!((v - 0.1).abs() < 0.002, "{v}");
    }
}
