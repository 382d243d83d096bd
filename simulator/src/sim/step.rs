//! One control period of physics: the torques on every body, the rapier steps, what each step
//! leaves for the sensors and the truth, and when the run ends.

use rapier3d::glamx::DVec3;
use shm_types::{Actuation, RunEnd, WHEELS};

use super::actuators::Drive;
use super::kinematics::wheel_axes;
use super::{Period, Simulator};
use crate::contact::{WheelContact, measure_wheel};
use crate::math::{f3, twist_angle, wrap_pi};
use crate::rover::{LINKS, Link};

/// Rolling resistance is `−c·N·R·tanh(ω/ε)` with this ε (rad/s): fully developed above a few
/// hundredths of a rad/s (the nominal 0.1 m/s is 1.3 rad/s), smooth through zero.
pub const ROLLING_EPS_RAD_S: f64 = 0.05;
/// Viscous damping of the fork spring (N·m·s/rad); zero at rest, so statics follow the spring law.
pub const FORK_DAMPING: f64 = 0.05;

impl Simulator {
    /// Where the run stands: [`RunEnd::FellOff`] once any wheel centre has left the terrain's
    /// extent or sunk a wheel radius below its surface, else [`RunEnd::Finished`] once the rover
    /// has advanced `stack.distance_m` along its start heading (if positive; path length rolled
    /// back and forth does not count) or `stack.duration_s` of simulated time has
    /// elapsed with no distance set, [`RunEnd::TimeLimit`] once the duration runs out before the
    /// distance. Latched: a run that has ended stays ended.
    pub fn end(&self) -> RunEnd {
        self.end
    }

    /// Whether the run has ended, for any reason ([`Simulator::end`]).
    pub fn ended(&self) -> bool {
        self.end != RunEnd::Running
    }

    /// Finds the next physics step's wheel–ground contacts now, from the current poses, for the
    /// step to reuse: the simulator process calls it while it waits for the motor command, which
    /// takes this work off the lockstep's critical path. Changes no result; does nothing with
    /// `sim.wheel_contacts = "parry"`.
    pub fn prefetch_contacts(&self) {
        if let Some(p) = &self.prefetched {
            p.fill(
                &self.world.colliders,
                &self.world.narrow_phase,
                &self.h.wheel_colliders,
                self.world.integration_parameters.prediction_distance(),
            );
        }
    }

    /// (wheel–ground contact sets the steps took from [`Simulator::prefetch_contacts`], found
    /// during a step) since the start.
    pub fn prefetch_counts(&self) -> (u64, u64) {
        self.prefetched.as_ref().map_or((0, 0), |p| p.counts())
    }

    /// One tick: a control period with `drive`, then the tick's accounting and the run's end.
    pub(super) fn advance(&mut self, drive: Drive, actuation: Actuation) {
        self.run_period(drive);
        self.actuation = actuation;
        self.tick += 1;
        self.account_tick();
        self.end = self.judge_end();
    }

    fn judge_end(&self) -> RunEnd {
        if self.end != RunEnd::Running {
            return self.end;
        }
        let extent = self.terrain.extent();
        let off = (0..WHEELS).any(|i| {
            let c = self.wheel_centre(i);
            let outside = extent.is_some_and(|([x0, x1], [y0, y1])| {
                !(x0..=x1).contains(&c.x) || !(y0..=y1).contains(&c.y)
            });
            outside || c.z < self.terrain.height(c.x, c.y) - self.geom.radius
        });
        let distance = self.p.distance_limit > 0.0 && self.progress >= self.p.distance_limit;
        let time_up = self.p.duration_limit > 0.0 && self.time_s() >= self.p.duration_limit - 1e-9;
        if off {
            RunEnd::FellOff
        } else if distance {
            RunEnd::Finished
        } else if time_up && self.p.distance_limit > 0.0 {
            RunEnd::TimeLimit
        } else if time_up {
            RunEnd::Finished
        } else {
            RunEnd::Running
        }
    }

    /// A control period's physics steps, their sums left in `last`.
    pub(super) fn run_period(&mut self, drive: Drive) {
        self.set_brake(drive.brake_is_motor());
        self.acc = Period::new(self.reference_velocity());
        for _ in 0..self.p.substeps {
            self.substep(drive);
        }
        self.last = self.acc;
    }

    /// One physics step: the motor torques on each wheel and its carrier, rolling resistance
    /// `−c·N·R·tanh(ω/ε)` on each wheel (c = `terrain.rolling_resistance`, N its last normal
    /// force, ω its spin, ε = [`ROLLING_EPS_RAD_S`]; reacted by the ground), and the fork spring.
    fn substep(&mut self, drive: Drive) {
        let dt = self.p.dt;
        let body = self.h.links[Link::Body as usize];
        let fork = self.h.links[Link::Fork as usize];
        let qb = self.rot(body);
        let y_body = qb * DVec3::Y;

        // Torques on every rover body (world frame), accumulated then applied once.
        let mut link_torque = [DVec3::ZERO; LINKS];
        let mut wheel_torque = [DVec3::ZERO; WHEELS];
        for i in 0..WHEELS {
            let c = self.carrier(i);
            let a = self.rot(c) * self.geom.axle_dir[i];
            let w_abs = self.angvel(self.h.wheels[i]).dot(a);
            let w_rel = w_abs - self.angvel(c).dot(a);
            let m = self.motor_torque(drive, i, w_rel);
            // Rolling resistance, limited so it cannot reverse a free wheel within one step.
            let nrm = self.wheels[i].normal.max(0.0);
            let mut rr =
                -self.p.rolling * nrm * self.geom.radius * (w_abs / ROLLING_EPS_RAD_S).tanh();
            let lim = self.geom.wheel_inertia * w_abs.abs() / dt;
            rr = rr.clamp(-lim, lim);
            let applied = if drive.brake_is_motor() { 0.0 } else { m };
            wheel_torque[i] += (applied + rr) * a;
            link_torque[self.geom.carrier[i] as usize] -= applied * a;
            self.acc.torque[i] += m * dt;
            self.energy += (m * w_rel).max(0.0) * dt;
        }
        // Fork spring: the moment `Rover::fork_spring_moment(φ)` about +y on the fork (positive
        // pushes the front wheel down), with a little viscous damping; reaction on the body.
        let phi = self.link_angle(Link::Fork);
        let phi_dot = -(self.angvel(fork) - self.angvel(body)).dot(y_body);
        let ms = self.rover.fork_spring_moment(phi) + FORK_DAMPING * phi_dot;
        link_torque[Link::Fork as usize] += ms * y_body;
        link_torque[Link::Body as usize] -= ms * y_body;

        for (l, &b) in self.h.links.iter().enumerate() {
            let rb = &mut self.world.bodies[b];
            rb.reset_torques(false);
            rb.add_torque(f3(link_torque[l]), true);
        }
        for (i, &b) in self.h.wheels.iter().enumerate() {
            let rb = &mut self.world.bodies[b];
            rb.reset_torques(false);
            rb.add_torque(f3(wheel_torque[i]), true);
        }

        self.world.step_with_events(&self.hook, &());
        self.measure();
    }

    /// After a physics step: contacts, wheel rotation and displacement, slip, gyro.
    ///
    /// A wheel's slip over the step (eq. 8) is Δw − Δθ·R: Δw the displacement of its centre
    /// along its rolling direction (the traction direction at its contact angle), Δθ its
    /// rotation relative to the ground (relative to its carrier plus the carrier's own rotation
    /// about the axle).
    fn measure(&mut self) {
        let dt = self.p.dt;
        let body = self.h.links[Link::Body as usize];
        let qb = self.rot(body);
        let z_body = qb * DVec3::Z;
        self.acc.steps += 1;
        self.acc.gyro += qb.inverse() * self.angvel(body) * dt;
        for i in 0..WHEELS {
            let c = self.carrier(i);
            let qc = self.rot(c);
            let a = qc * self.geom.axle_dir[i];
            let ax = wheel_axes(a, z_body, qc * DVec3::Z);
            let centre = self.wheel_centre(i);
            let qw = self.rot(self.h.wheels[i]);
            // Contacts were found for the pose at the start of the step.
            let wc: WheelContact = measure_wheel(
                &self.world,
                self.h.wheel_colliders[i],
                self.wheels[i].centre,
                &ax,
                dt,
                &mut self.acc.sectors[i],
            );
            let ws = &mut self.wheels[i];
            if wc.weight > 0.0 {
                ws.gamma = wc.radial[0].atan2(wc.radial[1]);
                self.acc.touched[i] = true;
            }
            let (s, co) = ws.gamma.sin_cos();
            let n_dir = -s * ax.f + co * ax.u;
            let t_dir = co * ax.f + s * ax.u;
            ws.normal = wc.force.dot(n_dir).max(0.0);
            self.acc.force[i] += wc.force * dt;
            self.acc.radial[i][0] += wc.radial[0] * dt;
            self.acc.radial[i][1] += wc.radial[1] * dt;

            // Wheel rotation relative to its carrier, unwrapped.
            let tw = twist_angle(qc.inverse() * qw, self.geom.axle_dir[i]);
            let dtheta = wrap_pi(tw - ws.twist);
            ws.twist = tw;
            ws.angle += dtheta;
            let dw = (centre - ws.centre).dot(t_dir);
            ws.centre = centre;
            self.acc.disp[i] += dw;
            // Slip is the motion of the contact point: it needs the wheel's rotation relative to
            // the ground, i.e. relative to its carrier plus the carrier's own rotation about the
            // axle. With the carrier-relative angle alone, every change of body or bogie pitch
            // would count as slip (R·Δpitch per wheel) although the tyre never moved on the ground.
            let dtheta_ground = dtheta + self.angvel(c).dot(a) * dt;
            self.acc.slip[i] += dw - dtheta_ground * self.geom.radius;
        }
    }
}
