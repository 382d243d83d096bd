//! The per-tick estimator: [`Sensors`] in, the state vector s ([`State`]) out.

use crate::attitude::AttitudeFilter;
use crate::contact::{contact_angle, robust_contact_vector, tactile_load};
use crate::inputs::{sample_dt, valid_channels};
use crate::kinematics::{Carrier, Geometry, Motion};
use crate::readiness::{ImuNoise, Readiness, Sample};
use crate::speed::{Consensus, SpeedFilter, gate, odometry_consensus};
use rover_config::LaunchConfig;
use shm_types::GRAVITY;
use shm_types::{
    ContactSource, EstimateStatus, Header, Sensors, State, TACTILE_SENSORS, WHEELS, Wheel,
    sensor_valid,
};
use shm_types::{finite_or, wrap_pi};
use std::f64::consts::TAU;

/// Link rates beyond this (rad/s) are glitches of the angle sensors, not motion.
const LINK_RATE_LIMIT: f64 = 20.0;

/// Odometry gate around the predicted speed: `GATE_ABS_MPS + GATE_REL·|predicted|` (m/s).
const GATE_ABS_MPS: f64 = 0.15;
const GATE_REL: f64 = 0.5;

/// Consecutive ticks with every wheel gated out after which the gate is opened once, so an
/// estimate that has gone wrong re-acquires the odometry instead of dead-reckoning for ever.
const REACQUIRE_TICKS: u32 = 20;

/// Smallest odometry rejection tolerance (m/s), whatever the encoder resolution.
const MIN_REJECT_TOL_MPS: f64 = 0.01;

/// Unloaded wheels are left out of the odometry only when at least this many wheels are loaded
/// (a rover whose tactile arrays all read nothing has no working tactile arrays, it is not
/// flying).
const MIN_LOADED_FOR_AIRBORNE: usize = 2;

/// At readiness, a filtered attitude further than this (rad, 1°) from the steady window's is
/// started again from the window.
const RESTART_ATTITUDE_RAD: f64 = 0.0175;

/// At readiness, a filtered speed further than this (m/s) from the wheels' is started again
/// from them.
const RESTART_SPEED_MPS: f64 = 0.02;

/// Half-width (rad) of the window around the contact in which tactile readings count: 90°.
const CONTACT_WINDOW: f64 = std::f64::consts::FRAC_PI_2;

/// Time constant (s) of the load-weighted memory of the contact direction.
const CONTACT_TAU_S: f64 = 0.01;

/// Tactile readings below this (two standard deviations of the sensor noise, fraction of full
/// scale) are taken as noise when the contact angle is computed.
fn tactile_floor(noise: f64) -> f32 {
    if noise.is_finite() {
        (2.0 * noise).clamp(0.0, 0.1) as f32
    } else {
        0.0
    }
}

/// The state estimator of one rover. Call [`update`](Self::update) once per [`Sensors`] sample.
#[derive(Debug, Clone)]
pub struct Estimator {
    threshold: f64,
    tactile_floor: f32,
    geometry: Geometry,
    encoder_cpr: u32,
    attitude: AttitudeFilter,
    speed: SpeedFilter,
    contact: [f64; WHEELS],
    contact_vec: [[f64; 2]; WHEELS],
    source: [ContactSource; WHEELS],
    bogie: [f64; 2],
    fork: f64,
    prev_links: Option<([f64; 2], f64, bool, bool)>,
    wheel_speeds: [Option<f64>; WHEELS],
    consensus: Option<Consensus>,
    gate_misses: u32,
    readiness: Readiness,
    /// Time without a valid estimate (s) after which the state carries its warning.
    ready_warn_s: f64,
}

impl Estimator {
    /// An estimator for the launch file's rover, sensors and `[estimator]` settings.
    pub fn new(cfg: &LaunchConfig) -> Self {
        let e = &cfg.estimator;
        Self {
            threshold: if e.contact_threshold.is_finite() {
                e.contact_threshold.max(0.0)
            } else {
                0.02
            },
            tactile_floor: tactile_floor(cfg.sensors.tactile_noise),
            geometry: Geometry::new(&cfg.rover),
            encoder_cpr: cfg.sensors.encoder_cpr.max(1),
            attitude: AttitudeFilter::new(e.attitude_tau_s),
            speed: SpeedFilter::new(e.speed_tau_s),
            contact: [0.0; WHEELS],
            contact_vec: [[0.0; 2]; WHEELS],
            source: [ContactSource::Nominal; WHEELS],
            bogie: [0.0; 2],
            fork: 0.0,
            prev_links: None,
            wheel_speeds: [None; WHEELS],
            consensus: None,
            gate_misses: 0,
            readiness: Readiness::new(
                e.settle_samples,
                ImuNoise {
                    accel_sigma: finite_or(cfg.sensors.accel_noise, 0.0).max(0.0),
                    accel_lsb: finite_or(cfg.sensors.accel_lsb, 0.0).max(0.0),
                },
            ),
            ready_warn_s: finite_or(e.ready_warn_s, 1.0).max(0.0),
        }
    }

    /// Each wheel's odometry speed of the last update (m/s; `None`: not used that tick).
    pub fn wheel_speeds(&self) -> [Option<f64>; WHEELS] {
        self.wheel_speeds
    }

    /// The last odometry vote (`None`: no usable wheel).
    pub fn consensus(&self) -> Option<Consensus> {
        self.consensus
    }

    /// Estimates the state for one sensor sample and writes every field of `out`. The header is
    /// the sensor sample's (tick, origin); the wrapper then sets its own `stamp_ns` and
    /// `incarnation`. `out.valid` holds the [`sensor_valid`] bits of the inputs that were good
    /// (bit set and values finite).
    pub fn update(&mut self, s: &Sensors, out: &mut State) {
        let dt = sample_dt(s.dt_s);
        let valid = valid_channels(s);
        let (bogie_rate, fork_rate) = self.update_links(s, valid, dt);
        let loaded = self.update_contacts(s, valid, dt);
        let (accel, gyro) = self.update_attitude(s, valid, dt);
        let motion = Motion {
            gyro: gyro.unwrap_or([0.0; 3]),
            bogie: self.bogie,
            bogie_rate,
            fork: self.fork,
            fork_rate,
        };
        self.update_wheel_speeds(s, valid, &loaded, &motion);
        let quantum = if dt > 0.0 {
            self.geometry.radius * TAU / f64::from(self.encoder_cpr) / dt
        } else {
            0.0
        };
        // Forward acceleration = f_x + g_B,x = f_x − g·sin(pitch).
        let forward_accel = accel.map(|f| f[0] - GRAVITY * self.attitude.pitch().sin());
        let gated = self.vote(forward_accel, dt, quantum);
        let speed = self
            .speed
            .update(self.consensus.map(|c| c.speed), forward_accel, dt);
        let sample = Sample {
            tick: s.header.tick,
            incarnation: s.header.incarnation,
            accel,
            gyro,
            odometry: self.consensus.map(|c| c.speed),
            quantum,
            dt,
        };
        let speed = self.update_readiness(&sample, speed);
        self.write_state(s, valid, speed, gated, out);
    }

    /// Whether the estimate may be acted on ([`crate::readiness`]).
    pub fn status(&self) -> EstimateStatus {
        self.readiness.status()
    }

    /// Link angles, held when invalid, and their rates (`[bogie; 2]`, fork; rad/s) from the
    /// differences of consecutive good readings.
    fn update_links(&mut self, s: &Sensors, valid: u32, dt: f64) -> ([f64; 2], f64) {
        let bogie_ok = valid & sensor_valid::BOGIE != 0;
        let fork_ok = valid & sensor_valid::FORK != 0;
        if bogie_ok {
            self.bogie = s.bogie_rad;
        }
        if fork_ok {
            self.fork = s.fork_rad;
        }
        let rate = |now: f64, prev: f64, ok: bool| {
            if ok && dt > 0.0 {
                ((now - prev) / dt).clamp(-LINK_RATE_LIMIT, LINK_RATE_LIMIT)
            } else {
                0.0
            }
        };
        let rates = match self.prev_links {
            Some((pb, pf, pbok, pfok)) => (
                [
                    rate(self.bogie[0], pb[0], bogie_ok && pbok),
                    rate(self.bogie[1], pb[1], bogie_ok && pbok),
                ],
                rate(self.fork, pf, fork_ok && pfok),
            ),
            None => ([0.0; 2], 0.0),
        };
        self.prev_links = Some((self.bogie, self.fork, bogie_ok, fork_ok));
        rates
    }

    /// Contact angles: circular mean in the carrier frame, plus the carrier angle (the link
    /// angles of this sample). Returns whether each wheel is loaded (`None`: tactile array
    /// invalid).
    fn update_contacts(&mut self, s: &Sensors, valid: u32, dt: f64) -> [Option<bool>; WHEELS] {
        let mut loaded = [None::<bool>; WHEELS];
        for w in Wheel::ALL {
            let i = w.index();
            let tactile_ok = valid & sensor_valid::tactile(i) != 0;
            let carrier = Carrier::of(w).angle(self.bogie, self.fork);
            let decay = if dt > 0.0 {
                (-dt / CONTACT_TAU_S).exp()
            } else {
                1.0
            };
            let history = self.contact_vec[i].map(|x| x * decay);
            self.contact_vec[i] = history;
            let angle = if tactile_ok {
                let (is_loaded, now) = self.tactile_contact(&s.tactile[i]);
                loaded[i] = Some(is_loaded);
                // Added to the recent history: a lightly loaded wheel's noisy reading moves the
                // angle little.
                now.and_then(|v| {
                    let sum = [history[0] + v[0], history[1] + v[1]];
                    self.contact_vec[i] = sum;
                    (sum[0].hypot(sum[1]) > 0.0).then(|| sum[0].atan2(sum[1]))
                })
            } else {
                None
            };
            match angle {
                Some(a) => {
                    self.contact[i] = wrap_pi(carrier + a);
                    self.source[i] = ContactSource::Tactile;
                }
                None if self.source[i] != ContactSource::Nominal => {
                    self.source[i] = ContactSource::Held;
                }
                None => {}
            }
        }
        loaded
    }

    /// One wheel's valid tactile readings: whether it is loaded, and if so the load-weighted
    /// direction of its contact in the carrier frame (`[Σ w sin θ, Σ w cos θ]`).
    fn tactile_contact(&self, readings: &[f32; TACTILE_SENSORS]) -> (bool, Option<[f64; 2]>) {
        // Loaded: the readings' sum, less the sensor noise floor of each, reaches the threshold
        // (sixteen sensors' noise alone can sum to more than a light load).
        let floor = self.tactile_floor;
        let is_loaded = tactile_load(&readings.map(|r| (r - floor).max(0.0))) >= self.threshold
            && tactile_load(readings) > 0.0;
        // The load-weighted direction of the readings above the noise floor, near the contact
        // (all readings if nothing stands above the floor).
        let now = is_loaded
            .then(|| {
                robust_contact_vector(readings, self.tactile_floor, CONTACT_WINDOW).or_else(|| {
                    contact_angle(readings, self.threshold)
                        .map(|a| a.sin_cos())
                        .map(|(sa, ca)| {
                            let l = tactile_load(readings);
                            [l * sa, l * ca]
                        })
                })
            })
            .flatten();
        (is_loaded, now)
    }

    /// Roll and pitch from the valid IMU channels, which it returns (accelerometer, gyro).
    fn update_attitude(
        &mut self,
        s: &Sensors,
        valid: u32,
        dt: f64,
    ) -> (Option<[f64; 3]>, Option<[f64; 3]>) {
        let accel = (valid & sensor_valid::ACCEL != 0).then_some(s.accel_mps2);
        let gyro = (valid & sensor_valid::GYRO != 0).then_some(s.gyro_rad_s);
        self.attitude.update(accel, gyro, self.speed.speed(), dt);
        (accel, gyro)
    }

    /// Each wheel's odometry speed: valid encoders of wheels on the ground (an unloaded wheel
    /// counts as in the air only while enough others are loaded).
    fn update_wheel_speeds(
        &mut self,
        s: &Sensors,
        valid: u32,
        loaded: &[Option<bool>; WHEELS],
        motion: &Motion,
    ) {
        let n_loaded = loaded.iter().filter(|l| **l == Some(true)).count();
        for w in Wheel::ALL {
            let i = w.index();
            let airborne = n_loaded >= MIN_LOADED_FOR_AIRBORNE && loaded[i] == Some(false);
            self.wheel_speeds[i] = (valid & sensor_valid::encoder(i) != 0 && !airborne)
                .then(|| {
                    self.geometry
                        .body_speed(w, s.wheel_rate_rad_s[i], self.contact[i], motion)
                })
                .filter(|v| v.is_finite());
        }
    }

    /// The odometry vote: the wheel speeds gated around the filter's prediction, then voted
    /// on. Returns the wheels the gate set aside (bits).
    fn vote(&mut self, forward_accel: Option<f64>, dt: f64, quantum: f64) -> u32 {
        let candidates = self.wheel_speeds.iter().filter(|v| v.is_some()).count();
        // The gate trusts the filter's prediction: only once the estimate is valid.
        let trusted = self.readiness.status() == EstimateStatus::Valid;
        let (voters, gated) = match self.speed.predict(forward_accel, dt) {
            Some(p) if trusted && self.gate_misses < REACQUIRE_TICKS => {
                gate(&self.wheel_speeds, p, GATE_ABS_MPS, GATE_REL)
            }
            _ => (self.wheel_speeds, 0),
        };
        let passed = voters.iter().filter(|v| v.is_some()).count();
        self.gate_misses = if candidates > 0 && passed == 0 {
            self.gate_misses.saturating_add(1)
        } else {
            0
        };
        self.consensus =
            odometry_consensus(&voters, (1.5 * quantum).max(MIN_REJECT_TOL_MPS), quantum).map(
                |c| Consensus {
                    rejected: c.rejected | gated,
                    ..c
                },
            );
        gated
    }

    /// Readiness; when the estimate becomes valid, the filters are started again from the
    /// steady window where they disagree with it. Returns the speed to output (`speed`, the
    /// filter's, unless started again).
    fn update_readiness(&mut self, sample: &Sample, speed: f64) -> f64 {
        let Some(start) = self.readiness.update(sample) else {
            return speed;
        };
        // The steady window corrects filters that started from a disturbed sample (one read
        // while the brake decelerated the rover); filters that already agree with it run on
        // undisturbed.
        let (dr, dp) = (
            wrap_pi(start.roll - self.attitude.roll()),
            start.pitch - self.attitude.pitch(),
        );
        if !self.attitude.initialised() || dr.abs().max(dp.abs()) > RESTART_ATTITUDE_RAD {
            self.attitude.reset(start.roll, start.pitch);
        }
        // A non-finite speed starts again too.
        let agrees = (speed - start.speed).abs() <= RESTART_SPEED_MPS;
        if agrees {
            speed
        } else {
            self.speed.reset(start.speed);
            self.speed.speed()
        }
    }

    /// Writes every field of `out`.
    fn write_state(&self, s: &Sensors, valid: u32, speed: f64, gated: u32, out: &mut State) {
        out.header = Header {
            tick: s.header.tick,
            stamp_ns: s.header.stamp_ns,
            origin_ns: s.header.origin_ns,
            incarnation: s.header.incarnation,
        };
        out.contact_angle_rad = self.contact;
        out.contact_source = self.source;
        out.bogie_rad = self.bogie;
        out.fork_rad = self.fork;
        out.roll_rad = self.attitude.roll();
        out.pitch_rad = self.attitude.pitch();
        out.speed_mps = speed;
        out.valid = valid;
        out.rejected_wheels = self.consensus.map_or(gated, |c| c.rejected).count_ones();
        out.status = self.readiness.status();
        let verdict = self.readiness.verdict();
        out.not_ready = verdict.criterion;
        out.not_ready_value = if verdict.value.is_finite() {
            verdict.value
        } else {
            f64::MAX
        };
        out.not_ready_s = self.readiness.not_ready_s();
        out.ready_warning = u32::from(out.not_ready_s > self.ready_warn_s);
        out.reserved = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::Rng;
    use std::f64::consts::PI;

    const DT: f64 = 0.01;

    /// Feeds `s` as the sample of the tick after the last output's, as the sensor process does.
    fn feed(est: &mut Estimator, s: &Sensors, st: &mut State) {
        let mut s = *s;
        s.header.tick = st.header.tick + 1;
        est.update(&s, st);
    }

    /// A level, resting, all-valid sample.
    fn resting_sensors() -> Sensors {
        Sensors {
            header: Header::default(),
            wheel_angle_rad: [0.0; WHEELS],
            wheel_rate_rad_s: [0.0; WHEELS],
            bogie_rad: [0.0; 2],
            fork_rad: 0.0,
            accel_mps2: [0.0, 0.0, GRAVITY],
            gyro_rad_s: [0.0; 3],
            tactile: [[0.0; TACTILE_SENSORS]; WHEELS],
            dt_s: DT,
            valid: sensor_valid::ALL,
            missed_periods: 0,
            amplifier_override: 0,
            reserved: 0,
        }
    }

    /// Flat ground at `v`, each wheel loaded on sensor 0 (straight down in its carrier).
    fn driving(v: f64, r: f64) -> Sensors {
        let mut s = resting_sensors();
        s.wheel_rate_rad_s = [v / r; WHEELS];
        for t in &mut s.tactile {
            t[0] = 0.3;
            t[1] = 0.05;
            t[15] = 0.05;
        }
        s
    }

    fn all_finite(st: &State) -> bool {
        st.contact_angle_rad
            .iter()
            .chain(&st.bogie_rad)
            .chain([&st.fork_rad, &st.roll_rad, &st.pitch_rad, &st.speed_mps])
            .all(|x| x.is_finite())
    }

    #[test]
    fn contact_angles_are_relative_to_the_body_and_held_when_unloaded() {
        let cfg = LaunchConfig::default();
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        let mut s = resting_sensors();
        feed(&mut est, &s, &mut st);
        assert_eq!(st.contact_source, [ContactSource::Nominal; WHEELS]);
        assert_eq!(st.contact_angle_rad, [0.0; WHEELS]);

        // Each wheel loaded on sensor 2 (45° forward in its carrier); bogies and fork tilted.
        s.bogie_rad = [0.2, -0.1];
        s.fork_rad = -0.3;
        for t in &mut s.tactile {
            t[2] = 0.4;
        }
        feed(&mut est, &s, &mut st);
        let q = PI / 4.0;
        let expect = |w: Wheel| match Carrier::of(w) {
            Carrier::Body => q,
            Carrier::Fork => q - 0.3,
            Carrier::Bogie(0) => q + 0.2,
            Carrier::Bogie(_) => q - 0.1,
        };
        for w in Wheel::ALL {
            assert_eq!(st.contact_source[w.index()], ContactSource::Tactile);
            assert!(
                (st.contact_angle_rad[w.index()] - expect(w)).abs() < 1e-12,
                "{w:?}"
            );
        }

        // The left-rear wheel lifts off: its angle is held, even as its bogie turns.
        s.tactile[Wheel::LeftRear.index()] = [0.001; TACTILE_SENSORS];
        s.bogie_rad = [0.35, -0.1];
        feed(&mut est, &s, &mut st);
        let lr = Wheel::LeftRear.index();
        assert_eq!(st.contact_source[lr], ContactSource::Held);
        assert!((st.contact_angle_rad[lr] - expect(Wheel::LeftRear)).abs() < 1e-12);
        assert!(
            (st.contact_angle_rad[Wheel::LeftFront.index()] - (q + 0.35)).abs() < 1e-12,
            "the loaded wheel on the same bogie follows it"
        );
        // An invalid tactile array is held the same way.
        s.valid &= !sensor_valid::tactile(Wheel::Rear.index());
        s.tactile[Wheel::Rear.index()][8] = 1.0;
        feed(&mut est, &s, &mut st);
        assert_eq!(st.contact_source[Wheel::Rear.index()], ContactSource::Held);
        assert!((st.contact_angle_rad[Wheel::Rear.index()] - q).abs() < 1e-12);
        assert_eq!(st.valid & sensor_valid::tactile(Wheel::Rear.index()), 0);
    }

    #[test]
    fn tactile_noise_barely_moves_the_contact_angle() {
        let cfg = LaunchConfig::default();
        let sigma = cfg.sensors.tactile_noise as f32;
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        let mut rng = Rng::new(21);
        // A bogie wheel on a slope: load on sensors 15, 0 and 1 in the ratio 1 : 3 : 2.
        let clean = {
            let mut t = [0.0f32; TACTILE_SENSORS];
            t[15] = 0.05;
            t[0] = 0.15;
            t[1] = 0.10;
            t
        };
        let truth = contact_angle(&clean, 0.0).unwrap();
        let mut sq = 0.0;
        for _ in 0..500 {
            let mut s = resting_sensors();
            let mut t = clean;
            for r in &mut t {
                // The device clips at zero, as the 12-bit counts do.
                *r = (*r + sigma * rng.normal() as f32).max(0.0);
            }
            s.tactile[Wheel::LeftRear.index()] = t;
            feed(&mut est, &s, &mut st);
            sq += (st.contact_angle_rad[Wheel::LeftRear.index()] - truth).powi(2);
        }
        let rms = (sq / 500.0).sqrt().to_degrees();
        assert!(rms < 0.5, "rms {rms} deg");
    }

    #[test]
    fn sensor_noise_alone_is_no_contact() {
        let cfg = LaunchConfig::default();
        let sigma = cfg.sensors.tactile_noise as f32;
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        let mut s = resting_sensors();
        s.tactile[Wheel::Front.index()][0] = 0.3;
        feed(&mut est, &s, &mut st);
        let mut rng = Rng::new(4);
        for _ in 0..1000 {
            // The front wheel in the air: every sensor reads clipped noise, whose sum is often
            // above the threshold.
            for r in &mut s.tactile[Wheel::Front.index()] {
                *r = (sigma * rng.normal() as f32).max(0.0);
            }
            feed(&mut est, &s, &mut st);
            assert_eq!(st.contact_source[Wheel::Front.index()], ContactSource::Held);
            assert_eq!(st.contact_angle_rad[Wheel::Front.index()], 0.0);
        }
    }

    #[test]
    fn a_loaded_wheel_follows_a_new_contact_within_a_few_ticks() {
        let cfg = LaunchConfig::default();
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        let mut s = resting_sensors();
        let rear = Wheel::Rear.index();
        s.tactile[rear][0] = 0.4;
        for _ in 0..10 {
            feed(&mut est, &s, &mut st);
        }
        // The wheel meets a step: its load moves to 45° forward.
        s.tactile[rear] = [0.0; TACTILE_SENSORS];
        s.tactile[rear][2] = 0.4;
        let mut prev = 0.0;
        for k in 1..=5 {
            feed(&mut est, &s, &mut st);
            let a = st.contact_angle_rad[rear].to_degrees();
            assert!(a > prev && a <= 45.0 + 1e-9, "tick {k}: {a}");
            if k == 1 {
                assert!(a > 25.0, "more than half the way in one tick: {a}");
            }
            prev = a;
        }
        assert!((prev - 45.0).abs() < 1.0, "{prev}");
    }

    #[test]
    fn wheels_landing_while_spinning_do_not_drag_the_speed() {
        let cfg = LaunchConfig::default();
        let r = cfg.rover.wheel_radius();
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        let mut s = driving(0.1, r);
        for _ in 0..50 {
            feed(&mut est, &s, &mut st);
        }
        // Only the front, rear and the two front bogie wheels touch, and those two have just
        // landed spinning at 6 m/s: two against two, the vote alone would split.
        for w in [Wheel::LeftRear, Wheel::RightRear] {
            s.tactile[w.index()] = [0.0; TACTILE_SENSORS];
        }
        for w in [Wheel::LeftFront, Wheel::RightFront] {
            s.wheel_rate_rad_s[w.index()] = 6.0 / r;
        }
        for _ in 0..10 {
            feed(&mut est, &s, &mut st);
            assert!((st.speed_mps - 0.1).abs() < 0.01, "{}", st.speed_mps);
            assert_eq!(st.rejected_wheels, 2);
        }
    }

    #[test]
    fn an_estimator_started_while_the_rover_brakes_is_valid_only_with_the_true_attitude() {
        // Its first samples are read while the brake decelerates the level rover at 2 m/s²:
        // their specific force tilts by 11.5°, and the wheels slow down.
        let cfg = LaunchConfig::default();
        let r = cfg.rover.wheel_radius();
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        let mut v: f64 = 0.3;
        while v > 0.0 {
            let mut s = driving(v, r);
            s.accel_mps2 = [-2.0, 0.0, GRAVITY];
            feed(&mut est, &s, &mut st);
            assert_eq!(st.status, EstimateStatus::Initialising, "while braking");
            v -= 0.02;
        }
        // Stopped: valid after the settle samples, level, at rest.
        let rest = driving(0.0, r);
        let mut k = 0;
        while st.status != EstimateStatus::Valid {
            feed(&mut est, &rest, &mut st);
            k += 1;
            assert!(k <= 12, "not valid after {k} steady samples");
        }
        assert!(
            st.pitch_rad.abs() < 0.2f64.to_radians(),
            "pitch {}°",
            st.pitch_rad.to_degrees()
        );
        assert!(st.speed_mps.abs() < 0.01, "speed {}", st.speed_mps);
    }

    #[test]
    fn a_wrong_estimate_reacquires_the_odometry() {
        let cfg = LaunchConfig::default();
        let r = cfg.rover.wheel_radius();
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        feed(&mut est, &driving(0.1, r), &mut st);
        // All wheels agree on a sudden 0.6 m/s (beyond the gate): after a short dead-reckoning
        // spell the gate opens and the estimate follows them.
        let s = driving(0.6, r);
        for _ in 0..100 {
            feed(&mut est, &s, &mut st);
        }
        assert!((st.speed_mps - 0.6).abs() < 0.01, "{}", st.speed_mps);
    }

    #[test]
    fn speed_ignores_one_and_two_slipping_wheels() {
        let cfg = LaunchConfig::default();
        let r = cfg.rover.wheel_radius();
        for slipping in [
            vec![],
            vec![Wheel::LeftFront],
            vec![Wheel::Front, Wheel::RightRear],
            vec![Wheel::LeftRear, Wheel::RightFront],
        ] {
            let mut est = Estimator::new(&cfg);
            let mut st = State::default();
            let mut s = driving(0.1, r);
            for w in &slipping {
                s.wheel_rate_rad_s[w.index()] = 0.35 / r; // spinning
            }
            for _ in 0..100 {
                feed(&mut est, &s, &mut st);
            }
            assert!(
                (st.speed_mps - 0.1).abs() < 1e-3,
                "{slipping:?}: {}",
                st.speed_mps
            );
            assert_eq!(st.rejected_wheels as usize, slipping.len(), "{slipping:?}");
        }
    }

    #[test]
    fn noisy_quantised_odometry_with_a_spinning_wheel() {
        let cfg = LaunchConfig::default();
        let r = cfg.rover.wheel_radius();
        let q = TAU / f64::from(cfg.sensors.encoder_cpr); // rad per count
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        let mut rng = Rng::new(5);
        let mut angle = [0.0f64; WHEELS];
        let mut counts = [0i64; WHEELS];
        let mut sq = 0.0;
        for k in 0..500 {
            let mut s = driving(0.1, r);
            for w in Wheel::ALL {
                let i = w.index();
                let ground = if w == Wheel::RightRear && k > 100 {
                    0.25
                } else {
                    0.1
                };
                angle[i] += ground / r * DT;
                let c = (angle[i] / q).floor() as i64;
                s.wheel_rate_rad_s[i] = (c - counts[i]) as f64 * q / DT;
                counts[i] = c;
            }
            for a in &mut s.accel_mps2 {
                *a += 0.02 * rng.normal();
            }
            for g in &mut s.gyro_rad_s {
                *g += 0.002 + 0.002 * rng.normal();
            }
            feed(&mut est, &s, &mut st);
            if k > 50 {
                sq += (st.speed_mps - 0.1).powi(2);
            }
        }
        let rms = (sq / 449.0).sqrt();
        assert!(rms < 0.005, "rms {rms}");
        assert!(st.rejected_wheels >= 1);
    }

    #[test]
    fn airborne_wheels_do_not_vote() {
        let cfg = LaunchConfig::default();
        let r = cfg.rover.wheel_radius();
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        let mut s = driving(0.1, r);
        // Three wheels in the air spin freely: a majority of bad odometry, but the tactile
        // arrays say they touch nothing.
        for w in [Wheel::Front, Wheel::LeftFront, Wheel::RightFront] {
            s.tactile[w.index()] = [0.0; TACTILE_SENSORS];
            s.wheel_rate_rad_s[w.index()] = 1.0 / r;
        }
        for _ in 0..100 {
            feed(&mut est, &s, &mut st);
        }
        assert!((st.speed_mps - 0.1).abs() < 1e-3, "{}", st.speed_mps);
        assert_eq!(est.wheel_speeds()[Wheel::Front.index()], None);
        // All arrays silent (no tactile hardware): every wheel votes.
        s.tactile = [[0.0; TACTILE_SENSORS]; WHEELS];
        s.wheel_rate_rad_s = [0.1 / r; WHEELS];
        feed(&mut est, &s, &mut st);
        assert!(est.wheel_speeds().iter().all(|v| v.is_some()));
    }

    #[test]
    fn attitude_from_the_imu_through_update() {
        let cfg = LaunchConfig::default();
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        let (roll, pitch) = (-0.1f64, 0.15f64);
        let mut s = resting_sensors();
        s.accel_mps2 = [
            GRAVITY * pitch.sin(),
            GRAVITY * roll.sin() * pitch.cos(),
            GRAVITY * roll.cos() * pitch.cos(),
        ];
        let mut rng = Rng::new(11);
        for _ in 0..500 {
            let mut n = s;
            for a in &mut n.accel_mps2 {
                *a += 0.02 * rng.normal();
            }
            feed(&mut est, &n, &mut st);
        }
        assert!((st.roll_rad - roll).abs() < 0.2f64.to_radians());
        assert!((st.pitch_rad - pitch).abs() < 0.2f64.to_radians());
        // At rest on a slope the speed stays zero: the gravity component is removed.
        assert!(st.speed_mps.abs() < 2e-3, "{}", st.speed_mps);
    }

    #[test]
    fn nan_in_any_input_never_reaches_the_state() {
        let cfg = LaunchConfig::default();
        let r = cfg.rover.wheel_radius();
        let mut est = Estimator::new(&cfg);
        let mut st = State::default();
        let good = driving(0.1, r);
        for _ in 0..20 {
            feed(&mut est, &good, &mut st);
        }
        let bad_values = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300];
        for (case, bad) in bad_values.iter().cycle().take(40).enumerate() {
            let mut s = good;
            match case % 10 {
                0 => s.wheel_rate_rad_s[case % WHEELS] = *bad,
                1 => s.bogie_rad[case % 2] = *bad,
                2 => s.fork_rad = *bad,
                3 => s.accel_mps2[case % 3] = *bad,
                4 => s.gyro_rad_s[case % 3] = *bad,
                5 => s.tactile[case % WHEELS][case % TACTILE_SENSORS] = *bad as f32,
                6 => s.dt_s = *bad,
                7 => s.wheel_rate_rad_s = [*bad; WHEELS],
                8 => {
                    s.accel_mps2 = [*bad; 3];
                    s.gyro_rad_s = [*bad; 3];
                }
                _ => {
                    s.tactile = [[*bad as f32; TACTILE_SENSORS]; WHEELS];
                    s.bogie_rad = [*bad; 2];
                }
            }
            feed(&mut est, &s, &mut st);
            assert!(all_finite(&st), "case {case}: {st:?}");
            feed(&mut est, &good, &mut st);
            assert!(all_finite(&st), "case {case} recovery");
        }
        assert!((st.speed_mps - 0.1).abs() < 0.05, "{}", st.speed_mps);
    }
}
