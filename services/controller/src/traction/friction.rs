//! The online friction estimate µ̂ per wheel, from where slip sets in.
//!
//! At the tick a wheel starts to spin it was transmitting about as much as the ground holds:
//! `|T|/N` there (T = M/R of the torque it was given, N the optimiser's predicted normal force)
//! is a measurement of its friction, and µ̂ moves [`ONSET_WEIGHT`] of the way to it. A wheel
//! that grips while transmitting more than µ̂ proves µ̂ too low: µ̂ rises to what it carries.
//! Both use the model's N, so µ̂ is the friction in the units in which the optimiser's required
//! µ is stated, which is what the slow-down compares it with.

use shm_types::WHEELS;

/// Fraction of the way µ̂ moves to a slip-onset measurement.
pub const ONSET_WEIGHT: f64 = 0.5;

/// Smallest predicted normal force a measurement is taken at (N): below it |T|/N is noise.
pub const MIN_NORMAL_N: f64 = 1.0;

/// Smallest predicted normal force a measurement is taken at, as a fraction of the mean over
/// the wheels: a wheel the model sees nearly unloaded has a |T|/N the model's error dominates.
pub const MIN_NORMAL_OF_MEAN: f64 = 0.25;

/// Bounds of µ̂.
const MU_RANGE: (f64, f64) = (0.02, 5.0);

/// µ̂ of each wheel.
#[derive(Debug, Clone)]
pub struct FrictionEstimate {
    mu: [f64; WHEELS],
}

impl FrictionEstimate {
    /// Every wheel at `initial`.
    pub fn new(initial: f64) -> Self {
        Self {
            mu: [initial.clamp(MU_RANGE.0, MU_RANGE.1); WHEELS],
        }
    }

    /// One step: the torque each wheel was given over the last period (N·m), the wheel radius
    /// (m), the predicted normal forces (N), the wheels whose slip set in (`onset`) and those
    /// that grip (`gripping`), as bit masks.
    pub fn update(
        &mut self,
        applied: &[f64; WHEELS],
        radius: f64,
        normals: &[f64; WHEELS],
        onset: u32,
        gripping: u32,
    ) {
        let mean = normals.iter().filter(|n| n.is_finite()).sum::<f64>() / WHEELS as f64;
        let least = MIN_NORMAL_N.max(MIN_NORMAL_OF_MEAN * mean);
        for i in 0..WHEELS {
            let n = normals[i];
            if !(n.is_finite() && n >= least) {
                continue;
            }
            let obs = applied[i].abs() / radius.max(1e-3) / n;
            if !obs.is_finite() {
                continue;
            }
            let mu = &mut self.mu[i];
            if onset & (1 << i) != 0 {
                *mu += ONSET_WEIGHT * (obs - *mu);
            } else if gripping & (1 << i) != 0 && obs > *mu {
                *mu = obs;
            }
            *mu = mu.clamp(MU_RANGE.0, MU_RANGE.1);
        }
    }

    /// µ̂ per wheel.
    pub fn mu(&self) -> [f64; WHEELS] {
        self.mu
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slip_onset_pulls_mu_down_and_grip_above_it_pushes_it_up() {
        let mut f = FrictionEstimate::new(1.0);
        let n = [20.0; WHEELS];
        // Wheel 1 slips at 0.6 N·m on 20 N with R = 0.075: |T|/N = 0.4.
        let mut applied = [0.3; WHEELS];
        applied[1] = 0.6;
        f.update(&applied, 0.075, &n, 1 << 1, 0);
        assert!((f.mu()[1] - 0.7).abs() < 1e-12, "{:?}", f.mu());
        f.update(&applied, 0.075, &n, 1 << 1, 0);
        assert!((f.mu()[1] - 0.55).abs() < 1e-12);
        assert_eq!(f.mu()[0], 1.0, "a wheel without events keeps its µ̂");
        // Gripping at |T|/N = 0.6 > µ̂: µ̂ is at least that.
        applied[1] = 0.9;
        f.update(&applied, 0.075, &n, 0, 1 << 1);
        assert!((f.mu()[1] - 0.6).abs() < 1e-12);
        // Gripping below µ̂ says nothing; nor does a wheel without load.
        applied[1] = 0.1;
        f.update(&applied, 0.075, &n, 0, 1 << 1);
        assert!((f.mu()[1] - 0.6).abs() < 1e-12);
        let mut light = n;
        light[1] = 4.0;
        f.update(&[3.0; WHEELS], 0.075, &light, 1 << 1, 0);
        assert!(
            (f.mu()[1] - 0.6).abs() < 1e-12,
            "under a quarter of the mean load"
        );
    }
}
