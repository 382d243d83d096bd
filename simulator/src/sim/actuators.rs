//! The amplifiers between the motor driver and the wheels: saturation, the DC motor's
//! torque–speed curve, the safe states and their own watchdog, and the brake that holds a wheel.

use rapier3d::glamx::DVec3;
use rapier3d::prelude::*;
use rover_config::{LaunchConfig, SafeState};
use shm_types::{Actuation, DriverState, HwMotors, WHEELS};

use super::Simulator;
use crate::math::{dq, twist_angle, wrap_pi};

/// A braked wheel turning slower than this relative to its carrier (rad/s; 1.5 mm/s at the
/// rim) has stopped, and the brake holds it where it is.
pub const BRAKE_HOLD_BELOW_RAD_S: f64 = 0.02;
/// Natural frequency of a held wheel's brake (Hz): a spring critically damped on the inertia one
/// wheel sees ([`rover_config::Rover::rolling_inertia_per_wheel`]). The spring is where a stopped
/// wheel takes up its load, so each engagement gives by load / stiffness: at 20 Hz ~0.1 mm at the
/// rim on a 15° slope, where 5 Hz gave ~2 mm and a driver re-arming and braking every few
/// periods rolled the rover back by that much each time.
pub const BRAKE_HOLD_HZ: f64 = 20.0;

/// What drives the wheels during one control period.
#[derive(Debug, Clone, Copy)]
pub(super) enum Drive {
    /// Motor torques (N·m, saturated by the caller).
    Torque([f64; WHEELS]),
    /// A safe state, executed by the amplifiers: the brake holds the wheels, or zero torque.
    Safe(SafeState),
}

impl Drive {
    /// Whether the brake drives the wheels: it is then the wheel joints' implicit motor, and no
    /// torque is applied to the bodies.
    #[inline]
    pub(super) fn brake_is_motor(self) -> bool {
        matches!(self, Drive::Safe(SafeState::Brake))
    }
}

impl Simulator {
    /// One control period: `stack.substeps()` physics steps, driven as the amplifiers would
    /// be. Motor torque M_i positive drives forward: +M_i about the wheel's axle (+y of the
    /// body) on the wheel, −M_i on its carrier.
    ///
    /// `Some(cmd)` from an armed driver applies `cmd.torque_nm` (saturated at
    /// `rover.torque_max_nm`, non-finite values as 0); from a driver in a safe state, that
    /// state: the brake holds the wheels, or zero torque. `None` means no command arrived in
    /// time: the amplifiers' own watchdog applies `motor_driver.safe_state` and the tick counts
    /// in `missed_commands`. The brake is an implicit motor on each wheel joint, `−brake_gain·ω`
    /// while the wheel turns and a damped spring holding it once it has stopped, saturated at
    /// the motor limit.
    pub fn step(&mut self, cmd: Option<&HwMotors>) {
        match cmd.map(|c| (c.state, c)) {
            Some((DriverState::Armed, c)) => self.step_torques(&c.torque_nm),
            Some((DriverState::SafeBrake, _)) => {
                self.advance(Drive::Safe(SafeState::Brake), Actuation::DriverSafe)
            }
            Some((DriverState::SafeZeroTorque, _)) => {
                self.advance(Drive::Safe(SafeState::ZeroTorque), Actuation::DriverSafe)
            }
            None => {
                self.missed += 1;
                self.advance(Drive::Safe(self.p.safe_state), Actuation::Watchdog);
            }
        }
    }

    /// One control period still braked as while settling, not counted as a missed command: the
    /// period before the first motor command when commands act one period late.
    pub fn step_settled(&mut self) {
        self.advance(Drive::Safe(SafeState::Brake), Actuation::Settling);
    }

    /// One control period with the given motor torques (N·m, saturated, non-finite as 0).
    pub fn step_torques(&mut self, torque_nm: &[f64; WHEELS]) {
        let m = self.p.torque_max;
        let t = torque_nm.map(|x| if x.is_finite() { x.clamp(-m, m) } else { 0.0 });
        self.advance(Drive::Torque(t), Actuation::Commanded);
    }

    /// The motor torque on wheel `i` (N·m, about its axle) for the drive, the wheel turning at
    /// `w_rel` relative to its carrier.
    #[inline]
    pub(super) fn motor_torque(&self, drive: Drive, i: usize, w_rel: f64) -> f64 {
        match drive {
            Drive::Torque(t) => {
                dc_motor_limit(t[i], w_rel, self.p.torque_max, self.p.no_load_speed)
            }
            Drive::Safe(SafeState::ZeroTorque) => 0.0,
            // The brake is the joint's implicit motor; report its torque.
            Drive::Safe(SafeState::Brake) => self.brake_torque(i, w_rel),
        }
    }

    /// Relative angle of wheel `i`'s joint (wheel against carrier about the axle), as rapier's
    /// joint motor measures it.
    fn wheel_joint_angle(&self, i: usize) -> f64 {
        let data = &self
            .world
            .impulse_joints
            .get(self.h.wheel_joints[i])
            .map(|j| j.data);
        let Some(data) = data else { return 0.0 };
        let f1 = self.rot(self.carrier(i)) * dq(data.local_frame1.rotation);
        let f2 = self.rot(self.h.wheels[i]) * dq(data.local_frame2.rotation);
        twist_angle(f1.inverse() * f2, DVec3::X)
    }

    /// Wheel `i`'s rotation rate relative to its carrier, about the axle (rad/s).
    fn wheel_rel_rate(&self, i: usize) -> f64 {
        let c = self.carrier(i);
        let a = self.rot(c) * self.geom.axle_dir[i];
        (self.angvel(self.h.wheels[i]) - self.angvel(c)).dot(a)
    }

    /// The brake, set for the coming period: on each wheel joint an implicit motor, viscous
    /// (`−brake_gain·ω`) while the wheel turns, and once it turns slower than
    /// [`BRAKE_HOLD_BELOW_RAD_S`] a damped spring holding the angle where it stopped, as a brake
    /// holds a parked wheel. The spring is the drivetrain's compliance behind the brake: a brake
    /// that engages on a wheel the motor held still catches it wound by the motor's torque of
    /// the period before, so engaging does not move the wheel, and a driver that drops to its
    /// brake again and again does not ratchet the rover down a slope by one spring deflection
    /// per switch. A wheel the viscous brake stopped is caught unwound (the braking torque that
    /// stopped it is not a load it carries). Both are saturated at the motor limit; a hold pushed past it slips
    /// to the limit. Solved implicitly as the joint's motor, the brake is stable at any gain.
    ///
    /// The viscous part has to stop a wheel the slope pulls on: with a gain of 1 N·m·s/rad a
    /// rover braked on a 10° climb rolls back at 2 cm/s, the downhill pull balanced by the brake
    /// above the hold's threshold; the default gain of 50 stops it. A viscous brake alone lets
    /// the solver's residuals creep the rover, and so does a heavily damped hold: the hold's
    /// own damping is light.
    pub(super) fn set_brake(&mut self, on: bool) {
        if !on {
            if self.braking {
                for &j in &self.h.wheel_joints {
                    if let Some(joint) = self.world.impulse_joints.get_mut(j, true) {
                        joint.data.motor_axes.remove(JointAxesMask::ANG_X);
                        joint.data.motors[JointAxis::AngX as usize].impulse = 0.0;
                    }
                }
            }
            self.braking = false;
            self.brake_hold = [None; WHEELS];
            return;
        }
        let was_driven = !self.braking;
        self.braking = true;
        let (gain, (k, hold_damping), max) =
            (self.p.brake_gain, self.p.brake_hold, self.p.torque_max);
        for i in 0..WHEELS {
            let theta = self.wheel_joint_angle(i);
            let hold = match self.brake_hold[i] {
                _ if k <= 0.0 => None,
                None if self.wheel_rel_rate(i).abs() < BRAKE_HOLD_BELOW_RAD_S => {
                    let held = if was_driven {
                        self.last_mean_torque(i).clamp(-max, max)
                    } else {
                        0.0
                    };
                    Some(wrap_pi(theta + held / k))
                }
                None => None,
                Some(a) => {
                    let d = wrap_pi(a - theta);
                    let slip = max / k;
                    Some(if d.abs() > slip {
                        wrap_pi(theta + slip.copysign(d))
                    } else {
                        a
                    })
                }
            };
            self.brake_hold[i] = hold;
            if let Some(joint) = self
                .world
                .impulse_joints
                .get_mut(self.h.wheel_joints[i], true)
            {
                joint
                    .data
                    .set_motor_model(JointAxis::AngX, MotorModel::ForceBased)
                    .set_motor(
                        JointAxis::AngX,
                        hold.unwrap_or(0.0) as Real,
                        0.0,
                        if hold.is_some() { k as Real } else { 0.0 },
                        if hold.is_some() { hold_damping } else { gain } as Real,
                    )
                    .set_motor_max_force(JointAxis::AngX, max as Real);
            }
        }
    }

    /// Wheel `i`'s mean motor torque over the last control period (N·m; 0 before the first).
    fn last_mean_torque(&self, i: usize) -> f64 {
        if self.last.steps == 0 {
            return 0.0;
        }
        self.last.torque[i] / (f64::from(self.last.steps) * self.p.dt)
    }

    /// The torque the brake puts on wheel `i` (N·m, about its axle).
    fn brake_torque(&self, i: usize, w_rel: f64) -> f64 {
        let (k, c) = self.p.brake_hold;
        let t = match self.brake_hold[i] {
            Some(a) => k * wrap_pi(a - self.wheel_joint_angle(i)) - c * w_rel,
            None => -self.p.brake_gain * w_rel,
        };
        t.clamp(-self.p.torque_max, self.p.torque_max)
    }
}

/// Stiffness (N·m/rad) and damping (N·m·s/rad) of a stopped braked wheel's hold: critically
/// damped at [`BRAKE_HOLD_HZ`] (none without a brake).
pub(super) fn brake_hold(cfg: &LaunchConfig) -> (f64, f64) {
    let j = cfg.rover.rolling_inertia_per_wheel();
    let w = std::f64::consts::TAU * BRAKE_HOLD_HZ;
    let (k, c) = (j * w * w, 2.0 * j * w);
    if k.is_finite() && c.is_finite() && k > 0.0 && cfg.motor_driver.brake_gain > 0.0 {
        (k, c)
    } else {
        (0.0, 0.0)
    }
}

/// The DC motor's torque–speed curve: driving torque falls linearly from the stall torque
/// `max` at rest to zero at the no-load speed `w0`; braking (torque against the motion) keeps
/// the full `max`. `w0 = 0` disables the curve.
fn dc_motor_limit(torque: f64, w: f64, max: f64, w0: f64) -> f64 {
    if w0 <= 0.0 {
        return torque;
    }
    let hi = max * (1.0 - w / w0).clamp(0.0, 1.0);
    let lo = -max * (1.0 + w / w0).clamp(0.0, 1.0);
    torque.clamp(lo, hi)
}

#[cfg(test)]
mod motor_curve_tests {
    use super::dc_motor_limit;

    #[test]
    fn driving_torque_falls_to_zero_at_no_load_speed() {
        assert_eq!(dc_motor_limit(2.5, 0.0, 2.5, 12.0), 2.5);
        assert!((dc_motor_limit(2.5, 6.0, 2.5, 12.0) - 1.25).abs() < 1e-12);
        assert_eq!(dc_motor_limit(2.5, 12.0, 2.5, 12.0), 0.0);
        assert_eq!(dc_motor_limit(2.5, 20.0, 2.5, 12.0), 0.0);
        // Braking against the motion keeps the full torque.
        assert_eq!(dc_motor_limit(-2.5, 6.0, 2.5, 12.0), -2.5);
        assert!((dc_motor_limit(-2.5, -6.0, 2.5, 12.0) + 1.25).abs() < 1e-12);
        // Off.
        assert_eq!(dc_motor_limit(2.0, 100.0, 2.5, 0.0), 2.0);
    }
}
