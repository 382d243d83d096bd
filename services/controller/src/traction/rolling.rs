//! Each wheel's rolling rate as an affine function of the body speed, from the rover's rolling
//! kinematics: what the encoder of a wheel that neither spins nor skids reads at a given speed.

use optimiser::{RoverModel, RoverState};
use shm_types::WHEELS;

/// A wheel's rate changes by less than this per m/s of body speed (rad/s per m/s): its rate
/// says nothing about the body speed.
const MIN_GAIN: f64 = 1.0;

/// `ω_i(v) = offset_i + per_mps_i · v`: the rolling kinematics are linear in the body speed for
/// a given state and measured joint rates, so two solutions (at 0 and 1 m/s) give the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollingMap {
    /// Rate of each wheel at zero body speed (rad/s): the joints' and the body's rotation.
    pub offset_rad_s: [f64; WHEELS],
    /// Change of each wheel's rate per m/s of body speed (rad/s per m/s).
    pub per_mps: [f64; WHEELS],
}

impl RollingMap {
    /// The map of a rigid rover on flat ground with wheels of radius `radius` (m): `ω = v/R`.
    pub fn flat(radius: f64) -> Self {
        Self {
            offset_rad_s: [0.0; WHEELS],
            per_mps: [1.0 / radius.max(1e-3); WHEELS],
        }
    }

    /// The map from the rolling kinematics of `model` in `state` (`touching`: bit i, wheel i
    /// on the ground; `joint_rates` the measured bogie and fork rates, weighted by
    /// `weight_m`). `None` when the kinematics have no answer.
    pub fn from_model(
        model: &RoverModel,
        state: &RoverState,
        touching: u32,
        joint_rates: [f64; 3],
        weight_m: f64,
    ) -> Option<Self> {
        let at = |v| {
            model
                .rolling(state, v, touching, joint_rates, weight_m)
                .ok()
        };
        let (zero, one) = (at(0.0)?, at(1.0)?);
        let map = Self {
            offset_rad_s: zero.wheel_rates,
            per_mps: std::array::from_fn(|i| one.wheel_rates[i] - zero.wheel_rates[i]),
        };
        map.offset_rad_s
            .iter()
            .chain(&map.per_mps)
            .all(|x| x.is_finite())
            .then_some(map)
    }

    /// The rate of wheel `i` rolling at body speed `v` (rad/s).
    pub fn rate(&self, i: usize, v: f64) -> f64 {
        self.offset_rad_s[i] + self.per_mps[i] * v
    }

    /// The rates of every wheel rolling at body speed `v` (rad/s).
    pub fn rates(&self, v: f64) -> [f64; WHEELS] {
        std::array::from_fn(|i| self.rate(i, v))
    }

    /// The body speed at which wheel `i`, turning at `omega` (rad/s), would roll (m/s); `None`
    /// when its rate hardly depends on the speed.
    pub fn body_speed(&self, i: usize, omega: f64) -> Option<f64> {
        let g = self.per_mps[i];
        (g.abs() >= MIN_GAIN && omega.is_finite()).then(|| (omega - self.offset_rad_s[i]) / g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_ground_maps_speed_to_rate_by_the_radius_and_back() {
        let m = RollingMap::flat(0.075);
        assert!((m.rate(2, 0.1) - 0.1 / 0.075).abs() < 1e-12);
        assert!((m.body_speed(2, 0.1 / 0.075).unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(m.body_speed(0, f64::NAN), None);
    }

    #[test]
    fn the_model_map_is_the_kinematics_at_any_speed() {
        let cfg = rover_config::LaunchConfig::default();
        let model = RoverModel::new(&cfg.rover, &cfg.model);
        let mut s = RoverState {
            pitch: 0.2,
            ..RoverState::default()
        };
        s.contact_angle[0] = 0.4;
        let map = RollingMap::from_model(&model, &s, 0b11_1111, [0.05, -0.02, 0.1], 0.005)
            .expect("a solvable state");
        let k = model
            .rolling(&s, 0.13, 0b11_1111, [0.05, -0.02, 0.1], 0.005)
            .unwrap();
        for i in 0..WHEELS {
            assert!(
                (map.rate(i, 0.13) - k.wheel_rates[i]).abs() < 1e-9,
                "wheel {i}: {} vs {}",
                map.rate(i, 0.13),
                k.wheel_rates[i]
            );
        }
    }
}
