//! The feasibility slow-down: the speed set-point drops while the optimiser's torques need more
//! friction than µ̂ says the ground has, and recovers once they need less.
//!
//! Where the required µ exceeds the available one no torque distribution climbs without slip;
//! pushing on only digs the wheels in, and a slower approach lets the velocity loop's
//! correction (rolling resistance and acceleration on top of Mo) shrink, and a slow approach
//! needs less torque beyond Mo to accelerate the rover over an edge. The demand is taken per
//! wheel: the optimiser's `|T_i|/N_i` (whose largest is `Torques::mu`) against that wheel's µ̂,
//! over the wheels on the ground that carry at least [`MIN_LOAD_OF_MEAN`] of the mean load (a
//! nearly unloaded wheel's ratio is the model's error more than a demand).

use shm_types::{Torques, WHEELS};

/// Rate at which the scale drops while the demand is infeasible (1/s).
pub const DROP_PER_S: f64 = 0.5;

/// Rate at which the scale recovers while the demand is feasible (1/s).
pub const RECOVER_PER_S: f64 = 0.25;

/// Demand ratio above which the set-point drops: µ̂ is measured where slip sets in, with the
/// wheel's rolling resistance and inertia in its torque, so a demand within this margin of it
/// is not safely feasible.
pub const INFEASIBLE_RATIO: f64 = 0.9;

/// Demand ratio below which the set-point recovers (hysteresis against chatter).
pub const FEASIBLE_RATIO: f64 = 0.8;

/// Share of the mean predicted normal force below which a wheel's demand is not counted.
pub const MIN_LOAD_OF_MEAN: f64 = 0.25;

/// The largest required-to-available ratio `(|T_i|/N_i)/µ̂_i` over the wheels on the ground
/// (`touching` bits) that carry at least [`MIN_LOAD_OF_MEAN`] of the mean predicted load;
/// `None` when `torques` predicts no usable force.
pub fn demand_ratio(torques: &Torques, mu_hat: &[f64; WHEELS], touching: u32) -> Option<f64> {
    let n = &torques.normal_n;
    let mean = n.iter().filter(|x| x.is_finite()).sum::<f64>() / WHEELS as f64;
    let least = (MIN_LOAD_OF_MEAN * mean).max(f64::MIN_POSITIVE);
    (0..WHEELS)
        .filter(|&i| touching & (1 << i) != 0)
        .filter_map(|i| {
            let t = torques.traction_n[i];
            (t.is_finite() && n[i].is_finite() && n[i] >= least && mu_hat[i] > 0.0)
                .then(|| t.abs() / n[i] / mu_hat[i])
        })
        .reduce(f64::max)
}

/// The set-point scale of the slow-down: it drops while the demand ratio is above
/// [`INFEASIBLE_RATIO`] and recovers below [`FEASIBLE_RATIO`].
#[derive(Debug, Clone)]
pub struct Slowdown {
    scale: f64,
    min: f64,
}

impl Slowdown {
    /// Full speed, never below `min`.
    pub fn new(min: f64) -> Self {
        Self {
            scale: 1.0,
            min: min.clamp(0.0, 1.0),
        }
    }

    /// One step with this tick's demand ratio ([`demand_ratio`]; `None`: unknown, the scale
    /// stays) and `dt` (s). Returns the scale.
    pub fn update(&mut self, ratio: Option<f64>, dt: f64) -> f64 {
        match ratio {
            Some(r) if r > INFEASIBLE_RATIO => self.scale -= DROP_PER_S * dt,
            Some(r) if r < FEASIBLE_RATIO => self.scale += RECOVER_PER_S * dt,
            _ => {}
        }
        self.scale = self.scale.clamp(self.min, 1.0);
        self.scale
    }

    /// The current scale.
    pub fn scale(&self) -> f64 {
        self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_set_point_drops_while_infeasible_and_recovers_once_feasible() {
        let mut t = Torques {
            normal_n: [20.0; WHEELS],
            traction_n: [6.0; WHEELS],
            ..Torques::default()
        };
        t.traction_n[3] = 10.0;
        // Wheel 3 needs 0.5 where its µ̂ is 0.4: infeasible by 1.25.
        let mu = [0.6, 0.6, 0.6, 0.4, 0.6, 0.6];
        let r = demand_ratio(&t, &mu, 0b11_1111).unwrap();
        assert!((r - 1.25).abs() < 1e-12, "{r}");
        // Without wheel 3 on the ground: 0.3/0.6.
        let r3 = demand_ratio(&t, &mu, 0b11_0111).unwrap();
        assert!((r3 - 0.5).abs() < 1e-12);
        // A wheel with under a quarter of the mean load does not count.
        let mut light = t;
        light.normal_n[3] = 2.0;
        let r_light = demand_ratio(&light, &mu, 0b11_1111).unwrap();
        assert!((r_light - 0.5).abs() < 1e-12, "{r_light}");
        let mut s = Slowdown::new(0.3);
        for _ in 0..100 {
            s.update(Some(r), 0.01);
        }
        assert!((s.scale() - 0.5).abs() < 1e-9, "{}", s.scale());
        for _ in 0..200 {
            s.update(Some(r), 0.01);
        }
        assert_eq!(s.scale(), 0.3, "never below its minimum");
        // Between 0.8 and 0.9 it holds; below it recovers at 0.25/s up to full speed.
        s.update(Some(0.85), 1.0);
        assert_eq!(s.scale(), 0.3);
        for _ in 0..100 {
            s.update(Some(r3), 0.01);
        }
        assert!((s.scale() - 0.55).abs() < 1e-9, "{}", s.scale());
        for _ in 0..1000 {
            s.update(Some(r3), 0.01);
        }
        assert_eq!(s.scale(), 1.0);
        assert_eq!(demand_ratio(&Torques::default(), &mu, 0b11_1111), None);
    }
}
