//! Ground truth: the rover's true state at a tick, and the distance and slip accumulated from
//! tick 0, against which the estimator and the controllers are judged.

use rapier3d::glamx::DVec3;
use shm_types::{SimTruth, WHEELS};

use super::Simulator;
use super::kinematics::wheel_axes;
use crate::math::rpy_from_quat;
use crate::rover::Link;

impl Simulator {
    /// The tick's accounting, after its period: the reference point's path length and progress
    /// along the start heading, and each wheel's Σ|slip| (all of it, and over the periods in
    /// which the wheel touched the ground).
    pub(super) fn account_tick(&mut self) {
        let p = self.reference_point();
        self.distance += (p - self.tick_pos).length();
        self.progress = (p - self.start.0).dot(self.start.1);
        self.tick_pos = p;
        for i in 0..WHEELS {
            self.slip_total[i] += self.last.slip[i].abs();
            if self.last.touched[i] {
                self.contact_slip_total[i] += self.last.slip[i].abs();
            }
        }
    }

    /// Ground truth of the current tick.
    ///
    /// A wheel's contact angle γ is relative to the body, about its axle from straight down,
    /// positive towards the front: the contact point is axle + R(sin γ, 0, −cos γ) in the body
    /// x–z plane, the normal force N along (−sin γ, 0, cos γ), the traction T along
    /// (cos γ, 0, sin γ) (forward positive), the lateral force along the axle (+y). With several
    /// contact points γ is the circular mean of their angles weighted by their normal forces
    /// over the period; with none, the previous γ is held. A wheel's slip is that of the tick
    /// (the sum over its physics steps of eq. 8) and Σ|s| from tick 0.
    pub fn fill_truth(&mut self, t: &mut SimTruth) {
        let body = self.h.links[Link::Body as usize];
        let qb = self.rot(body);
        let z_body = qb * DVec3::Z;
        let tlen = self.last.duration(self.p.dt);
        let has = self.last.steps > 0;
        t.header.tick = self.tick;
        t.time_s = self.time_s();
        let p = self.reference_point();
        t.position_m = p.to_array();
        t.orientation = [qb.w, qb.x, qb.y, qb.z];
        t.rpy_rad = rpy_from_quat(qb);
        let v = self.reference_velocity();
        t.velocity_mps = v.to_array();
        t.angular_velocity_rad_s = self.angvel(body).to_array();
        t.speed_mps = v.dot(qb * DVec3::X);
        t.distance_m = self.distance;
        t.progress_m = self.progress;
        let mut mask = 0u32;
        for i in 0..WHEELS {
            let c = self.carrier(i);
            let qc = self.rot(c);
            let ax = wheel_axes(qc * self.geom.axle_dir[i], z_body, qc * DVec3::Z);
            t.wheel_center_m[i] = self.wheel_centre(i).to_array();
            t.wheel_angle_rad[i] = self.wheels[i].angle;
            t.wheel_disp_m[i] = self.last.disp[i];
            t.wheel_slip_m[i] = self.last.slip[i];
            t.wheel_slip_total_m[i] = self.slip_total[i];
            t.contact_slip_total_m[i] = self.contact_slip_total[i];
            let [rs, rc] = self.last.radial[i];
            if has && (rs != 0.0 || rc != 0.0) {
                self.wheels[i].gamma_tick = rs.atan2(rc);
            }
            let g = self.wheels[i].gamma_tick;
            let (s, co) = g.sin_cos();
            let f = if has {
                self.last.force[i] / tlen
            } else {
                DVec3::ZERO
            };
            t.normal_n[i] = f.dot(-s * ax.f + co * ax.u);
            t.traction_n[i] = f.dot(co * ax.f + s * ax.u);
            t.lateral_n[i] = f.dot(ax.axle);
            t.contact_angle_rad[i] = g;
            t.applied_torque_nm[i] = if has { self.last.torque[i] / tlen } else { 0.0 };
            if self.last.touched[i] {
                mask |= 1 << i;
            }
        }
        t.bogie_rad = [
            self.link_angle(Link::LeftBogie),
            self.link_angle(Link::RightBogie),
        ];
        t.fork_rad = self.link_angle(Link::Fork);
        t.motor_energy_j = self.energy;
        t.contact_mask = mask;
        t.end = self.end;
        t.actuation = self.actuation;
        t.reserved = 0;
        t.missed_commands = self.missed;
    }
}
