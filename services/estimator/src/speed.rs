//! Rover speed Vr: a robust consensus of the wheels' odometry, fused with the IMU's forward
//! acceleration.
//!
//! A slipping wheel turns faster (or slower) than the ground under it, so its odometry must not
//! drag the estimate. With six wheels, the median of their implied speeds is unaffected by one or
//! two outliers; wheels further from it than a tolerance (three robust standard deviations from the
//! median absolute deviation, but never less than the encoder quantisation and 10 % of the speed)
//! are rejected and the rest are averaged. The consensus is then the slow input of a complementary
//! filter whose fast input is the accelerometer's forward acceleration (gravity removed with the
//! estimated pitch): `v ← v + (a − b)·dt`, then `v ← v + k·e`, `k = dt/(τ + dt)`, `e = v_odo − v`.
//! The filter also learns the acceleration's bias `b ← b − dt/(τ·T_b)·e` (T_b = [`BIAS_TAU_S`]):
//! a pitch error of 0.1° leaks 17 mm/s² of gravity into `a`, which would otherwise hold the
//! estimate b·τ (≈ 1 mm/s) off the odometry for good, and the velocity loop would hold the rover
//! creeping at that speed.

use robust_stats::{median, median_and_sigma};
use shm_types::WHEELS;

/// Rejection threshold in robust standard deviations.
const REJECT_SIGMAS: f64 = 3.0;

/// Relative part of the rejection tolerance (fraction of |median|).
const REJECT_RELATIVE: f64 = 0.1;

/// Largest speed the estimate may report (m/s); beyond it the rover would be falling.
pub const SPEED_LIMIT_MPS: f64 = 5.0;

/// Outcome of the odometry vote.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Consensus {
    /// Mean of the agreeing wheels' speeds (m/s).
    pub speed: f64,
    /// Bit i: wheel i took part and agreed.
    pub used: u32,
    /// Bit i: wheel i took part and was rejected.
    pub rejected: u32,
}

/// Votes a speed from the wheels' implied speeds (`None`: wheel not usable this tick). `floor` is
/// the smallest rejection tolerance (m/s), `quantum` the speed of one encoder count per tick
/// (m/s). With one or two wheels there is no majority: their mean is taken and nothing is
/// rejected. `None` when no wheel is usable.
pub fn odometry_consensus(
    speeds: &[Option<f64>; WHEELS],
    floor: f64,
    quantum: f64,
) -> Option<Consensus> {
    let mut vals = [0.0; WHEELS];
    let mut n = 0;
    for v in speeds.iter().flatten().filter(|v| v.is_finite()) {
        vals[n] = *v;
        n += 1;
    }
    if n == 0 {
        return None;
    }
    let usable = |i: usize| speeds[i].filter(|v| v.is_finite());
    if n <= 2 {
        let speed = vals[..n].iter().sum::<f64>() / n as f64;
        let used = (0..WHEELS)
            .filter(|&i| usable(i).is_some())
            .fold(0, |m, i| m | 1 << i);
        return Some(Consensus {
            speed,
            used,
            rejected: 0,
        });
    }
    let (med, sigma) = median_and_sigma(&mut vals[..n]);
    let tol = (REJECT_SIGMAS * sigma).max(floor.max(0.0) + REJECT_RELATIVE * med.abs());
    let (mut agree, mut count, mut used, mut rejected) = ([0.0; WHEELS], 0, 0u32, 0u32);
    for i in 0..WHEELS {
        if let Some(v) = usable(i) {
            if (v - med).abs() <= tol {
                agree[count] = v;
                count += 1;
                used |= 1 << i;
            } else {
                rejected |= 1 << i;
            }
        }
    }
    // The agreeing wheels vote by their median, corrected by their mean deviation from it with
    // each deviation clamped to one encoder quantum. The bare mean would let two wheels slipping
    // by less than the tolerance pull the estimate by a third of their slip; the bare median is
    // biased to zero at creep speeds, where each encoder moves one count every few ticks and
    // most ticks show no count on most wheels (a rover creeping at 1 mm/s reads as still). The
    // median itself is always within tolerance, so at least one wheel agrees, except for an
    // even count whose median lies between two far-apart halves: then take the median of all.
    let speed = if count > 0 {
        let mut sorted = agree;
        let mid = median(&mut sorted[..count]);
        let q = quantum.max(0.0);
        let shift = agree[..count]
            .iter()
            .map(|v| (v - mid).clamp(-q, q))
            .sum::<f64>()
            / count as f64;
        mid + shift
    } else {
        med
    };
    Some(Consensus {
        speed,
        used,
        rejected,
    })
}

/// Innovation gate: wheels whose implied speed is further than `abs + rel·|predicted|` (m/s)
/// from the filter's prediction are set aside before the vote (a wheel spinning in the air at
/// metres per second must not even reach the median: with only four wheels on the ground, two
/// of them would split the vote). Returns the wheels that pass and the mask of those gated out.
pub fn gate(
    speeds: &[Option<f64>; WHEELS],
    predicted: f64,
    abs: f64,
    rel: f64,
) -> ([Option<f64>; WHEELS], u32) {
    let tol = abs + rel * predicted.abs();
    let mut out = *speeds;
    let mut gated = 0;
    for (i, v) in out.iter_mut().enumerate() {
        if v.is_some_and(|x| !x.is_finite() || (x - predicted).abs() > tol) {
            *v = None;
            gated |= 1 << i;
        }
    }
    (out, gated)
}

/// Time constant (s) of the filter's acceleration-bias estimate (its slow pole).
pub const BIAS_TAU_S: f64 = 1.0;
/// The bias is learnt only from odometry within this of the estimate (m/s): a persistent small
/// leak, not a jump (a wheel reacquired, a landing) that the accelerometer did not see.
pub const BIAS_LEARN_MAX_MPS: f64 = 0.02;
/// Largest bias the filter believes (m/s²): 3° of pitch error.
pub const BIAS_MAX_MPS2: f64 = 0.5;

/// Complementary filter of odometry (slow) and IMU forward acceleration (fast), with the
/// acceleration's bias estimated.
#[derive(Debug, Clone)]
pub struct SpeedFilter {
    tau: f64,
    v: f64,
    bias: f64,
    initialised: bool,
}

impl SpeedFilter {
    /// A filter with time constant `tau_s` (s); reports 0 until the first odometry.
    pub fn new(tau_s: f64) -> Self {
        Self {
            tau: if tau_s.is_finite() && tau_s > 0.0 {
                tau_s
            } else {
                0.05
            },
            v: 0.0,
            bias: 0.0,
            initialised: false,
        }
    }

    /// Starts the filter again at speed `v` (m/s) with no acceleration bias; a non-finite `v`
    /// leaves it waiting for the next odometry.
    pub fn reset(&mut self, v: f64) {
        *self = Self::new(self.tau);
        if v.is_finite() {
            self.v = v.clamp(-SPEED_LIMIT_MPS, SPEED_LIMIT_MPS);
            self.initialised = true;
        }
    }

    /// The estimated bias of the forward acceleration (m/s²).
    pub fn accel_bias(&self) -> f64 {
        self.bias
    }

    /// The estimate (m/s).
    pub fn speed(&self) -> f64 {
        self.v
    }

    /// The speed predicted one step ahead from the acceleration (m/s²; `None`: no
    /// accelerometer), or `None` before the first odometry.
    pub fn predict(&self, accel: Option<f64>, dt: f64) -> Option<f64> {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let a = accel.filter(|a| a.is_finite()).unwrap_or(0.0);
        let p = self.v + (a - self.bias) * dt;
        (self.initialised && p.is_finite()).then_some(p)
    }

    /// One step: `odometry` is the consensus speed (None: none this tick), `accel` the forward
    /// acceleration (None: accelerometer invalid), `dt` (s, 0 when unknown).
    pub fn update(&mut self, odometry: Option<f64>, accel: Option<f64>, dt: f64) -> f64 {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let odometry = odometry.filter(|v| v.is_finite());
        let accel = accel.filter(|a| a.is_finite());
        if !self.initialised {
            if let Some(v) = odometry {
                self.v = v;
                self.initialised = true;
            }
        } else {
            if let Some(a) = accel {
                self.v += (a - self.bias) * dt;
            }
            if let Some(v) = odometry {
                let e = v - self.v;
                self.v += dt / (self.tau + dt) * e;
                if accel.is_some() && e.abs() <= BIAS_LEARN_MAX_MPS {
                    self.bias = (self.bias - dt / (self.tau * BIAS_TAU_S) * e)
                        .clamp(-BIAS_MAX_MPS2, BIAS_MAX_MPS2);
                }
            }
        }
        if !(self.v.is_finite() && self.bias.is_finite()) {
            self.v = odometry.unwrap_or(0.0);
            self.bias = 0.0;
        }
        self.v = self.v.clamp(-SPEED_LIMIT_MPS, SPEED_LIMIT_MPS);
        self.v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::Rng;

    fn some(v: [f64; WHEELS]) -> [Option<f64>; WHEELS] {
        v.map(Some)
    }

    #[test]
    fn ignores_one_and_two_slipping_wheels() {
        let good = [0.101, 0.099, 0.1, 0.1, 0.102, 0.098];
        let c = odometry_consensus(&some(good), 0.01, 0.0).unwrap();
        assert_eq!(c.rejected, 0);
        assert!((c.speed - 0.1).abs() < 1e-12);

        // One wheel spinning at three times the ground speed.
        let mut one = good;
        one[2] = 0.3;
        let c = odometry_consensus(&some(one), 0.01, 0.0).unwrap();
        assert_eq!(c.rejected, 1 << 2);
        assert!((c.speed - 0.1).abs() < 0.002, "{}", c.speed);

        // Two slipping: one spinning forward, one skidding backwards.
        let mut two = good;
        two[0] = 0.25;
        two[5] = -0.05;
        let c = odometry_consensus(&some(two), 0.01, 0.0).unwrap();
        assert_eq!(c.rejected, (1 << 0) | (1 << 5));
        assert!((c.speed - 0.1).abs() < 0.002, "{}", c.speed);

        // Two spinning the same way.
        let mut same = good;
        same[1] = 0.2;
        same[4] = 0.21;
        let c = odometry_consensus(&some(same), 0.01, 0.0).unwrap();
        assert_eq!(c.rejected.count_ones(), 2);
        assert!((c.speed - 0.1).abs() < 0.002, "{}", c.speed);
    }

    #[test]
    fn creeping_wheels_that_count_rarely_give_their_mean_speed() {
        // 0.7 mm/s with one count worth 11.5 mm/s per tick: each wheel shows a count about one
        // tick in sixteen, out of phase with the others. Over a second the vote must average to
        // the creep speed (the bare median of these mostly-zero ticks is zero on 99 of 100).
        let (q, v, n) = (0.0115, 0.0007, 100);
        let mut counts = [0i64; WHEELS];
        let mut sum = 0.0;
        for t in 1..=n {
            let mut speeds = [None; WHEELS];
            for (i, (s, c)) in speeds.iter_mut().zip(counts.iter_mut()).enumerate() {
                let now = (i as f64 / WHEELS as f64 + t as f64 * v / q).floor() as i64;
                *s = Some((now - *c) as f64 * q);
                *c = now;
            }
            sum += odometry_consensus(&speeds, 1.5 * q, q).unwrap().speed;
        }
        let mean = sum / n as f64;
        assert!(
            (mean - v).abs() < q / n as f64,
            "mean vote {mean} m/s, creep {v} m/s"
        );
    }

    #[test]
    fn gate_sets_aside_wheels_far_from_the_prediction() {
        // Two wheels landing while spinning at 6 m/s, two on the ground: the vote alone would
        // split 2 : 2.
        let v = [Some(0.1), Some(6.4), None, Some(6.5), None, Some(0.11)];
        let c = odometry_consensus(&v, 0.02, 0.0).unwrap();
        assert!(c.speed > 1.0, "ungated: {}", c.speed);
        let (g, out) = gate(&v, 0.1, 0.15, 0.5);
        assert_eq!(out, (1 << 1) | (1 << 3));
        let c = odometry_consensus(&g, 0.02, 0.0).unwrap();
        assert!((c.speed - 0.105).abs() < 1e-12);
    }

    #[test]
    fn few_wheels_and_nan() {
        let mut v = [None; WHEELS];
        assert_eq!(odometry_consensus(&v, 0.01, 0.0), None);
        v[3] = Some(0.2);
        v[4] = Some(f64::NAN);
        let c = odometry_consensus(&v, 0.01, 0.0).unwrap();
        assert_eq!((c.speed, c.used, c.rejected), (0.2, 1 << 3, 0));
        v[0] = Some(0.1);
        v[1] = Some(0.1);
        let c = odometry_consensus(&v, 0.01, 0.0).unwrap();
        assert_eq!(c.rejected, 1 << 3);
        assert!((c.speed - 0.1).abs() < 1e-12);
    }

    #[test]
    fn quantised_agreeing_wheels_are_not_rejected() {
        // Encoder quantisation at 100 Hz is about 0.0115 m/s per count: one-count differences
        // must never count as slip when the floor is set to it.
        let q = 0.0115;
        let v = [0.1, 0.1 + q, 0.1 - q, 0.1, 0.1 + q, 0.1];
        let c = odometry_consensus(&some(v), 1.5 * q, q).unwrap();
        assert_eq!(c.rejected, 0);
    }

    #[test]
    fn a_biased_accelerometer_does_not_bias_the_speed_at_rest() {
        // At rest with 17 mm/s² of gravity leaking into the acceleration (0.1° of pitch error):
        // without the bias state the estimate would sit at b·τ = 0.85 mm/s.
        let mut f = SpeedFilter::new(0.05);
        let dt = 0.01;
        for _ in 0..1000 {
            f.update(Some(0.0), Some(0.017), dt);
        }
        assert!(f.speed().abs() < 1e-5, "speed {}", f.speed());
        assert!(
            (f.accel_bias() - 0.017).abs() < 1e-4,
            "bias {}",
            f.accel_bias()
        );
    }

    #[test]
    fn filter_follows_odometry_and_uses_the_accelerometer_between() {
        let mut f = SpeedFilter::new(0.05);
        assert_eq!(
            f.update(None, Some(1.0), 0.01),
            0.0,
            "nothing before odometry"
        );
        let mut rng = Rng::new(9);
        let dt = 0.01;
        let mut truth = 0.0;
        let mut sq = 0.0;
        for k in 0..600 {
            let a = if (100..200).contains(&k) { 0.1 } else { 0.0 };
            truth += a * dt;
            let odo = truth + 0.01 * rng.normal();
            f.update(Some(odo), Some(a + 0.02 * rng.normal()), dt);
            if k > 50 {
                sq += (f.speed() - truth).powi(2);
            }
        }
        let rms = (sq / 549.0).sqrt();
        assert!(rms < 0.005, "rms {rms}");
        // Without odometry it dead-reckons on the accelerometer.
        let (v, b) = (f.speed(), f.accel_bias());
        assert!(b.abs() < 0.01, "no bias to learn here: {b}");
        f.update(None, Some(0.5), 0.1);
        assert!((f.speed() - (v + (0.5 - b) * 0.1)).abs() < 1e-12);
        // Garbage never gets out.
        f.update(Some(f64::NAN), Some(f64::INFINITY), f64::NAN);
        assert!(f.speed().is_finite());
        f.update(Some(1e300), Some(1e300), 1e300);
        assert!(f.speed().is_finite());
    }
}
