//! When an estimate may be acted on: once a window of `estimator.settle_samples` samples since
//! the estimator, or its input, started or resumed is steady by its statistics.
//!
//! A filter that starts from one sample starts from whatever that sample happened to be: an
//! accelerometer read while the brake decelerates the rover tilts the attitude by atan(a/g)
//! and, through the gravity term, corrupts the speed. So the estimate is
//! [`EstimateStatus::Initialising`] until the last `settle_samples` samples are steady, judged
//! on the window as a whole against the sensors' own noise (as the launch file states it), not
//! sample by sample: a real IMU is noisy and a real chassis vibrates. Steady means the mean
//! specific force is gravity-sized, its spread is what the accelerometer's noise explains, the
//! body does not rotate, and the wheels agree on a speed that neither spreads nor trends (a
//! rover speeding up or braking is not steady). The filters then start from the window's mean
//! where they disagree with it. Until then the controller holds the rover, which makes the
//! samples steady.
//!
//! The window starts again on a new input incarnation (the sensor process restarted), a tick
//! that does not advance, a gap of more than [`GAP_TICKS`] ticks, or a sample without the IMU:
//! what the window holds is then from another moment. A sample without the wheels' speed (the
//! sensor read the same hardware sample twice, as a late plant or a real encoder's slower rate
//! makes it do) adds nothing and takes nothing away; the wheels silent for more than
//! [`LOST_ODOMETRY_TICKS`] samples in a row start the window again, and make a valid estimate
//! lapse.

use crate::attitude::accel_attitude;
use shm_types::GRAVITY;
use shm_types::{EstimateStatus, NotReady};
use std::collections::VecDeque;

/// Largest deviation of the window's mean specific force from g (fraction of g).
pub const STEADY_GRAVITY_TOL: f64 = 0.03;
/// Largest mean body rate over the window (rad/s).
pub const STEADY_GYRO_RAD_S: f64 = 0.05;
/// The specific force's RMS spread about the window's mean may be this many times what the
/// accelerometer's noise explains ...
pub const SPREAD_SIGMAS: f64 = 3.0;
/// ... plus this (m/s², 0.3° of tilt): vibration and the physics' own residual at rest.
pub const SPREAD_FLOOR_MPS2: f64 = 0.05;
/// Largest trend of the wheels' speed over the window (m/s²): the forward acceleration that
/// tilts the specific force by 1°, beyond three standard errors of the trend.
pub const STEADY_ACCEL_MPS2: f64 = 0.17;
/// Largest spread of the wheels' agreed speed over the window (m/s), beyond two encoder quanta.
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
    /// Time since the previous sample (s; 0 when unknown).
    pub dt: f64,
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

/// The accelerometer's noise as the launch file states it (`[sensors]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuNoise {
    /// White noise per axis (m/s², standard deviation).
    pub accel_sigma: f64,
    /// Quantisation step (m/s² per count).
    pub accel_lsb: f64,
}

impl ImuNoise {
    /// RMS magnitude of the noise vector about the mean (m/s²): √3 × the per-axis σ, the
    /// quantisation counted as uniform noise of lsb/√12.
    fn spread(self) -> f64 {
        let q = self.accel_lsb / 12f64.sqrt();
        (3.0 * (self.accel_sigma * self.accel_sigma + q * q)).sqrt()
    }
}

/// Why the estimate is not ready yet, and the value of what fails.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// The first criterion that fails ([`NotReady::None`] when ready).
    pub criterion: NotReady,
    /// Its value, in the criterion's unit (see [`NotReady`]).
    pub value: f64,
    /// Its bound.
    pub bound: f64,
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    accel: [f64; 3],
    rate: f64,
    speed: f64,
}

/// The readiness gate of one estimator.
#[derive(Debug, Clone)]
pub struct Readiness {
    needed: usize,
    noise: ImuNoise,
    status: EstimateStatus,
    last: Option<(u64, u64)>,
    window: VecDeque<Entry>,
    without_odometry: u32,
    quantum: f64,
    dt: f64,
    verdict: Verdict,
    /// Time since the estimate was last valid (s; 0 while it is), summed over the samples' dt.
    not_ready_s: f64,
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

impl Readiness {
    /// A gate that needs `settle_samples` steady samples (at least one), judged against the
    /// accelerometer's `noise`.
    pub fn new(settle_samples: u32, noise: ImuNoise) -> Self {
        let needed = settle_samples.max(1) as usize;
        Self {
            needed,
            noise,
            status: EstimateStatus::Initialising,
            last: None,
            window: VecDeque::with_capacity(needed),
            without_odometry: 0,
            quantum: 0.0,
            dt: 0.0,
            verdict: Verdict {
                criterion: NotReady::Filling,
                value: 0.0,
                bound: needed as f64,
            },
            not_ready_s: 0.0,
        }
    }

    /// The status after the last [`Readiness::update`].
    pub fn status(&self) -> EstimateStatus {
        self.status
    }

    /// Why the estimate is not ready after the last update ([`NotReady::None`] once it is).
    pub fn verdict(&self) -> Verdict {
        self.verdict
    }

    /// Time since the estimate was last valid (s; 0 while it is valid).
    pub fn not_ready_s(&self) -> f64 {
        self.not_ready_s
    }

    fn restart_window(&mut self, why: NotReady) {
        self.window.clear();
        self.verdict = Verdict {
            criterion: why,
            value: 0.0,
            bound: self.needed as f64,
        };
    }

    /// The window's mean specific force.
    fn mean_force(&self) -> [f64; 3] {
        let n = self.window.len().max(1) as f64;
        let mut m = [0.0; 3];
        for e in &self.window {
            for (s, x) in m.iter_mut().zip(e.accel) {
                *s += x / n;
            }
        }
        m
    }

    /// The first criterion the full window fails, with its value and bound.
    fn judge(&self) -> Verdict {
        let fail = |criterion, value: f64, bound: f64| {
            // A NaN value fails too.
            (value.is_nan() || value > bound).then_some(Verdict {
                criterion,
                value,
                bound,
            })
        };
        let n = self.window.len() as f64;
        let m = self.mean_force();
        let mag = norm(m);
        let spread = (self
            .window
            .iter()
            .map(|e| (0..3).map(|k| (e.accel[k] - m[k]).powi(2)).sum::<f64>())
            .sum::<f64>()
            / n)
            .sqrt();
        let rate = self.window.iter().map(|e| e.rate).sum::<f64>() / n;
        let (lo, hi) = self
            .window
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), e| {
                (lo.min(e.speed), hi.max(e.speed))
            });
        // Least-squares trend of the speed over the window, and three of its standard errors
        // for speeds quantised to one encoder count per tick.
        let (trend, trend_noise) = if n >= 3.0 && self.dt > 0.0 {
            let tm = (n - 1.0) / 2.0;
            let vm = self.window.iter().map(|e| e.speed).sum::<f64>() / n;
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for (k, e) in self.window.iter().enumerate() {
                let t = k as f64 - tm;
                sxy += t * (e.speed - vm);
                sxx += t * t;
            }
            let sigma_v = self.quantum / 12f64.sqrt();
            (sxy / sxx / self.dt, 3.0 * sigma_v / sxx.sqrt() / self.dt)
        } else {
            (0.0, 0.0)
        };
        fail(
            NotReady::Gravity,
            (mag - GRAVITY).abs() / GRAVITY,
            STEADY_GRAVITY_TOL,
        )
        .or_else(|| fail(NotReady::Rotation, rate, STEADY_GYRO_RAD_S))
        .or_else(|| {
            fail(
                NotReady::Spread,
                spread,
                SPREAD_SIGMAS * self.noise.spread() + SPREAD_FLOOR_MPS2,
            )
        })
        .or_else(|| {
            fail(
                NotReady::SpeedSpread,
                hi - lo,
                2.0 * self.quantum + STEADY_SPEED_SPREAD_MPS,
            )
        })
        .or_else(|| {
            fail(
                NotReady::Acceleration,
                trend.abs(),
                STEADY_ACCEL_MPS2 + trend_noise,
            )
        })
        .unwrap_or(Verdict {
            criterion: NotReady::None,
            value: 0.0,
            bound: 0.0,
        })
    }

    /// One input sample. Returns where the filters start when the window has just become
    /// steady (the status turns [`EstimateStatus::Valid`] with it); `None` otherwise.
    pub fn update(&mut self, s: &Sample) -> Option<Start> {
        let start = self.judge_sample(s);
        let dt = if s.dt.is_finite() && s.dt > 0.0 {
            s.dt
        } else {
            0.0
        };
        self.not_ready_s = match self.status {
            EstimateStatus::Valid => 0.0,
            EstimateStatus::Initialising => self.not_ready_s + dt,
        };
        start
    }

    fn judge_sample(&mut self, s: &Sample) -> Option<Start> {
        let resumed = match self.last {
            None => true,
            Some((tick, inc)) => {
                inc != s.incarnation || s.tick <= tick || s.tick - tick > GAP_TICKS
            }
        };
        self.last = Some((s.tick, s.incarnation));
        if resumed {
            self.status = EstimateStatus::Initialising;
            self.restart_window(NotReady::Filling);
        }
        let accel = s.accel.filter(|f| f.iter().all(|x| x.is_finite()));
        let gyro = s.gyro.filter(|w| w.iter().all(|x| x.is_finite()));
        let odometry = s.odometry.filter(|v| v.is_finite());
        self.without_odometry = if odometry.is_some() {
            0
        } else {
            self.without_odometry.saturating_add(1)
        };
        if self.status == EstimateStatus::Valid {
            if self.without_odometry > LOST_ODOMETRY_TICKS {
                self.status = EstimateStatus::Initialising;
                self.restart_window(NotReady::NoOdometry);
            }
            return None;
        }
        let (Some(f), Some(w)) = (accel, gyro) else {
            self.restart_window(NotReady::NoImu);
            return None;
        };
        let Some(v) = odometry else {
            if self.without_odometry > LOST_ODOMETRY_TICKS {
                self.restart_window(NotReady::NoOdometry);
            }
            return None;
        };
        if s.quantum.is_finite() && s.quantum >= 0.0 {
            self.quantum = s.quantum;
        }
        if s.dt.is_finite() && s.dt > 0.0 {
            self.dt = s.dt;
        }
        if self.window.len() == self.needed {
            self.window.pop_front();
        }
        self.window.push_back(Entry {
            accel: f,
            rate: norm(w),
            speed: v,
        });
        if self.window.len() < self.needed {
            self.verdict = Verdict {
                criterion: NotReady::Filling,
                value: self.window.len() as f64,
                bound: self.needed as f64,
            };
            return None;
        }
        self.verdict = self.judge();
        if self.verdict.criterion != NotReady::None {
            return None;
        }
        let (roll, pitch) = accel_attitude(self.mean_force())?;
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

    const NOISE: ImuNoise = ImuNoise {
        accel_sigma: 0.02,
        accel_lsb: 0.001,
    };

    fn at_rest(tick: u64, pitch: f64) -> Sample {
        Sample {
            tick,
            incarnation: 7,
            accel: Some([GRAVITY * pitch.sin(), 0.0, GRAVITY * pitch.cos()]),
            gyro: Some([0.0; 3]),
            odometry: Some(0.0),
            quantum: 0.0115,
            dt: 0.01,
        }
    }

    /// A deterministic noise in [-1, 1] (a small LCG), for noisy samples.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
        /// Roughly Gaussian with standard deviation `sigma` (sum of three uniforms).
        fn gauss(&mut self, sigma: f64) -> f64 {
            (self.next() + self.next() + self.next()) * sigma
        }
    }

    #[test]
    fn valid_after_the_settle_samples_with_the_attitude_of_their_mean() {
        let mut r = Readiness::new(10, NOISE);
        let pitch = 0.2;
        for k in 0..9 {
            assert_eq!(r.update(&at_rest(k, pitch)), None);
            assert_eq!(r.status(), EstimateStatus::Initialising);
            assert_eq!(r.verdict().criterion, NotReady::Filling);
        }
        let start = r.update(&at_rest(9, pitch)).expect("steady after 10");
        assert_eq!(r.status(), EstimateStatus::Valid);
        assert_eq!(r.verdict().criterion, NotReady::None);
        assert!((start.pitch - pitch).abs() < 1e-12 && start.roll.abs() < 1e-12);
        assert_eq!(r.update(&at_rest(10, pitch)), None);
        assert_eq!(r.status(), EstimateStatus::Valid);
    }

    #[test]
    fn a_noisy_or_vibrating_rover_at_rest_is_ready_in_the_settle_samples() {
        // Noise of the stated σ, and a 0.03 m/s² alternation the solver or a chassis may add,
        // which the sample-by-sample 1° rule of a strict gate would also pass, but a noise of
        // 3σ per axis would not have passed it: the window's statistics do.
        for (sigma, vibration) in [(0.02, 0.0), (0.02, 0.03), (0.0, 0.03), (0.06, 0.0)] {
            let noise = ImuNoise {
                accel_sigma: sigma,
                accel_lsb: 0.001,
            };
            let mut r = Readiness::new(10, noise);
            let mut rng = Lcg(3);
            let mut ready = None;
            for k in 0..14 {
                let mut s = at_rest(k, 0.1);
                let alt = if k % 2 == 0 { vibration } else { -vibration };
                let f = s.accel.unwrap();
                s.accel = Some([
                    f[0] + rng.gauss(sigma),
                    f[1] + alt + rng.gauss(sigma),
                    f[2] + rng.gauss(sigma),
                ]);
                s.gyro = Some([rng.gauss(0.002), rng.gauss(0.002), rng.gauss(0.002)]);
                if r.update(&s).is_some() {
                    ready = Some(k);
                    break;
                }
            }
            assert_eq!(
                ready,
                Some(9),
                "σ {sigma}, vibration {vibration}: {:?}",
                r.verdict()
            );
        }
    }

    #[test]
    fn a_braking_rover_is_not_steady_until_it_has_stopped() {
        // Decelerating at 2 m/s² from 0.3 m/s: the specific force tilts by 11.5°, the speed
        // falls. Only the samples after the stop count.
        let mut r = Readiness::new(10, NOISE);
        let mut v: f64 = 0.3;
        let mut k = 0;
        while v > 0.0 {
            let mut s = at_rest(k, 0.0);
            s.accel = Some([-2.0, 0.0, GRAVITY]);
            s.odometry = Some(v);
            assert_eq!(r.update(&s), None, "tick {k}");
            v -= 0.02;
            k += 1;
        }
        assert_ne!(r.verdict().criterion, NotReady::None);
        let mut start = None;
        for j in 0..10 {
            start = start.or(r.update(&at_rest(k + j, 0.0)));
        }
        let start = start.expect("steady at rest");
        assert!(start.pitch.abs() < 0.05, "pitch {}", start.pitch);
    }

    #[test]
    fn gentle_braking_and_speeding_up_are_not_steady() {
        // 0.3 m/s² (1.8° of tilt, within the gravity tolerance), the speed quantised to
        // encoder counts: the trend of the window's speed fails.
        for sign in [-1.0, 1.0] {
            let mut r = Readiness::new(20, NOISE);
            for k in 0..60u64 {
                let mut s = at_rest(k, 0.0);
                let v = 0.05 + sign * 0.3 * 0.01 * k as f64;
                s.odometry = Some((v / 0.0115).round() * 0.0115);
                s.accel = Some([sign * 0.3, 0.0, GRAVITY]);
                assert_eq!(r.update(&s), None, "sign {sign} tick {k}");
            }
            let why = r.verdict().criterion;
            assert!(
                matches!(why, NotReady::Acceleration | NotReady::SpeedSpread),
                "{:?}",
                r.verdict()
            );
        }
    }

    #[test]
    fn driving_over_bumps_is_not_steady() {
        // Vertical jolts of ±1.5 m/s² at 4 Hz: the spread is not noise, nor the mean gravity.
        let mut r = Readiness::new(10, NOISE);
        for k in 0..100u64 {
            let mut s = at_rest(k, 0.0);
            let t = k as f64 * 0.01;
            s.accel = Some([
                0.0,
                0.0,
                GRAVITY + 1.5 * (std::f64::consts::TAU * 4.0 * t).sin(),
            ]);
            s.odometry = Some(0.1);
            assert_eq!(r.update(&s), None, "tick {k}");
        }
        let why = r.verdict().criterion;
        assert!(
            matches!(why, NotReady::Spread | NotReady::Gravity),
            "{why:?}"
        );
        // 100 samples of 10 ms.
        assert!((r.not_ready_s() - 1.0).abs() < 1e-9, "{}", r.not_ready_s());
    }

    #[test]
    fn a_spoiled_sample_keeps_the_estimate_unready_for_one_window() {
        // Rotation or a bump stays in the sliding window until it has passed; a sample without
        // the IMU starts the window again. Either way: five clean samples later.
        type Spoil = fn(&mut Sample);
        let spoils: [(Spoil, NotReady); 3] = [
            (|s| s.gyro = Some([0.0, 1.0, 0.0]), NotReady::Rotation),
            (
                |s| s.accel = Some([0.0, 0.0, 1.3 * GRAVITY]),
                NotReady::Gravity,
            ),
            (|s| s.gyro = None, NotReady::NoImu),
        ];
        for (spoil, want) in spoils {
            let mut r = Readiness::new(5, NOISE);
            for k in 0..4 {
                r.update(&at_rest(k, 0.0));
            }
            let mut s = at_rest(4, 0.0);
            spoil(&mut s);
            assert_eq!(r.update(&s), None);
            assert_eq!(r.verdict().criterion, want);
            for k in 5..9 {
                assert_eq!(r.update(&at_rest(k, 0.0)), None, "{want:?} tick {k}");
            }
            assert!(r.update(&at_rest(9, 0.0)).is_some(), "{want:?}");
        }
    }

    #[test]
    fn samples_without_the_wheels_speed_neither_fill_nor_empty_the_window() {
        // A repeated hardware sample every other tick (a plant slower than the metronome):
        // ready after five samples with odometry, as without the repeats.
        let mut r = Readiness::new(5, NOISE);
        let mut k = 0;
        for _ in 0..4 {
            r.update(&at_rest(k, 0.0));
            let mut s = at_rest(k + 1, 0.0);
            s.odometry = None;
            assert_eq!(r.update(&s), None);
            k += 2;
        }
        assert_eq!(r.status(), EstimateStatus::Initialising);
        assert!(r.update(&at_rest(k, 0.0)).is_some());
        // Silent wheels for longer than LOST_ODOMETRY_TICKS empty it: NoOdometry, then a
        // whole window again.
        let mut r = Readiness::new(5, NOISE);
        for k in 0..4 {
            r.update(&at_rest(k, 0.0));
        }
        for k in 4..5 + u64::from(LOST_ODOMETRY_TICKS) {
            let mut s = at_rest(k, 0.0);
            s.odometry = None;
            r.update(&s);
        }
        assert_eq!(r.verdict().criterion, NotReady::NoOdometry);
        let k0 = 5 + u64::from(LOST_ODOMETRY_TICKS);
        for k in k0..k0 + 4 {
            assert_eq!(r.update(&at_rest(k, 0.0)), None, "tick {k}");
        }
        assert!(r.update(&at_rest(k0 + 4, 0.0)).is_some());
    }

    #[test]
    fn a_new_input_incarnation_a_gap_or_a_repeated_tick_start_again() {
        for resume in 0..3 {
            let mut r = Readiness::new(3, NOISE);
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
        let mut r = Readiness::new(3, NOISE);
        for k in 0..3 {
            r.update(&at_rest(k, 0.0));
        }
        r.update(&at_rest(2 + GAP_TICKS, 0.0));
        assert_eq!(r.status(), EstimateStatus::Valid);
    }

    #[test]
    fn a_valid_estimate_lapses_only_when_the_wheels_stay_silent() {
        let mut r = Readiness::new(3, NOISE);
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
        assert_eq!(r.verdict().criterion, NotReady::NoOdometry);
    }

    #[test]
    fn steady_driving_is_ready_too() {
        // Unaccelerated motion gives gravity alone: a restart while cruising need not stop.
        let mut r = Readiness::new(10, NOISE);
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
