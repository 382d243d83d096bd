//! The traction mode's command: the paper's `Mo + (N_i/N_m)·Mc` with its parts switched in.
//!
//! Per tick, in order: the body speed (the state's, or the slip-aware estimate); each wheel's
//! slip against its rolling rate at that speed and the spin caps; µ̂ from where slip set in;
//! the set-point scale of the feasibility slow-down and of the recovery; the velocity PID on
//! the scaled set-point (not integrating while the caps hold back thrust that no gripping wheel
//! could take); the distribution of equation (7); the heading correction; the caps, whose cut
//! torque goes to the wheels that grip in proportion to their normal force. With every part off
//! this is torque mode's command, bit for bit.
//!
//! The slip damping (`controller.traction_slip_damping`) then pulls each wheel on the ground
//! to its rolling rate at the body's speed (proportional, `traction_damping_kp`): a wheel
//! that turns ahead of the body loses torque and one held back gets more, and where every wheel
//! rolls it adds nothing. With the damping or the spin caps on, a wheel in the air is braked
//! to its rolling rate on the free wheel's gain (torque mode gives it nothing: it keeps the spin
//! it left the ground with and lands spinning).

use super::friction::FrictionEstimate;
use super::heading::HeadingHold;
use super::recovery::{Recovery, RecoveryParams, RecoveryPhase};
use super::rolling::RollingMap;
use super::slowdown::{Slowdown, demand_ratio};
use super::speed::{SpeedEstimate, low_slip_speed};
use super::spin::{CAP_FLOOR, CAPPED_SHIFT, STALL_SHIFT, SpinLimiter, SpinState, slip_ratio};
use crate::distribute::distribute;
use crate::pid::VelocityPid;
use shm_types::{State, Torques, WHEELS, Wheel, WheelCmd};

/// Time constant of the speed estimate's measurement (s).
pub const SPEED_TAU_S: f64 = 0.1;

/// Smallest speed a wheel's slip is measured against (m/s), unless the desired speed is
/// higher, which is then the floor: a rover starting from rest turns its wheels ahead of the
/// body, and a wheel climbing a step while the body stands turns slowly, neither of which is
/// spin; a wheel spinning at a stall turns at its speed set-point or faster.
pub const SLIP_FLOOR_MPS: f64 = 0.05;

/// Recovery attempts at one stuck point under the configured spin limit; each further one
/// relaxes it by one more time its threshold and floor ([`SpinLimiter::set_relax`]), so that a
/// rover the limit keeps from climbing is in the end let to push as torque mode does.
pub const STRICT_ATTEMPTS: u32 = 2;

/// Recovery attempts at one stuck point on the torque split; each further retry, and the
/// driving after it until the obstacle is cleared ([`super::recovery::CLEAR_M`]), runs on the
/// wheel-rate loops (`controller.traction_rate_retry`).
pub const RATE_ATTEMPTS: u32 = 1;

/// `WheelCmd::recovery_phase` of a retry on the wheel-rate loops (after the phases of
/// [`RecoveryPhase`]).
pub const RATE_RETRY_PHASE: u32 = 3;

/// Thrust the caps must hold back (sum over the wheels, N·m) before the velocity loop stops
/// integrating.
pub const HELD_BACK_NM: f64 = 1e-6;

/// The launch keys of the traction mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TractionParams {
    /// `controller.traction_speed_estimate`.
    pub speed_estimate: bool,
    /// `controller.traction_spin_limit`.
    pub spin_limit: bool,
    /// `controller.traction_mu_estimate`.
    pub mu_estimate: bool,
    /// `controller.traction_slowdown`.
    pub slowdown: bool,
    /// `controller.traction_heading_hold`.
    pub heading_hold: bool,
    /// `controller.traction_recovery`.
    pub recovery: bool,
    /// `controller.traction_rate_retry`.
    pub rate_retry: bool,
    /// `controller.traction_slip_damping`.
    pub slip_damping: bool,
    /// `controller.traction_damping_kp`.
    pub damping_kp: f64,
    /// The wheel-rate loops' gains (`controller.kinematic_kp`, `kinematic_ki`).
    pub rate_gains: (f64, f64),
    /// The wheel-rate loops' gain for a wheel in the air ([`crate::free_wheel_kp`]).
    pub free_kp: f64,
    /// `controller.traction_spin_slip`.
    pub spin_slip: f64,
    /// `controller.traction_cap_recover_nm_per_s`.
    pub cap_recover_nm_per_s: f64,
    /// `controller.traction_mu_init`.
    pub mu_init: f64,
    /// `controller.traction_min_scale`.
    pub min_scale: f64,
    /// `controller.traction_heading_kp`.
    pub heading_kp: f64,
    /// `controller.traction_heading_max_nm`.
    pub heading_max_nm: f64,
    /// Recovery's settings (`controller.stuck_s`, `max_backoff_m`, `traction_retry_scale`).
    pub recovery_params: RecoveryParams,
    /// `rover.torque_max_nm`.
    pub torque_max: f64,
    /// Wheel radius (m).
    pub radius: f64,
}

impl TractionParams {
    /// The keys of a launch description.
    pub fn from_config(cfg: &rover_config::LaunchConfig) -> Self {
        let c = &cfg.controller;
        Self {
            speed_estimate: c.traction_speed_estimate,
            spin_limit: c.traction_spin_limit,
            mu_estimate: c.traction_mu_estimate,
            slowdown: c.traction_slowdown,
            heading_hold: c.traction_heading_hold,
            recovery: c.traction_recovery,
            rate_retry: c.traction_rate_retry,
            slip_damping: c.traction_slip_damping,
            damping_kp: c.traction_damping_kp.max(0.0),
            rate_gains: (c.kinematic_kp, c.kinematic_ki),
            free_kp: crate::free_wheel_kp(cfg.rover.wheel_inertia(), cfg.stack.control_dt()),
            spin_slip: c.traction_spin_slip,
            cap_recover_nm_per_s: c.traction_cap_recover_nm_per_s,
            mu_init: c.traction_mu_init,
            min_scale: c.traction_min_scale,
            heading_kp: c.traction_heading_kp,
            heading_max_nm: c.traction_heading_max_nm,
            recovery_params: RecoveryParams {
                stuck_s: c.stuck_s,
                max_backoff_m: c.max_backoff_m,
                retry_scale: c.traction_retry_scale,
                min_scale: c.traction_min_scale,
                speed_mps: c.speed_mps,
            },
            torque_max: cfg.rover.torque_max_nm.max(0.0),
            radius: cfg.rover.wheel_radius().max(1e-3),
        }
    }
}

/// One tick's inputs, as the controller has them.
#[derive(Debug, Clone, Copy)]
pub struct TractionInput<'a> {
    /// The state (valid and fresh).
    pub state: &'a State,
    /// The optimiser's sample when usable.
    pub torques: Option<&'a Torques>,
    /// Mo per wheel (0 on wheels in the air, or without an optimiser sample).
    pub mo: [f64; WHEELS],
    /// The normal forces equation (7) distributes by (0 on wheels in the air).
    pub normals: [f64; WHEELS],
    /// Bit i: wheel i on the ground.
    pub touching: u32,
    /// Fresh wheel rates (rad/s), `None` where not measured.
    pub rates: [Option<f64>; WHEELS],
    /// Forward acceleration, gravity removed (m/s²).
    pub accel: Option<f64>,
    /// Each wheel's rolling rate against the body speed.
    pub map: RollingMap,
    /// The torques commanded last tick (N·m), what acted over the last period.
    pub applied: [f64; WHEELS],
    /// The ramped speed set-point before any scale (m/s).
    pub reference: f64,
    /// Whether `reference` is still ramping to the desired speed: the velocity integral holds
    /// (what it would gather is the ramp's tracking lag, overshot once the ramp ends).
    pub ramping: bool,
    /// s since the last tick; 0 while the driver does not follow (nothing integrates).
    pub dt: f64,
    /// Bounds of Mc: beyond them even the average wheel saturates.
    pub mc_limits: (f64, f64),
}

/// The traction mode's state over ticks.
#[derive(Debug, Clone)]
pub struct Traction {
    p: TractionParams,
    velocity: VelocityPid,
    speed: SpeedEstimate,
    spin: SpinLimiter,
    friction: FrictionEstimate,
    slowdown: Slowdown,
    heading: HeadingHold,
    recovery: Recovery,
    /// Per-wheel rate loops of a retry on rates.
    wheels: [VelocityPid; WHEELS],
    /// Whether last tick drove on the wheel-rate loops.
    on_rates: bool,
    /// Whether the caps held thrust back last tick.
    held_back: bool,
}

impl Traction {
    /// The mode with its keys and the velocity PID's gains (`kp`, `ki`, `kd`).
    pub fn new(p: TractionParams, kp: f64, ki: f64, kd: f64) -> Self {
        Self {
            velocity: VelocityPid::new(kp, ki, kd),
            speed: SpeedEstimate::new(SPEED_TAU_S),
            spin: SpinLimiter::new(p.spin_slip, p.cap_recover_nm_per_s, p.torque_max),
            friction: FrictionEstimate::new(p.mu_init),
            slowdown: Slowdown::new(p.min_scale),
            heading: HeadingHold::new(p.heading_kp, p.heading_max_nm),
            recovery: Recovery::new(p.recovery_params),
            wheels: std::array::from_fn(|_| VelocityPid::new(p.rate_gains.0, p.rate_gains.1, 0.0)),
            on_rates: false,
            held_back: false,
            p,
        }
    }

    /// The velocity loop.
    pub fn velocity_pid(&self) -> &VelocityPid {
        &self.velocity
    }

    /// Integrates a gyro sample into the heading: the world yaw rate (rad/s) over `dt` (s).
    pub fn observe_yaw_rate(&mut self, yaw_rate: f64, dt: f64) {
        self.heading.observe(yaw_rate, dt);
    }

    /// The quasi-static part changed by `-delta` (N·m, mean per wheel) in one step: the
    /// velocity loop takes it over (see [`VelocityPid::shift_integral`]).
    pub fn shift_integral(&mut self, delta: f64) {
        self.velocity.shift_integral(delta);
    }

    /// The command holds: the loops forget their last measurement.
    pub fn hold(&mut self) {
        self.velocity.forget_measurement();
        self.speed.reset();
    }

    /// The body speed (m/s) the loops run on and the slip-aware estimate the recovery judges
    /// progress by: a digging rover whose spinning wheels carry the state's odometry reads as
    /// moving, so progress never trusts it; the loops run on the estimate when switched on.
    fn body_speed(&mut self, i: &TractionInput<'_>, direction: f64) -> (f64, f64) {
        let state_speed = i.state.speed_mps;
        let wheels: [Option<f64>; WHEELS] = std::array::from_fn(|w| {
            i.rates[w]
                .filter(|_| i.touching & (1 << w) != 0)
                .and_then(|omega| i.map.body_speed(w, omega))
        });
        let low = low_slip_speed(&wheels, direction);
        let estimate = self
            .speed
            .update(state_speed, low, i.accel, direction, i.dt);
        let v = if self.p.speed_estimate {
            estimate
        } else {
            state_speed
        };
        (v, estimate)
    }

    /// One tick: returns the target torques (before saturation and slew) and fills the
    /// traction fields of `out` (and `mc_nm`, `correction_nm`, `speed_error_mps`,
    /// `wheel_setpoint_rad_s`).
    pub fn update(&mut self, i: &TractionInput<'_>, out: &mut WheelCmd) -> [f64; WHEELS] {
        let dt = i.dt;
        let direction = if self.p.recovery_params.speed_mps < 0.0 {
            -1.0
        } else {
            1.0
        };
        let travel = if self.recovery.phase() == RecoveryPhase::BackingOff {
            -direction
        } else {
            direction
        };
        let (v, progress_v) = self.body_speed(i, travel);
        if self.p.recovery {
            let beyond = self.recovery.attempts().saturating_sub(STRICT_ATTEMPTS);
            self.spin.set_relax(1.0 + f64::from(beyond));
        }

        // Spin against each wheel's rolling rate at the body speed.
        let floor = SLIP_FLOOR_MPS.max(self.p.recovery_params.speed_mps.abs()) / self.p.radius;
        let ratio: [Option<f64>; WHEELS] = std::array::from_fn(|w| {
            let drive = if i.applied[w] != 0.0 {
                i.applied[w]
            } else {
                travel
            };
            i.rates[w]
                .filter(|_| i.touching & (1 << w) != 0)
                .map(|omega| slip_ratio(omega, i.map.rate(w, v), drive, floor))
        });
        let loads = i.torques.map_or([f64::NAN; WHEELS], |t| {
            t.normal_n.map(|n| n * self.p.radius)
        });
        self.spin.set_loads(&loads);
        self.spin.update(&ratio, &i.applied, dt);
        let spin = self.spin.state();

        if self.p.mu_estimate && dt > 0.0 {
            let normals = i.torques.map_or([f64::NAN; WHEELS], |t| t.normal_n);
            self.friction.update(
                &i.applied,
                self.p.radius,
                &normals,
                spin.onset,
                spin.gripping,
            );
        }
        let mu_hat = self.friction.mu();

        let mut scale = 1.0;
        if self.p.slowdown {
            let r = i.torques.and_then(|t| demand_ratio(t, &mu_hat, i.touching));
            scale *= self.slowdown.update(r, dt);
        }
        if self.p.recovery {
            let touching = i.touching.count_ones();
            let digging = 2 * (spin.spinning & i.touching).count_ones() > touching;
            let r = self
                .recovery
                .update(progress_v, i.reference * scale, dt, digging);
            scale = if r > 0.0 {
                (scale * r).max(self.p.min_scale)
            } else {
                r
            };
        }
        let vd = i.reference * scale;
        let on_rates = self.p.recovery
            && self.p.rate_retry
            && self.recovery.phase() != RecoveryPhase::BackingOff
            && self.recovery.attempts() > RATE_ATTEMPTS;
        if on_rates {
            return self.rate_retry(i, v, spin, mu_hat, scale, out);
        }
        if std::mem::take(&mut self.on_rates) {
            // Back from the rate loops: the velocity loop starts from the mean they applied.
            let mean = |t: &[f64; WHEELS]| t.iter().sum::<f64>() / WHEELS as f64;
            let want = mean(&i.applied) - mean(&i.mo);
            self.velocity
                .shift_integral(want - self.velocity.integral());
        }

        // The integral does not wind up while the caps hold thrust back that no gripping wheel
        // could take (as of the last tick's caps), nor while the set-point ramps.
        let held_back = self.p.spin_limit && self.held_back && (vd - v) * travel > 0.0;
        let pid_dt = if held_back || i.ramping { 0.0 } else { dt };
        let (lo, hi) = i.mc_limits;
        let mc = self.velocity.update(vd, Some(v), pid_dt, lo, hi);
        let mw = if i.touching == 0 {
            [0.0; WHEELS]
        } else {
            distribute(mc, &i.normals)
        };

        let heading = if self.p.heading_hold {
            self.heading.correction()
        } else {
            0.0
        };
        let mut target: [f64; WHEELS] = std::array::from_fn(|w| i.mo[w] + mw[w]);
        let mut correction = mw;
        for w in Wheel::ALL {
            let side = match w.bogie_side() {
                Some(0) => -heading,
                Some(_) => heading,
                None => 0.0,
            };
            if i.touching & (1 << w.index()) != 0 {
                target[w.index()] += side;
                correction[w.index()] += side;
            }
        }
        if self.p.slip_damping {
            // A wheel turning ahead of the body loses torque, one held back gets more.
            let kp = self.p.damping_kp;
            let rolling = i.map.rates(v);
            for k in (0..WHEELS).filter(|k| i.touching & (1 << k) != 0) {
                if let Some(omega) = i.rates[k] {
                    let fb = kp * (rolling[k] - omega);
                    let fb = fb.clamp(
                        -self.p.torque_max - target[k],
                        self.p.torque_max - target[k],
                    );
                    target[k] += fb;
                    correction[k] += fb;
                }
            }
        }

        let mut capped = 0;
        if self.p.spin_limit {
            let wanted: f64 = target.iter().sum::<f64>() * travel;
            (target, capped) = self.share_cut(target, i);
            let delivered: f64 = target.iter().sum::<f64>() * travel;
            self.held_back = delivered < wanted - HELD_BACK_NM;
        }
        if self.p.spin_limit || self.p.slip_damping {
            let most = CAP_FLOOR * self.p.torque_max;
            for w in (0..WHEELS).filter(|w| i.touching & (1 << w) == 0) {
                if let Some(omega) = i.rates[w] {
                    // With no torque (torque mode's rule) a wheel in the air keeps the spin it
                    // left the ground with, all of it slip, and lands spinning.
                    let brake = -self.p.free_kp * (omega - i.map.rate(w, v));
                    target[w] = brake.clamp(-most, most);
                    correction[w] = target[w];
                }
            }
        }

        out.mc_nm = mc;
        out.correction_nm = correction;
        out.speed_error_mps = vd - v;
        out.speed_estimate_mps = v;
        out.wheel_setpoint_rad_s = i.map.rates(vd);
        out.spin_flags = spin.spinning | spin.stalled << STALL_SHIFT | capped << CAPPED_SHIFT;
        out.mu_hat = mu_hat;
        out.setpoint_scale = scale;
        out.heading_correction_nm = heading;
        out.recovery = self.recovery.count();
        out.recovery_phase = self.recovery.phase() as u32;
        target
    }

    /// A retry on the wheel-rate loops (and the driving after it until the obstacle is
    /// cleared): each wheel is driven to its rolling rate at the full (ramped) set-point, as `speed-kinematic` does, starting from the torque it has, so that a
    /// rover the torque split cannot get past a point has every wheel push up to what its ground
    /// holds. Returns the target torques and fills `out` as [`Traction::update`] does.
    fn rate_retry(
        &mut self,
        i: &TractionInput<'_>,
        v: f64,
        spin: SpinState,
        mu_hat: [f64; WHEELS],
        scale: f64,
        out: &mut WheelCmd,
    ) -> [f64; WHEELS] {
        let mut setpoint = i.map.rates(i.reference);
        // The heading hold as a rate difference between the sides: the torque difference it
        // asks for is what the rate loops' proportional term gives for it, and their
        // integrals then hold it (a torque added to their output they would cancel).
        let heading = if self.p.heading_hold {
            self.heading.correction()
        } else {
            0.0
        };
        let kp = self.p.rate_gains.0;
        let offset = if kp > 0.0 { heading / kp } else { 0.0 };
        for w in Wheel::ALL {
            match w.bogie_side() {
                Some(0) => setpoint[w.index()] -= offset,
                Some(_) => setpoint[w.index()] += offset,
                None => {}
            }
        }
        if !std::mem::replace(&mut self.on_rates, true) {
            // Bumpless: each loop's first output is the torque its wheel has.
            for (w, pid) in self.wheels.iter_mut().enumerate() {
                let error = i.rates[w].map_or(0.0, |omega| setpoint[w] - omega);
                pid.reset();
                pid.shift_integral(i.applied[w] - kp * error);
            }
        }
        let limit = self.p.torque_max;
        let target: [f64; WHEELS] = std::array::from_fn(|w| {
            let pid = &mut self.wheels[w];
            if i.touching & (1 << w) == 0 {
                pid.update_unloaded(setpoint[w], i.rates[w], self.p.free_kp, -limit, limit)
            } else {
                pid.update(setpoint[w], i.rates[w], i.dt, -limit, limit)
            }
        });
        out.mc_nm = 0.0;
        out.correction_nm = target;
        out.speed_error_mps = i.reference - v;
        out.speed_estimate_mps = v;
        out.wheel_setpoint_rad_s = setpoint;
        out.spin_flags = spin.spinning | spin.stalled << STALL_SHIFT;
        out.mu_hat = mu_hat;
        out.setpoint_scale = scale;
        out.heading_correction_nm = heading;
        out.recovery = self.recovery.count();
        out.recovery_phase = RATE_RETRY_PHASE;
        target
    }

    /// `target` within the spin caps; the torque cut from capped wheels goes to the uncapped
    /// wheels on the ground in proportion to their normal force, each within its own cap.
    fn share_cut(&self, target: [f64; WHEELS], i: &TractionInput<'_>) -> ([f64; WHEELS], u32) {
        let (mut out, capped) = self.spin.limit(&target);
        let cut: f64 = (0..WHEELS).map(|w| target[w] - out[w]).sum();
        if capped == 0 || cut == 0.0 {
            return (out, capped);
        }
        let caps = self.spin.caps();
        let takers: Vec<usize> = (0..WHEELS)
            .filter(|w| capped & (1 << w) == 0 && i.touching & (1 << w) != 0)
            .filter(|&w| i.normals[w].is_finite() && i.normals[w] > 0.0)
            .collect();
        let total_n: f64 = takers.iter().map(|&w| i.normals[w]).sum();
        if total_n > 0.0 {
            for &w in &takers {
                let t = out[w] + cut * i.normals[w] / total_n;
                out[w] = t.clamp(-caps[w], caps[w]);
            }
        }
        (out, capped)
    }
}
