//! Rolling kinematics of the rover: the wheel rates at which all six wheels roll without slip
//! while the body moves forward at a given speed (the actuation kinematics of Tarokh &
//! McDermott, for this rover's links). The kinematic speed baselines drive each wheel to these
//! rates instead of the one rate `Vd/R` for all.
//!
//! # Derivation
//! Body frame as in the crate docs (x forward, y left, z up). The body moves with velocity
//! `v = (Vd, ·, v_z)` and angular velocity `ω = (ω_x, ω_y, 0)` (right-handed; roll rate
//! `ω_x`, pitch rate `ṗ = −ω_y`, because nose up turns x towards +z), straight ahead (no yaw).
//! The passive joints move at `q̇ = (β̇_L, β̇_R, φ̇)` (bogies and fork, front wheel up
//! positive). A link at angle a carries its points by `rot_up(a, ·)`, a rotation of `−a` about
//! y, so a joint rate `q̇` moves a point r (relative to its pivot) at `(−r_z, 0, r_x)·q̇`. The
//! axle of wheel i then moves at
//!
//! `v_i = v + ω × p_i + Σ_j ∂p_i/∂q_j · q̇_j`.
//!
//! A wheel touching at contact angle γ_i has normal `n_i = (−sin γ, 0, cos γ)` and tangent
//! `t_i = (cos γ, 0, sin γ)`. Its spin about its axle (+y, forward rolling positive) is
//! `Ω_i`; the material point at the contact `c_i = p_i − R n_i` moves at
//! `v_i + Ω_i ŷ × (−R n_i) = v_i − R Ω_i t_i` in the wheel's plane, so rolling without slip
//! means
//!
//! - `n_i · v_i = 0` (the axle keeps its distance from the ground), and
//! - `Ω_i = t_i · v_i / R` (the rim's speed is the axle's speed along the ground).
//!
//! The six normal conditions are linear in the unknowns `x = (v_z, ω_x, ω_y, β̇_L, β̇_R, φ̇)`
//! with `Vd` on the right-hand side; the measured joint rates add three rows
//! `w·q̇_j = w·q̇_j^measured` (weight w in metres, `controller.kinematic_rate_weight_m`), and
//! a wheel that touches nothing drops its row. The weighted least-squares solution gives the
//! body motion and joint rates that keep every contact rolling and stay closest to what the
//! joint sensors see. A joint on its stop whose solved rate points into the stop is held (its
//! rate 0) and the rest solved again: the fork hanging on its lower stop cannot drop its wheel
//! further, so the body must pitch instead. The encoder measures the wheel's rotation relative to its carrier (the
//! body for the rear wheel, the fork for the front wheel, a bogie for the others), whose own
//! rate about +y is `ω_y − q̇_carrier`, so each wheel's set-point is
//!
//! `ω_i^rel = t_i · v_i / R − ω_y + q̇_carrier(i)`.
//!
//! On a uniform slope (all γ, β, φ = 0) every wheel gets `Vd/R`; with the body pitched by γ
//! against the ground (all γ equal) every wheel gets `Vd/(R cos γ)` and the body climbs at
//! `Vd tan γ` along its z.

use crate::geometry::{V3, add, sub};
use crate::model::{RoverModel, RoverState, StateField};
use nalgebra::{SMatrix, SVector};
use shm_types::WHEELS;

/// Unknowns of the least squares: `v_z`, `ω_x`, `ω_y`, `β̇_L`, `β̇_R`, `φ̇`.
const UNKNOWNS: usize = 6;

/// A joint within this of its stop is on it (rad, 1°): the physics' stop gives by 0.2° under
/// the rover's weight, a real stop by its rubber and the sensor's calibration.
const STOP_TOLERANCE_RAD: f64 = std::f64::consts::PI / 180.0;

/// Weight of a held joint's zero rate (m): far above the contacts' rows, so it holds.
const LOCK_WEIGHT_M: f64 = 100.0;

/// The carrier of each wheel, in wheel order: the joint whose rate turns it (index into
/// `(β̇_L, β̇_R, φ̇)`), `None` for the rear wheel on the body.
const CARRIER: [Option<usize>; WHEELS] = [Some(2), Some(0), Some(0), Some(1), Some(1), None];

/// The rolling motion of the rover at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rolling {
    /// Body velocity along its z (m/s).
    pub body_vz: f64,
    /// Roll rate (rad/s, left side up positive).
    pub roll_rate: f64,
    /// Pitch rate (rad/s, nose up positive).
    pub pitch_rate: f64,
    /// Bogie (left, right) and fork rates (rad/s, front wheel up positive).
    pub joint_rates: [f64; 3],
    /// Each wheel's rate relative to its carrier (rad/s): what its encoder reads while it rolls.
    pub wheel_rates: [f64; WHEELS],
    /// Each axle's speed along the ground, `t_i · v_i` (m/s).
    pub rim_speeds: [f64; WHEELS],
    /// Root mean square of the rolling conditions' residuals over the wheels in contact (m/s):
    /// how far the least squares is from all six rolling at once.
    pub residual_mps: f64,
}

/// Why the rolling kinematics have no answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum KinematicsError {
    /// An input is NaN or infinite.
    #[error("the state, speed or joint rates are not finite")]
    NotFinite,
    /// The least squares is singular (no weight on the joint rates and too few contacts).
    #[error("the rolling conditions do not determine the motion")]
    Singular,
}

/// `∂p/∂a` of a point `p` turned by `rot_up(a, ·)` about `pivot`.
fn turn_rate(p: V3, pivot: V3) -> V3 {
    let r = sub(p, pivot);
    [-r[2], 0.0, r[0]]
}

impl RoverModel {
    /// The pivot of each joint `(β_L, β_R, φ)`, body frame.
    fn joint_pivots(&self) -> [V3; 3] {
        let r = self.rover();
        let pl = r.bogie_pivot_m;
        [pl, [pl[0], -pl[1], pl[2]], r.fork_pivot_m]
    }

    /// The rolling motion at state `s` for forward speed `vd` (m/s): see the module docs.
    /// `touching` bit i set: wheel i touches the ground (its rolling condition counts);
    /// `measured` the bogie and fork rates the sensors see (rad/s), weighted by `weight_m`.
    pub fn rolling(
        &self,
        s: &RoverState,
        vd: f64,
        touching: u32,
        measured: [f64; 3],
        weight_m: f64,
    ) -> Result<Rolling, KinematicsError> {
        let finite = s.fields().iter().all(|(_, v)| v.is_finite())
            && vd.is_finite()
            && measured.iter().all(|q| q.is_finite())
            && weight_m.is_finite();
        if !finite {
            return Err(KinematicsError::NotFinite);
        }
        let axles = self.axles(s);
        let pivots = self.joint_pivots();
        // d p_i / d q_j for each wheel: only its carrier's joint moves it.
        let dp: [V3; WHEELS] = std::array::from_fn(|i| match CARRIER[i] {
            Some(j) => turn_rate(axles[i], pivots[j]),
            None => [0.0; 3],
        });
        // Row i: n_i · v_i = 0 with v_i = (Vd + ω_y p_z + dp_x q̇, ·, v_z + ω_x p_y − ω_y p_x +
        // dp_z q̇), split into a·x = b.
        let row = |i: usize| -> ([f64; UNKNOWNS], f64) {
            let (sg, cg) = s.contact_angle[i].sin_cos();
            let p = axles[i];
            let mut a = [0.0; UNKNOWNS];
            a[0] = cg;
            a[1] = cg * p[1];
            a[2] = -sg * p[2] - cg * p[0];
            if let Some(j) = CARRIER[i] {
                a[3 + j] = -sg * dp[i][0] + cg * dp[i][2];
            }
            (a, sg * vd)
        };
        let w = weight_m.max(0.0);
        let mut rows_ata = SMatrix::<f64, UNKNOWNS, UNKNOWNS>::zeros();
        let mut rows_atb = SVector::<f64, UNKNOWNS>::zeros();
        for i in (0..WHEELS).filter(|i| touching & (1 << i) != 0) {
            let (a, b) = row(i);
            let a = SVector::<f64, UNKNOWNS>::from(a);
            rows_ata += a * a.transpose();
            rows_atb += a * b;
        }
        let angles = [s.bogie[0], s.bogie[1], s.fork];
        let fields = [StateField::Bogie(0), StateField::Bogie(1), StateField::Fork];
        // A joint on its stop cannot turn further into it: when the solution asks that, the
        // joint is held (its rate 0) and the rest solved again.
        let mut locked = [false; 3];
        let x = loop {
            let mut ata = rows_ata;
            let mut atb = rows_atb;
            for (j, q) in measured.iter().enumerate() {
                let (wj, qj) = if locked[j] {
                    (LOCK_WEIGHT_M, 0.0)
                } else {
                    (w, *q)
                };
                ata[(3 + j, 3 + j)] += wj * wj;
                atb[3 + j] += wj * wj * qj;
            }
            let x = ata.cholesky().ok_or(KinematicsError::Singular)?.solve(&atb);
            if x.iter().any(|v| !v.is_finite()) {
                return Err(KinematicsError::Singular);
            }
            let into_stop = |j: usize| {
                let (lo, hi) = self.limits(fields[j]);
                let rate = x[3 + j];
                (angles[j] <= lo + STOP_TOLERANCE_RAD && rate < 0.0)
                    || (angles[j] >= hi - STOP_TOLERANCE_RAD && rate > 0.0)
            };
            let newly = (0..3)
                .filter(|&j| !locked[j] && into_stop(j))
                .fold(0, |m, j| m | 1 << j);
            if newly == 0 {
                break x;
            }
            for (j, l) in locked.iter_mut().enumerate() {
                *l |= newly & (1 << j) != 0;
            }
        };
        let (vz, wx, wy) = (x[0], x[1], x[2]);
        let q = [x[3], x[4], x[5]];
        let radius = self.radius();
        let mut wheel_rates = [0.0; WHEELS];
        let mut rim_speeds = [0.0; WHEELS];
        let (mut sq, mut n) = (0.0, 0usize);
        for i in 0..WHEELS {
            let p = axles[i];
            let q_i = CARRIER[i].map_or(0.0, |j| q[j]);
            let joint = [dp[i][0] * q_i, 0.0, dp[i][2] * q_i];
            let v = add([vd + wy * p[2], 0.0, vz + wx * p[1] - wy * p[0]], joint);
            let (sg, cg) = s.contact_angle[i].sin_cos();
            let u = cg * v[0] + sg * v[2];
            rim_speeds[i] = u;
            wheel_rates[i] = u / radius - wy + q_i;
            if touching & (1 << i) != 0 {
                let r = -sg * v[0] + cg * v[2];
                sq += r * r;
                n += 1;
            }
        }
        Ok(Rolling {
            body_vz: vz,
            roll_rate: wx,
            pitch_rate: -wy,
            joint_rates: q,
            wheel_rates,
            rim_speeds,
            residual_mps: if n > 0 { (sq / n as f64).sqrt() } else { 0.0 },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rot_up;

    const ALL: u32 = (1 << WHEELS) - 1;

    fn model() -> RoverModel {
        let cfg = rover_config::LaunchConfig::default();
        RoverModel::new(&cfg.rover, &cfg.model)
    }

    #[test]
    fn on_a_uniform_slope_every_wheel_turns_at_vd_over_r() {
        let m = model();
        let r = m.radius();
        for (roll, pitch) in [(0.0, 0.0), (0.0, 0.3), (-0.2, -0.25)] {
            let k = m
                .rolling(&RoverState::plane(roll, pitch), 0.1, ALL, [0.0; 3], 0.05)
                .unwrap();
            for w in k.wheel_rates {
                assert!((w - 0.1 / r).abs() < 1e-12, "{w}");
            }
            assert!(k.residual_mps < 1e-12);
            assert!(k.pitch_rate.abs() < 1e-12 && k.body_vz.abs() < 1e-12);
        }
    }

    #[test]
    fn a_body_pitched_against_the_ground_climbs_along_it() {
        let m = model();
        let g = 0.2f64;
        let s = RoverState {
            contact_angle: [g; WHEELS],
            ..RoverState::default()
        };
        let k = m.rolling(&s, 0.1, ALL, [0.0; 3], 0.05).unwrap();
        for w in k.wheel_rates {
            assert!((w - 0.1 / (m.radius() * g.cos())).abs() < 1e-12, "{w}");
        }
        assert!((k.body_vz - 0.1 * g.tan()).abs() < 1e-12);
        assert!(k.joint_rates.iter().all(|q| q.abs() < 1e-12));
    }

    /// Both bogies' front wheels against a step edge: their axles move along the edge's
    /// tangent, the bogies turn front up, and every wheel's rate follows from the rigid links.
    /// Checked against the velocities of the links differentiated numerically from
    /// [`RoverModel::axles`] (a finite step of the solved motion), not the formulas above.
    #[test]
    fn a_bogie_climbing_a_step_turns_front_up_and_every_contact_rolls() {
        let m = model();
        let rad = m.radius();
        // A step of height h met by the front bogie wheels: the edge is at contact angle
        // acos(1 − h/R).
        let h = 0.04;
        let gamma = (1.0 - h / rad).acos();
        let mut s = RoverState::default();
        s.contact_angle[1] = gamma;
        s.contact_angle[3] = gamma;
        let vd = 0.1;
        let k = m.rolling(&s, vd, ALL, [0.0; 3], 1e-4).unwrap();
        assert!(
            k.residual_mps < 1e-6,
            "six contacts can roll: {}",
            k.residual_mps
        );
        assert!(k.joint_rates[0] > 0.0 && (k.joint_rates[0] - k.joint_rates[1]).abs() < 1e-12);
        assert!(k.roll_rate.abs() < 1e-12, "symmetric: no roll");
        // Finite step: move the body and the joints for dt with the solved motion, and
        // measure each axle's world displacement and each carrier's rotation.
        let dt = 1e-6;
        let world = |t: f64| -> [V3; WHEELS] {
            let mut st = s;
            st.bogie = [k.joint_rates[0] * t, k.joint_rates[1] * t];
            st.fork = k.joint_rates[2] * t;
            // Body pose at t: translated by (vd, 0, vz)·t and pitched nose up by ṗ·t (the
            // roll rate is zero here).
            m.axles(&st).map(|p| {
                let q = rot_up(k.pitch_rate * t, p);
                [q[0] + vd * t, q[1], q[2] + k.body_vz * t]
            })
        };
        let (a, b) = (world(0.0), world(dt));
        for i in 0..WHEELS {
            let v = [
                (b[i][0] - a[i][0]) / dt,
                (b[i][1] - a[i][1]) / dt,
                (b[i][2] - a[i][2]) / dt,
            ];
            let (sg, cg) = s.contact_angle[i].sin_cos();
            assert!(
                (-sg * v[0] + cg * v[2]).abs() < 1e-6,
                "wheel {i} stays on the ground"
            );
            let along = cg * v[0] + sg * v[2];
            // The carrier turns nose up at ṗ + q̇ (front up positive), i.e. at −(ṗ + q̇)
            // about +y: the encoder reads the absolute spin minus that.
            let q = CARRIER[i].map_or(0.0, |j| k.joint_rates[j]);
            let carrier_about_y = -(k.pitch_rate + q);
            assert!((k.wheel_rates[i] - (along / rad - carrier_about_y)).abs() < 1e-5);
        }
        // The climbing wheels' axles rise along the edge: their ground speed is the largest.
        assert!(k.rim_speeds[1] > k.rim_speeds[2] && k.rim_speeds[1] > k.rim_speeds[5]);
    }

    #[test]
    fn a_joint_on_its_stop_does_not_turn_into_it() {
        let m = model();
        // The ground falls away under the front wheel: the fork drops it.
        let mut s = RoverState::default();
        s.contact_angle[0] = -0.3;
        let free = m.rolling(&s, 0.1, ALL, [0.0; 3], 0.005).unwrap();
        assert!(free.joint_rates[2] < -0.05, "{:?}", free.joint_rates);
        // On the lower stop it cannot: the fork holds and the body pitches.
        s.fork = m.rover().fork_limits_deg[0].to_radians();
        let held = m.rolling(&s, 0.1, ALL, [0.0; 3], 0.005).unwrap();
        assert!(held.joint_rates[2].abs() < 1e-6, "{:?}", held.joint_rates);
        assert!(held.pitch_rate < free.pitch_rate - 0.01);
        // Moving off the stop is free.
        s.contact_angle[0] = 0.3;
        let off = m.rolling(&s, 0.1, ALL, [0.0; 3], 0.005).unwrap();
        assert!(off.joint_rates[2] > 0.05, "{:?}", off.joint_rates);
    }

    #[test]
    fn measured_joint_rates_fill_in_for_a_wheel_in_the_air() {
        let m = model();
        let s = RoverState::default();
        let airborne_front = ALL & !1;
        let k = m
            .rolling(&s, 0.1, airborne_front, [0.0, 0.0, 0.7], 0.05)
            .unwrap();
        assert!(
            (k.joint_rates[2] - 0.7).abs() < 1e-9,
            "the fork follows its sensor"
        );
        assert!(matches!(
            m.rolling(&s, f64::NAN, ALL, [0.0; 3], 0.05),
            Err(KinematicsError::NotFinite)
        ));
        assert!(matches!(
            m.rolling(&s, 0.1, 0, [0.0; 3], 0.0),
            Err(KinematicsError::Singular)
        ));
    }
}
