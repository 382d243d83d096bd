//! The rover's devices as the sensor process reads them: wheel encoders, link angle sensors, the
//! IMU and the tactile arrays, in raw counts with seeded noise.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::glamx::DVec3;
use rover_config::LaunchConfig;
use shm_types::{HwSensors, SimTruth, TACTILE_SENSORS, WHEELS};

use super::Simulator;
use super::world::GRAVITY;
use crate::rover::Link;

/// The one noise stream of a run (ChaCha8 seeded by `stack.seed`) and the gyro's constant bias,
/// its first draws: uniform within ±`sensors.gyro_bias` on each axis.
pub(super) fn noise_source(cfg: &LaunchConfig) -> (ChaCha8Rng, DVec3) {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.stack.seed);
    let b = cfg.sensors.gyro_bias;
    let gyro_bias = DVec3::new(
        rng.random_range(-1.0..=1.0) * b,
        rng.random_range(-1.0..=1.0) * b,
        rng.random_range(-1.0..=1.0) * b,
    );
    (rng, gyro_bias)
}

impl Simulator {
    /// Fills the raw sensor readings and the ground truth of the current tick (the state after
    /// the last step; per-tick quantities over the last control period). Only `header.tick` of
    /// the headers is set.
    pub fn sense(&mut self, hw: &mut HwSensors, truth: &mut SimTruth) {
        self.fill_truth(truth);
        self.fill_sensors(hw);
    }

    fn gauss(&mut self) -> f64 {
        let u1: f64 = self.rng.random_range(f64::MIN_POSITIVE..1.0);
        let u2: f64 = self.rng.random_range(0.0..std::f64::consts::TAU);
        (-2.0 * u1.ln()).sqrt() * u2.cos()
    }

    /// Raw device readings of the current tick (seeded noise).
    ///
    /// - Encoders: floor(θ·cpr/2π), θ the wheel's angle relative to its carrier, cumulative
    ///   from tick 0.
    /// - Link angle sensors (bogies, fork): round(a·2^bits/2π) mod 2^bits (0 ↦ 0, negative
    ///   wraps).
    /// - IMU at the body reference point, in counts of its LSB: the specific force (mean
    ///   acceleration over the period minus gravity, body frame) and the mean body rate over
    ///   the period plus the constant bias, each with white noise.
    /// - Tactile arrays: 16 sensors per wheel at 2πj/16 from straight down in the carrier frame
    ///   (fork, bogie, or body for the rear wheel), positive towards the front, so γ_body =
    ///   γ_carrier + β for a bogie wheel (φ for the front wheel, 0 for the rear wheel). Count =
    ///   round(clamp(load/`tactile_full_scale_n` + noise, 0, 1)·(2^`tactile_bits` − 1)), the
    ///   load being the sensor's share of the normal force over the period
    ///   ([`crate::contact::spread`]).
    pub fn fill_sensors(&mut self, hw: &mut HwSensors) {
        let n = self.p.sensors.clone();
        hw.header.tick = self.tick;
        let tau = std::f64::consts::TAU;
        for i in 0..WHEELS {
            hw.encoder_counts[i] =
                (self.wheels[i].angle / tau * n.encoder_cpr as f64).floor() as i64;
        }
        let full = 1i64 << n.angle_bits;
        let angle_count = |a: f64| ((a / tau * full as f64).round() as i64).rem_euclid(full) as u32;
        hw.bogie_counts = [
            angle_count(self.link_angle(Link::LeftBogie)),
            angle_count(self.link_angle(Link::RightBogie)),
        ];
        hw.fork_counts = angle_count(self.link_angle(Link::Fork));
        hw.amplifier_override = u32::from(self.actuation == shm_types::Actuation::Watchdog);

        let qb = self.rot(self.h.links[Link::Body as usize]);
        let tlen = self.last.duration(self.p.dt);
        let acc = if self.last.steps > 0 {
            (self.reference_velocity() - self.last.vel_start) / tlen
        } else {
            DVec3::ZERO
        };
        let specific = qb.inverse() * (acc + DVec3::Z * GRAVITY);
        let rate = if self.last.steps > 0 {
            self.last.gyro / tlen
        } else {
            qb.inverse() * self.angvel(self.h.links[Link::Body as usize])
        } + self.gyro_bias;
        let count = |x: f64| x.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
        for k in 0..3 {
            let a = specific[k] + n.accel_noise * self.gauss();
            hw.accel_counts[k] = count(a / n.accel_lsb);
        }
        for k in 0..3 {
            let g = rate[k] + n.gyro_noise * self.gauss();
            hw.gyro_counts[k] = count(g / n.gyro_lsb);
        }
        let top = ((1u32 << n.tactile_bits) - 1) as f64;
        for i in 0..WHEELS {
            for j in 0..TACTILE_SENSORS {
                let load = self.last.sectors[i][j] / tlen;
                let v = (load / n.tactile_full_scale_n + n.tactile_noise * self.gauss())
                    .clamp(0.0, 1.0);
                hw.tactile_counts[i][j] = (v * top).round() as u16;
            }
        }
    }
}
