//! The per-tick controller: the paper's torque control (Fig. 5), the speed-control baselines or
//! the traction mode built on the paper's torques.

use crate::distribute::{distribute, normals_usable};
use crate::handover::Handover;
use crate::joint_rates::JointRates;
use crate::pid::{VelocityPid, free_wheel_kp};
use crate::sync::{SyncParams, VelocitySync};
use crate::traction::{RollingMap, Traction, TractionInput, TractionParams, world_yaw_rate};
use optimiser::{RoverModel, RoverState};
use rover_config::{ControllerMode, LaunchConfig};
use shm_types::{
    CommandStatus, ContactSource, ControlMode, DriverState, EstimateStatus, Header, SolveStatus,
    State, Torques, WHEELS, Wheel, WheelCmd, sensor_valid,
};
use shm_types::{GRAVITY, finite_or};

pub use shm_types::is_fresh;

/// Bit i set: wheel i touched nothing this tick (its contact angle is held while its tactile
/// array is valid).
pub fn airborne_wheels(state: &State) -> u32 {
    (0..WHEELS)
        .filter(|&i| {
            state.contact_source[i] == ContactSource::Held
                && state.valid & sensor_valid::tactile(i) != 0
        })
        .fold(0, |m, i| m | 1 << i)
}

/// Wheel rates the speed modes need (from `rover/sensors`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct WheelRates {
    tick: u64,
    origin_ns: u64,
    rate: [Option<f64>; WHEELS],
}

/// What the torque modes drive on this tick ([`Controller::quasi_static`]).
struct QuasiStatic<'t> {
    /// The optimiser's sample, if fresh and usable.
    usable: Option<&'t Torques>,
    /// Mo per wheel (0 in the air): the optimiser's, or in degraded mode the held one, with
    /// the handover's fading offset.
    mo: [f64; WHEELS],
    /// The normal forces equation (7) distributes by.
    normals: [f64; WHEELS],
    /// Bit i: wheel i in the air.
    airborne: u32,
}

/// The wheel controller. One per controller process; call [`update`](Self::update) once per tick.
#[derive(Debug, Clone)]
pub struct Controller {
    mode: ControllerMode,
    vd: f64,
    radius: f64,
    torque_max: f64,
    slew: f64,
    stale_ticks: u64,
    nominal_dt: f64,
    velocity: VelocityPid,
    wheels: [VelocityPid; WHEELS],
    sync: VelocitySync,
    rates: Option<WheelRates>,
    prev: [f64; WHEELS],
    accel: f64,
    /// `controller.degraded_speed_scale`.
    degraded_scale: f64,
    /// The speed the set-point ramps to this tick: `vd`, scaled while degraded.
    goal: f64,
    /// The ramped speed set-point; `None` while holding (it starts again from the measured
    /// speed).
    v_ref: Option<f64>,
    /// The motor driver's last output seen: (tick, state).
    driver: Option<(u64, DriverState)>,
    /// The tick of the last sensor sample whose amplifiers overrode the commands (their
    /// watchdog braked): the driver's commands did not act then.
    overridden: Option<u64>,
    deadline: u64,
    /// The rover's geometry, for the kinematic modes' rolling rates.
    model: RoverModel,
    /// Bogie and fork rates differentiated from the states (kinematic modes).
    joints: JointRates,
    /// Weight of the measured joint rates in the rolling least squares (m).
    rate_weight: f64,
    /// µ̂ of `speed-kinematic-limited`.
    limit_mu: f64,
    /// The kinematic modes' wheel-rate gain for a wheel in the air ([`free_wheel_kp`]).
    free_kp: f64,
    /// The traction mode's parts.
    traction: Traction,
    /// The last accelerometer reading: (tick, specific force along body x in m/s²).
    accel_x: Option<(u64, f64)>,
    /// Roll and pitch of the last valid state (rad): the gyro's yaw rate is taken with them.
    attitude: (f64, f64),
    /// The last usable optimiser sample, held for degraded mode.
    held: Option<HeldMo>,
    /// The handover from the held Mo back to the optimiser's.
    handover: Handover,
    /// Mass times wheel radius over the number of wheels (kg·m): the gravity share per wheel
    /// of the rover on a plane is `g·sin(pitch)` times this.
    share_per_g: f64,
}

/// What degraded mode drives on: the last usable optimiser sample's torques and normal forces,
/// and the gravity share per wheel at the pitch of its state.
#[derive(Debug, Clone, Copy)]
struct HeldMo {
    mo: [f64; WHEELS],
    normals: [f64; WHEELS],
    share: f64,
}

impl Controller {
    /// A controller for the launch file's `[controller]` mode and gains and `[rover]` limits.
    pub fn new(cfg: &LaunchConfig) -> Self {
        let c = &cfg.controller;
        let wheel = if c.mode.is_kinematic() {
            VelocityPid::new(c.kinematic_kp, c.kinematic_ki, 0.0)
        } else {
            VelocityPid::new(c.wheel_kp, c.wheel_ki, c.wheel_kd)
        };
        let nominal_dt = finite_or(cfg.stack.control_dt(), 0.01).max(1e-6);
        Self {
            mode: c.mode,
            vd: finite_or(c.speed_mps, 0.0),
            radius: finite_or(cfg.rover.wheel_radius(), 0.075).max(1e-3),
            torque_max: finite_or(cfg.rover.torque_max_nm, 0.0).max(0.0),
            slew: finite_or(c.slew_nm_per_s, 0.0).max(0.0),
            stale_ticks: c.stale_ticks.max(1),
            nominal_dt,
            velocity: VelocityPid::new(c.kp, c.ki, c.kd),
            wheels: std::array::from_fn(|_| wheel.clone()),
            sync: VelocitySync::new(SyncParams::from_config(c)),
            rates: None,
            prev: [0.0; WHEELS],
            accel: finite_or(c.accel_mps2, 0.0).max(0.0),
            degraded_scale: finite_or(c.degraded_speed_scale, 1.0).clamp(0.0, 1.0),
            goal: finite_or(c.speed_mps, 0.0),
            v_ref: None,
            driver: None,
            overridden: None,
            deadline: cfg.motor_driver.deadline_periods.max(1),
            model: RoverModel::new(&cfg.rover, &cfg.model),
            joints: JointRates::new(finite_or(c.kinematic_rate_filter_s, 0.0), nominal_dt),
            rate_weight: finite_or(c.kinematic_rate_weight_m, 0.005).max(1e-3),
            limit_mu: finite_or(c.limit_mu, 0.7).max(0.0),
            free_kp: free_wheel_kp(cfg.rover.wheel_inertia(), nominal_dt),
            traction: Traction::new(TractionParams::from_config(cfg), c.kp, c.ki, c.kd),
            accel_x: None,
            attitude: (0.0, 0.0),
            held: None,
            handover: Handover::default(),
            share_per_g: {
                let model = RoverModel::new(&cfg.rover, &cfg.model);
                finite_or(model.mass() * model.radius() / WHEELS as f64, 0.0)
            },
        }
    }

    /// Gives the controller the motor driver's latest output (`rover/hw/motors`). While the
    /// driver does not follow its commands (in its safe state, or silent past its deadline),
    /// the controller's loops do not integrate and its speed set-point starts again from the
    /// measured speed: a braked rover must not wind the integrators up for when the driver
    /// arms again. Before the first output it is taken to follow.
    pub fn observe_driver(&mut self, m: &shm_types::HwMotors) {
        self.driver = Some((m.header.tick, m.state));
    }

    /// Whether the driver follows the commands at `tick` (see [`Controller::observe_driver`]),
    /// and the amplifiers the driver: not while they report their watchdog's brake, nor for
    /// the deadline after it.
    fn driver_follows(&self, tick: u64) -> bool {
        let overridden = self
            .overridden
            .is_some_and(|t| is_fresh(t, tick, self.deadline + 1));
        !overridden
            && self.driver.is_none_or(|(t, s)| {
                s == DriverState::Armed && is_fresh(t, tick, self.deadline + 1)
            })
    }

    /// The speed the set-point ramps to: `speed_mps`, or its `degraded_speed_scale` while the
    /// optimiser's torques are not usable (the held Mo is an estimate: over a crest or into a
    /// dip it is off by more than the velocity loop takes back at full speed).
    fn degraded_goal(&self, usable: bool) -> f64 {
        if usable {
            self.vd
        } else {
            self.vd * self.degraded_scale
        }
    }

    /// The speed set-point of this tick (m/s): `speed_mps`, reached from the measured speed
    /// (m/s, `None`: unknown, taken as 0) at `accel_mps2` when driving starts or resumes, so a
    /// stopped rover does not meet the full speed error at once. `dt` = 0 (the driver does not
    /// follow): the set-point stays where it starts.
    fn reference(&mut self, measured: Option<f64>, dt: f64) -> f64 {
        let (lo, hi) = (self.vd.min(0.0), self.vd.max(0.0));
        let v = self.v_ref.unwrap_or_else(|| {
            measured
                .filter(|v| v.is_finite())
                .unwrap_or(0.0)
                .clamp(lo, hi)
        });
        let v = if self.accel > 0.0 || dt == 0.0 {
            let step = self.accel * dt;
            v + (self.goal - v).clamp(-step, step)
        } else {
            self.goal
        };
        self.v_ref = Some(v);
        v
    }

    /// The mode this controller runs.
    pub fn mode(&self) -> ControllerMode {
        self.mode
    }

    /// The velocity loop (torque mode), e.g. to read its integral: the rolling-resistance
    /// estimate.
    pub fn velocity_pid(&self) -> &VelocityPid {
        &self.velocity
    }

    /// Gives the speed modes the wheel rates of the sensor sample of `tick` (rad/s); `valid`
    /// holds [`sensor_valid`] bits (only the encoder bits are read). Call before
    /// [`update`](Self::update) whenever a sensor sample arrives; torque mode ignores them.
    pub fn set_wheel_rates(
        &mut self,
        tick: u64,
        origin_ns: u64,
        rates: &[f64; WHEELS],
        valid: u32,
    ) {
        let rate = std::array::from_fn(|i| {
            Some(rates[i]).filter(|r| r.is_finite() && valid & sensor_valid::encoder(i) != 0)
        });
        self.rates = Some(WheelRates {
            tick,
            origin_ns,
            rate,
        });
    }

    /// [`set_wheel_rates`](Self::set_wheel_rates) from a `rover/sensors` sample; the traction
    /// mode also takes its accelerometer (the speed estimate) and integrates its gyro (the
    /// heading).
    pub fn observe_sensors(&mut self, s: &shm_types::Sensors) {
        if s.amplifier_override != 0 {
            self.overridden = Some(s.header.tick);
        }
        self.set_wheel_rates(
            s.header.tick,
            s.header.origin_ns,
            &s.wheel_rate_rad_s,
            s.valid,
        );
        if self.mode != ControllerMode::Traction {
            return;
        }
        let accel = s.accel_mps2[0];
        self.accel_x = (s.valid & sensor_valid::ACCEL != 0 && accel.is_finite())
            .then_some((s.header.tick, accel));
        if s.valid & sensor_valid::GYRO != 0 {
            let (roll, pitch) = self.attitude;
            let rate = world_yaw_rate(&s.gyro_rad_s, roll, pitch);
            self.traction.observe_yaw_rate(rate, s.dt_s);
        }
    }

    /// The traction mode's parts, e.g. to read its velocity loop.
    pub fn traction(&self) -> &Traction {
        &self.traction
    }

    /// One control tick: `state` (the latest `rover/state`), `torques` (the latest
    /// `rover/torques`, if any), the current `tick` and `dt` (s since the previous update; a
    /// bad value falls back to the control period). Writes every field of `out`; the header's
    /// tick is `tick`, its origin the input's, and the wrapper then sets `stamp_ns` and
    /// `incarnation`.
    ///
    /// Without what its mode drives on (torque mode: a fresh state the estimator flags
    /// [`EstimateStatus::Valid`], with a finite speed; speed modes: fresh wheel rates) it commands [`CommandStatus::Hold`] with zero torques, and the motor driver
    /// holds the rover in its safe state; the command's slew then starts again from zero, as
    /// the driver's does.
    pub fn update(
        &mut self,
        state: &State,
        torques: Option<&Torques>,
        tick: u64,
        dt: f64,
        out: &mut WheelCmd,
    ) {
        let dt = if dt.is_finite() && dt > 0.0 {
            dt
        } else {
            self.nominal_dt
        };
        // The loops integrate only while the driver follows them; the slew limit keeps `dt`.
        let loop_dt = if self.driver_follows(tick) { dt } else { 0.0 };
        // The estimator judges its own speed (a sample without encoders is bridged by its
        // filter; wheels silent for long make it `Initialising`).
        let state_ok = is_fresh(state.header.tick, tick, self.stale_ticks)
            && state.status == EstimateStatus::Valid
            && state.speed_mps.is_finite();
        *out = WheelCmd::default();
        out.header = Header {
            tick,
            stamp_ns: state.header.stamp_ns,
            origin_ns: state.header.origin_ns,
            incarnation: state.header.incarnation,
        };
        out.speed_error_mps = 0.0;
        out.wheel_setpoint_rad_s = [self.vd / self.radius; WHEELS];
        out.mode = control_mode(self.mode);
        out.setpoint_scale = 1.0;
        out.speed_estimate_mps = finite_or(state.speed_mps, 0.0);
        let target = if self.mode.is_speed() {
            if self.mode.is_kinematic() {
                self.joints.observe(state);
            }
            let state = state_ok.then_some(state);
            self.speed_mode(state, torques, tick, loop_dt, out)
        } else if self.mode == ControllerMode::Traction {
            self.joints.observe(state);
            self.traction_mode(state, state_ok, torques, tick, loop_dt, out)
        } else {
            self.torque_mode(state, state_ok, torques, tick, loop_dt, out)
        };
        if out.status == CommandStatus::Hold {
            self.prev = [0.0; WHEELS];
            self.v_ref = None;
            // A hold ends a degraded spell's continuity: the rover was braked, and the command
            // that resumes starts from the loop's own integral, not from the held Mo's mean
            // (that bump, taken over after the hold, drove a restart to 1.6 Vd in real-time
            // chaos on type 1).
            self.handover.hold();
            out.torque_nm = self.prev;
            return;
        }
        if loop_dt == 0.0 {
            self.v_ref = None;
        }
        let step = self.slew * dt;
        for w in Wheel::ALL {
            let i = w.index();
            let t = finite_or(target[i], 0.0).clamp(-self.torque_max, self.torque_max);
            self.prev[i] = t.clamp(self.prev[i] - step, self.prev[i] + step);
        }
        out.torque_nm = self.prev;
    }

    /// The optimiser's sample if fresh and usable, Mo and the normal forces of equation (7)
    /// for this tick, and the wheels in the air. Without a usable sample (`Degraded`): the last
    /// usable sample's Mo and normal forces, its mean moved by the change of the gravity share
    /// since (on a slope the rover neither rolls back nor waits for the integrator to wind up);
    /// before any, the gravity share on every wheel and an equal split of the correction. With
    /// a valid state, the handover's offset is on Mo and its shift in the loop's integral
    /// ([`Handover`]; `dt` 0: the driver does not follow). Sets the set-point's goal for it
    /// ([`Controller::degraded_goal`]).
    fn quasi_static<'t>(
        &mut self,
        state: &State,
        state_ok: bool,
        torques: Option<&'t Torques>,
        tick: u64,
        dt: f64,
    ) -> QuasiStatic<'t> {
        let usable = torques.filter(|t| {
            is_fresh(t.header.tick, tick, self.stale_ticks)
                && !matches!(t.status, SolveStatus::Degenerate | SolveStatus::BadInput)
                && t.torque_nm.iter().all(|m| m.is_finite())
        });
        self.goal = self.degraded_goal(usable.is_some());
        let share = finite_or(GRAVITY * state.pitch_rad.sin() * self.share_per_g, 0.0);
        let mean = |mo: &[f64; WHEELS]| mo.iter().sum::<f64>() / WHEELS as f64;
        let integral = self.loop_integral();
        let (mut mo, mut normals) = match usable {
            Some(t) => {
                self.held = Some(HeldMo {
                    mo: t.torque_nm,
                    normals: t.normal_n,
                    share,
                });
                (t.torque_nm, t.normal_n)
            }
            None => match self.held {
                Some(h) => (h.mo.map(|m| m + (share - h.share)), h.normals),
                None => ([share; WHEELS], [f64::NAN; WHEELS]),
            },
        };
        // A hold (no valid state) resets the handover in `update`: nothing to hand over.
        if state_ok {
            let offset = if usable.is_some() {
                let takeover = self.handover.usable(mean(&mo), integral, dt);
                self.shift_loop_integral(takeover.shift);
                takeover.offset
            } else {
                self.handover.degraded(mean(&mo), integral);
                self.handover.degraded_offset(dt)
            };
            mo = mo.map(|m| m + offset);
        }
        // A wheel whose tactile array says it touches nothing cannot transmit torque: it gets
        // none (it would only spin up in the air), and its share of the correction goes to the
        // wheels on the ground (N_i = 0 in equation (7)).
        let airborne = airborne_wheels(state);
        if airborne != 0 {
            for i in (0..WHEELS).filter(|i| airborne & (1 << i) != 0) {
                mo[i] = 0.0;
                normals[i] = 0.0;
            }
            if !normals_usable(&normals) {
                // Equal shares among the wheels on the ground.
                normals = std::array::from_fn(|i| f64::from(u8::from(airborne & (1 << i) == 0)));
            }
        }
        QuasiStatic {
            usable,
            mo,
            normals,
            airborne,
        }
    }

    /// The integral of the velocity loop of this mode (N·m).
    fn loop_integral(&self) -> f64 {
        match self.mode {
            ControllerMode::Traction => self.traction.velocity_pid().integral(),
            _ => self.velocity.integral(),
        }
    }

    /// Moves the integral of this mode's velocity loop by `delta` (N·m).
    fn shift_loop_integral(&mut self, delta: f64) {
        match self.mode {
            ControllerMode::Traction => self.traction.shift_integral(delta),
            _ => self.velocity.shift_integral(delta),
        }
    }

    /// Mo + (N_i/N_m)·Mc; returns the unsaturated target torques.
    fn torque_mode(
        &mut self,
        state: &State,
        state_ok: bool,
        torques: Option<&Torques>,
        tick: u64,
        dt: f64,
        out: &mut WheelCmd,
    ) -> [f64; WHEELS] {
        let QuasiStatic {
            usable,
            mo,
            normals,
            airborne,
        } = self.quasi_static(state, state_ok, torques, tick, dt);
        out.optimal_nm = mo;
        if !state_ok {
            self.velocity.forget_measurement();
            out.status = CommandStatus::Hold;
            return [0.0; WHEELS];
        }
        out.status = normal_or_degraded(usable);
        // The mean wheel command is mean(Mo) + Mc (the shares of eq. 7 average to 1): beyond
        // these limits even the average wheel would be saturated.
        let mean_mo = mo.iter().sum::<f64>() / WHEELS as f64;
        let (lo, hi) = (-self.torque_max - mean_mo, self.torque_max - mean_mo);
        let vd = self.reference(Some(state.speed_mps), dt);
        out.speed_error_mps = vd - state.speed_mps;
        // While the set-point ramps the integral holds: what it would gather is the ramp's
        // tracking lag, which the rover overshoots by once the ramp ends.
        let pid_dt = if vd == self.goal { dt } else { 0.0 };
        let mc = self
            .velocity
            .update(vd, Some(state.speed_mps), pid_dt, lo, hi);
        let mw = if airborne == (1 << WHEELS) - 1 {
            [0.0; WHEELS]
        } else {
            distribute(mc, &normals)
        };
        out.mc_nm = mc;
        out.correction_nm = mw;
        std::array::from_fn(|i| mo[i] + mw[i])
    }

    /// The traction mode: torque mode's inputs and rules (Mo, the wheels in the air, `Hold`
    /// without a valid, fresh state, `Degraded` without a usable optimiser sample) with the
    /// parts of [`Traction`] on top; returns the unsaturated target torques.
    fn traction_mode(
        &mut self,
        state: &State,
        state_ok: bool,
        torques: Option<&Torques>,
        tick: u64,
        dt: f64,
        out: &mut WheelCmd,
    ) -> [f64; WHEELS] {
        let QuasiStatic {
            usable,
            mo,
            normals,
            airborne,
        } = self.quasi_static(state, state_ok, torques, tick, dt);
        out.optimal_nm = mo;
        if !state_ok {
            self.traction.hold();
            out.status = CommandStatus::Hold;
            return [0.0; WHEELS];
        }
        self.attitude = (state.roll_rad, state.pitch_rad);
        out.status = normal_or_degraded(usable);
        let touching = !airborne & ((1 << WHEELS) - 1);
        let rates = self
            .rates
            .filter(|r| is_fresh(r.tick, tick, self.stale_ticks))
            .map_or([None; WHEELS], |r| r.rate);
        let map = RollingMap::from_model(
            &self.model,
            &RoverState::from(state),
            touching,
            self.joints.rates(),
            self.rate_weight,
        )
        .unwrap_or_else(|| RollingMap::flat(self.radius));
        let accel = self
            .accel_x
            .filter(|(t, _)| is_fresh(*t, tick, self.stale_ticks))
            .map(|(_, f)| f - GRAVITY * state.pitch_rad.sin());
        let mean_mo = mo.iter().sum::<f64>() / WHEELS as f64;
        // The ramp starts from the state's speed, as in torque mode.
        let reference = self.reference(Some(state.speed_mps), dt);
        let input = TractionInput {
            state,
            torques: usable,
            mo,
            normals,
            touching,
            rates,
            accel,
            map,
            applied: self.prev,
            reference,
            ramping: reference != self.goal,
            dt,
            mc_limits: (-self.torque_max - mean_mo, self.torque_max - mean_mo),
        };
        self.traction.update(&input, out)
    }

    /// Per-wheel speed PIDs to each wheel's set-point: `(Vd + δ_i)/R` (`speed`, δ = 0;
    /// `speed-sync`, δ from the synchronisation layer) or the rolling kinematics' rate
    /// (`speed-kinematic`, `speed-kinematic-limited`; these need a valid, fresh `state`).
    fn speed_mode(
        &mut self,
        state: Option<&State>,
        torques: Option<&Torques>,
        tick: u64,
        dt: f64,
        out: &mut WheelCmd,
    ) -> [f64; WHEELS] {
        let rates = self
            .rates
            .filter(|r| is_fresh(r.tick, tick, self.stale_ticks));
        let rates = rates.filter(|r| r.rate.iter().any(|x| x.is_some()));
        let kinematic = self.mode.is_kinematic();
        let (Some(rates), true) = (rates, state.is_some() || !kinematic) else {
            for p in &mut self.wheels {
                p.forget_measurement();
            }
            out.status = CommandStatus::Hold;
            return [0.0; WHEELS];
        };
        if out.header.origin_ns == 0 {
            out.header.origin_ns = rates.origin_ns;
        }
        out.status = CommandStatus::Normal;
        let known: Vec<f64> = rates
            .rate
            .iter()
            .flatten()
            .map(|w| w * self.radius)
            .collect();
        let mean = known.iter().sum::<f64>() / known.len().max(1) as f64;
        let vd = self.reference(Some(mean), dt);
        out.speed_error_mps = vd - mean;
        out.speed_estimate_mps = mean;
        let mut setpoint = [vd / self.radius; WHEELS];
        let mut limit = [self.torque_max; WHEELS];
        // The kinematic modes know which wheels are in the air: those run on the free wheel's gain.
        let airborne = state.filter(|_| kinematic).map_or(0, airborne_wheels);
        match (self.mode, state) {
            (ControllerMode::SpeedSync, _) => {
                let speeds = rates.rate.map(|r| r.map(|w| w * self.radius));
                let s = self.sync.update(&speeds, vd);
                out.sync_flags = s.flags;
                for (sp, d) in setpoint.iter_mut().zip(s.correction_mps) {
                    *sp = (vd + d) / self.radius;
                }
            }
            (ControllerMode::SpeedKinematic | ControllerMode::SpeedKinematicLimited, Some(st)) => {
                let touching = !airborne_wheels(st) & ((1 << WHEELS) - 1);
                let rolling = self.model.rolling(
                    &RoverState::from(st),
                    vd,
                    touching,
                    self.joints.rates(),
                    self.rate_weight,
                );
                match rolling {
                    Ok(k) => setpoint = k.wheel_rates,
                    Err(_) => out.status = CommandStatus::Degraded,
                }
                if self.mode == ControllerMode::SpeedKinematicLimited {
                    let normals = torques
                        .filter(|t| is_fresh(t.header.tick, tick, self.stale_ticks))
                        .map(|t| t.normal_n)
                        .filter(|n| n.iter().all(|x| x.is_finite()));
                    match normals {
                        Some(n) => {
                            for (l, n) in limit.iter_mut().zip(n) {
                                *l = (self.limit_mu * n.max(0.0) * self.radius).min(*l);
                            }
                        }
                        None => out.status = CommandStatus::Degraded,
                    }
                }
            }
            _ => {}
        }
        let mut target = [0.0; WHEELS];
        for w in Wheel::ALL {
            let i = w.index();
            let sp = setpoint[i];
            out.wheel_setpoint_rad_s[i] = sp;
            let t = if airborne & (1 << i) != 0 {
                self.wheels[i].update_unloaded(sp, rates.rate[i], self.free_kp, -limit[i], limit[i])
            } else {
                self.wheels[i].update(sp, rates.rate[i], dt, -limit[i], limit[i])
            };
            out.correction_nm[i] = t;
            target[i] = t;
        }
        target
    }
}

/// `Normal` with a usable optimiser sample, `Degraded` (the held Mo) without.
fn normal_or_degraded(usable: Option<&Torques>) -> CommandStatus {
    if usable.is_some() {
        CommandStatus::Normal
    } else {
        CommandStatus::Degraded
    }
}

/// The contract's name of a launch file's controller mode.
fn control_mode(m: ControllerMode) -> ControlMode {
    match m {
        ControllerMode::Torque => ControlMode::Torque,
        ControllerMode::TorqueEqual => ControlMode::TorqueEqual,
        ControllerMode::Speed => ControlMode::Speed,
        ControllerMode::SpeedSync => ControlMode::SpeedSync,
        ControllerMode::SpeedKinematic => ControlMode::SpeedKinematic,
        ControllerMode::SpeedKinematicLimited => ControlMode::SpeedKinematicLimited,
        ControllerMode::Traction => ControlMode::Traction,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::Solver;

    fn cfg(mode: ControllerMode) -> LaunchConfig {
        let mut c = LaunchConfig::default();
        c.controller.mode = mode;
        c
    }

    fn state(tick: u64, speed: f64) -> State {
        State {
            header: Header {
                tick,
                ..Header::default()
            },
            contact_angle_rad: [0.0; WHEELS],
            contact_source: [ContactSource::Tactile; WHEELS],
            bogie_rad: [0.0; 2],
            fork_rad: 0.0,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            speed_mps: speed,
            valid: sensor_valid::ALL,
            rejected_wheels: 0,
            status: EstimateStatus::Valid,
            ..State::default()
        }
    }

    fn torques(tick: u64, mo: [f64; WHEELS], normals: [f64; WHEELS]) -> Torques {
        Torques {
            header: Header {
                tick,
                ..Header::default()
            },
            solver: Solver::Exact,
            status: SolveStatus::Optimal,
            torque_nm: mo,
            normal_n: normals,
            traction_n: [0.0; WHEELS],
            lateral_n: [0.0; 2],
            mu: 0.3,
            lower_bound: 0.3,
            solve_ns: 0,
            iterations: 1,
            reserved2: 0,
        }
    }

    fn finite(c: &WheelCmd) -> bool {
        c.torque_nm
            .iter()
            .chain(&c.optimal_nm)
            .chain(&c.correction_nm)
            .chain(&c.wheel_setpoint_rad_s)
            .chain([&c.mc_nm, &c.speed_error_mps])
            .all(|x| x.is_finite())
    }

    #[test]
    fn torque_command_reproduces_equation_7_exactly() {
        let mut c = cfg(ControllerMode::Torque);
        c.controller.ki = 0.0;
        c.controller.kd = 0.0;
        c.controller.kp = 3.0;
        c.controller.slew_nm_per_s = 1e9;
        c.controller.accel_mps2 = 0.0;
        let mut ctl = Controller::new(&c);
        let mo = [0.2, 0.1, 0.15, 0.12, 0.18, 0.25];
        let normals = [14.0, 9.5, 11.25, 8.0, 12.5, 17.0];
        let mut out = WheelCmd::default();
        ctl.update(
            &state(5, 0.06),
            Some(&torques(5, mo, normals)),
            5,
            0.01,
            &mut out,
        );
        let mc = 3.0 * (0.1 - 0.06);
        assert_eq!(out.mc_nm, mc);
        assert_eq!(out.status, CommandStatus::Normal);
        let n_m = normals.iter().sum::<f64>() / 6.0;
        for i in 0..WHEELS {
            assert_eq!(out.correction_nm[i], normals[i] / n_m * mc);
            assert_eq!(out.optimal_nm[i], mo[i]);
            assert_eq!(out.torque_nm[i], mo[i] + normals[i] / n_m * mc);
        }
        assert_eq!(out.mode, ControlMode::Torque);
        assert_eq!(out.header.tick, 5);
        assert!((out.speed_error_mps - 0.04).abs() < 1e-15);
    }

    #[test]
    fn the_set_point_ramps_from_the_measured_speed_when_driving_starts_or_resumes() {
        for mode in [ControllerMode::Torque, ControllerMode::Speed] {
            let c = cfg(mode);
            let a = c.controller.accel_mps2;
            let r = c.rover.wheel_radius();
            let mut ctl = Controller::new(&c);
            let mut out = WheelCmd::default();
            let drive = |ctl: &mut Controller, k: u64, v: f64, out: &mut WheelCmd| {
                ctl.set_wheel_rates(k, 0, &[v / r; WHEELS], sensor_valid::ALL);
                let t = torques(k, [0.0; WHEELS], [10.0; WHEELS]);
                ctl.update(&state(k, v), Some(&t), k, 0.01, out);
            };
            // From standstill the set-point climbs by a·dt per tick.
            for k in 0..5 {
                drive(&mut ctl, k, 0.0, &mut out);
                let want = (a * 0.01 * (k + 1) as f64).min(0.1);
                assert!((out.speed_error_mps - want).abs() < 1e-12, "{mode:?} {k}");
            }
            // Once reached it stays at the desired speed.
            for k in 5..100 {
                drive(&mut ctl, k, 0.1, &mut out);
            }
            assert!(out.speed_error_mps.abs() < 1e-12, "{mode:?}");
            // A hold, and the rover stopped: it starts again from the stop, not from 0.1.
            let held = State {
                status: EstimateStatus::Initialising,
                ..state(100, 0.0)
            };
            ctl.set_wheel_rates(100, 0, &[0.0; WHEELS], 0);
            ctl.update(&held, None, 100, 0.01, &mut out);
            assert_eq!(out.status, CommandStatus::Hold, "{mode:?}");
            drive(&mut ctl, 101, 0.0, &mut out);
            assert!(
                (out.speed_error_mps - a * 0.01).abs() < 1e-12,
                "{mode:?}: {}",
                out.speed_error_mps
            );
        }
    }

    #[test]
    fn a_driver_that_does_not_follow_winds_up_no_integrator() {
        let mut c = cfg(ControllerMode::Torque);
        c.controller.accel_mps2 = 0.0;
        let mut ctl = Controller::new(&c);
        let mut out = WheelCmd::default();
        let motors = |tick, state| shm_types::HwMotors {
            header: Header {
                tick,
                ..Header::default()
            },
            state,
            ..shm_types::HwMotors::default()
        };
        let t = |k| torques(k, [0.0; WHEELS], [10.0; WHEELS]);
        ctl.observe_driver(&motors(0, DriverState::Armed));
        ctl.update(&state(1, 0.05), Some(&t(1)), 1, 0.01, &mut out);
        let armed = ctl.velocity_pid().integral();
        assert!(armed > 0.0);
        // Braked by the driver (its safe state), or silent: a stopped rover, and no wind-up.
        ctl.observe_driver(&motors(1, DriverState::SafeBrake));
        for k in 2..50 {
            ctl.update(&state(k, 0.0), Some(&t(k)), k, 0.01, &mut out);
            assert_eq!(out.status, CommandStatus::Normal);
        }
        assert_eq!(ctl.velocity_pid().integral(), armed);
        ctl.observe_driver(&motors(49, DriverState::Armed));
        for k in 50..60 {
            ctl.update(&state(k, 0.0), Some(&t(k)), k, 0.01, &mut out);
        }
        assert!(
            ctl.velocity_pid().integral() > armed,
            "integrates again once followed"
        );
        let frozen = ctl.velocity_pid().integral();
        for k in 60..80 {
            ctl.update(&state(k, 0.0), Some(&t(k)), k, 0.01, &mut out);
        }
        assert!(
            ctl.velocity_pid().integral() - frozen < 0.1 * (frozen - armed),
            "a driver silent past its deadline is not followed"
        );
    }

    #[test]
    fn amplifiers_that_brake_on_their_watchdog_wind_up_no_integrator() {
        let mut c = cfg(ControllerMode::Torque);
        c.controller.accel_mps2 = 0.0;
        let mut ctl = Controller::new(&c);
        let mut out = WheelCmd::default();
        let t = |k| torques(k, [0.0; WHEELS], [10.0; WHEELS]);
        let sensors = |tick, overridden| shm_types::Sensors {
            header: Header {
                tick,
                ..Header::default()
            },
            valid: sensor_valid::ALL,
            amplifier_override: u32::from(overridden),
            ..shm_types::Sensors::default()
        };
        ctl.observe_sensors(&sensors(1, false));
        ctl.update(&state(1, 0.05), Some(&t(1)), 1, 0.01, &mut out);
        let before = ctl.velocity_pid().integral();
        assert!(before > 0.0);
        // The amplifiers report their watchdog's brake: the commands did not act.
        for k in 2..20 {
            ctl.observe_sensors(&sensors(k, k < 10));
            ctl.update(&state(k, 0.0), Some(&t(k)), k, 0.01, &mut out);
            if k < 10 + c.motor_driver.deadline_periods {
                assert_eq!(ctl.velocity_pid().integral(), before, "tick {k}");
            }
        }
        assert!(
            ctl.velocity_pid().integral() > before,
            "integrates once they follow"
        );
    }

    #[test]
    fn the_integral_holds_while_the_set_point_ramps() {
        let c = cfg(ControllerMode::Torque);
        let mut ctl = Controller::new(&c);
        let mut out = WheelCmd::default();
        let t = |k| torques(k, [0.0; WHEELS], [10.0; WHEELS]);
        // 0.1 m/s at 0.5 m/s²: 20 ticks of ramp, driven by the proportional term alone.
        for k in 0..19 {
            ctl.update(&state(k, 0.0), Some(&t(k)), k, 0.01, &mut out);
            assert_eq!(ctl.velocity_pid().integral(), 0.0, "tick {k}");
            assert!(out.mc_nm > 0.0);
        }
        for k in 19..25 {
            ctl.update(&state(k, 0.0), Some(&t(k)), k, 0.01, &mut out);
        }
        assert!(
            ctl.velocity_pid().integral() > 0.0,
            "integrates at the set speed"
        );
    }

    #[test]
    fn saturation_and_slew() {
        let c = cfg(ControllerMode::Torque);
        let tmax = c.rover.torque_max_nm;
        let step = c.controller.slew_nm_per_s * 0.01;
        let mut ctl = Controller::new(&c);
        let mut out = WheelCmd::default();
        let mo = [2.4, 2.4, 0.0, 0.0, -2.4, 0.0];
        let normals = [10.0; WHEELS];
        let mut prev = [0.0; WHEELS];
        for k in 0..400 {
            ctl.update(
                &state(k, 0.0),
                Some(&torques(k, mo, normals)),
                k,
                0.01,
                &mut out,
            );
            for (t, p) in out.torque_nm.iter().zip(prev) {
                assert!(t.abs() <= tmax);
                assert!((t - p).abs() <= step + 1e-12);
            }
            prev = out.torque_nm;
        }
        // Standing still with Vd = 0.1: the loop pushes, wheels 0 and 1 saturate.
        assert_eq!(out.torque_nm[0], tmax);
        assert_eq!(out.torque_nm[1], tmax);
        // The velocity loop's integral is bounded by the average wheel's saturation.
        let mean_mo = mo.iter().sum::<f64>() / 6.0;
        assert!(ctl.velocity_pid().integral() <= tmax - mean_mo + 1e-12);
    }

    #[test]
    fn anti_windup_in_the_velocity_loop_recovers_quickly() {
        let c = cfg(ControllerMode::Torque);
        let mut ctl = Controller::new(&c);
        let mut out = WheelCmd::default();
        let normals = [10.0; WHEELS];
        // Blocked for 10 s: the loop saturates.
        for k in 0..1000 {
            ctl.update(
                &state(k, 0.0),
                Some(&torques(k, [0.0; 6], normals)),
                k,
                0.01,
                &mut out,
            );
        }
        assert!(ctl.velocity_pid().integral() <= c.rover.torque_max_nm);
        // Released and overshooting: the correction falls at once instead of unwinding for
        // seconds.
        ctl.update(
            &state(1000, 0.2),
            Some(&torques(1000, [0.0; 6], normals)),
            1000,
            0.01,
            &mut out,
        );
        assert!(out.mc_nm < c.rover.torque_max_nm - 0.2);
    }

    #[test]
    fn a_degraded_rover_slows_to_its_scale_and_ramps_back() {
        for mode in [ControllerMode::Torque, ControllerMode::Traction] {
            let mut c = cfg(mode);
            c.controller.accel_mps2 = 0.5;
            let scale = c.controller.degraded_speed_scale;
            assert!(scale < 1.0);
            let vd = c.controller.speed_mps;
            let mo = [0.3; WHEELS];
            let normals = [10.0; WHEELS];
            let mut ctl = Controller::new(&c);
            let mut out = WheelCmd::default();
            let mut k = 0;
            let mut run = |ctl: &mut Controller, n: u64, t: bool, out: &mut WheelCmd| {
                let mut refs = Vec::new();
                for _ in 0..n {
                    k += 1;
                    let tq = torques(k, mo, normals);
                    ctl.update(&state(k, vd), t.then_some(&tq), k, 0.01, out);
                    refs.push(vd + out.speed_error_mps);
                }
                refs
            };
            run(&mut ctl, 50, true, &mut out);
            assert_eq!(out.speed_error_mps, 0.0, "{mode:?} at speed");
            // The optimiser goes silent: the set-point ramps down at accel_mps2 to scale·Vd.
            let down = run(&mut ctl, 50, false, &mut out);
            assert_eq!(out.status, CommandStatus::Degraded);
            assert!((down[0] - (vd - 0.005)).abs() < 1e-12, "{mode:?}: {down:?}");
            assert!((down[49] - scale * vd).abs() < 1e-12, "{mode:?}: {down:?}");
            // It returns: back up to Vd at the same rate, the velocity integral held meanwhile.
            let before = ctl.velocity_pid().integral();
            let up = run(&mut ctl, 5, true, &mut out);
            assert!(
                (up[0] - (scale * vd + 0.005)).abs() < 1e-12,
                "{mode:?}: {up:?}"
            );
            if mode == ControllerMode::Torque {
                assert_eq!(ctl.velocity_pid().integral(), before, "held while ramping");
            }
            let up = run(&mut ctl, 20, true, &mut out);
            assert_eq!(up[19], vd, "{mode:?}");
        }
    }

    #[test]
    fn short_outages_while_mo_falls_leave_no_stale_mo_in_the_command() {
        // Over a crest the optimiser's Mo falls from 0.3 to 0 in 0.4 s while every third
        // sample comes late: each return steps down from the held Mo. The rover is at Vd, so
        // nothing is to be gathered; the command follows the optimiser's Mo.
        for mode in [ControllerMode::Torque, ControllerMode::Traction] {
            let mut c = cfg(mode);
            c.controller.slew_nm_per_s = 1e9;
            c.controller.degraded_speed_scale = 1.0;
            let normals = [10.0; WHEELS];
            let mut ctl = Controller::new(&c);
            let mut out = WheelCmd::default();
            let mean = |t: &[f64; WHEELS]| t.iter().sum::<f64>() / WHEELS as f64;
            let mo_at = |k: u64| (0.3 - 0.3 * k as f64 / 40.0).max(0.0);
            for k in 0..=40 {
                let t = torques(k, [mo_at(k); WHEELS], normals);
                let sample = (k % 3 != 1).then_some(&t);
                ctl.update(&state(k, 0.1), sample, k, 0.01, &mut out);
            }
            // Within 0.3 s of the last step the stale 0.3 N·m is gone from the command.
            for k in 41..=70 {
                let t = torques(k, [0.0; WHEELS], normals);
                ctl.update(&state(k, 0.1), Some(&t), k, 0.01, &mut out);
            }
            assert!(
                mean(&out.torque_nm).abs() < 0.01,
                "{mode:?}: {:?}",
                out.torque_nm
            );
            assert!(ctl.loop_integral().abs() < 1e-9, "{mode:?}");
        }
    }

    #[test]
    fn a_hold_between_a_degraded_spell_and_the_optimisers_return_takes_over_no_bump() {
        let mut c = cfg(ControllerMode::Torque);
        c.controller.degraded_speed_scale = 1.0;
        c.controller.accel_mps2 = 0.0;
        let normals = [10.0; WHEELS];
        let mut ctl = Controller::new(&c);
        let mut out = WheelCmd::default();
        ctl.update(
            &state(1, 0.1),
            Some(&torques(1, [0.5; 6], normals)),
            1,
            0.01,
            &mut out,
        );
        // Degraded on the held Mo (mean 0.5), then the estimate drops out: a hold.
        ctl.update(&state(2, 0.1), None, 2, 0.01, &mut out);
        assert_eq!(out.status, CommandStatus::Degraded);
        let mut held = state(3, 0.0);
        held.status = EstimateStatus::Initialising;
        ctl.update(&held, None, 3, 0.01, &mut out);
        assert_eq!(out.status, CommandStatus::Hold);
        let before = ctl.velocity_pid().integral();
        // The optimiser and the estimate return together with a lower Mo: no bump of 0.3.
        ctl.update(
            &state(4, 0.1),
            Some(&torques(4, [0.2; 6], normals)),
            4,
            0.01,
            &mut out,
        );
        assert_eq!(out.status, CommandStatus::Normal);
        assert!(
            (ctl.velocity_pid().integral() - before).abs() < 0.01,
            "{before} -> {}",
            ctl.velocity_pid().integral()
        );
    }

    #[test]
    fn degraded_mode_holds_the_last_mo_on_a_slope_and_returns_bumplessly() {
        for mode in [ControllerMode::Torque, ControllerMode::Traction] {
            let mut c = cfg(mode);
            c.controller.slew_nm_per_s = 1e9;
            // The held Mo alone (the degraded slow-down has its own test).
            c.controller.degraded_speed_scale = 1.0;
            let model = RoverModel::new(&c.rover, &c.model);
            let per_g = model.mass() * model.radius() / WHEELS as f64;
            let (p0, p1) = (10f64.to_radians(), 15f64.to_radians());
            let mo = [0.5, 0.6, 0.6, 0.6, 0.6, 0.5];
            let normals = [20.0, 5.0, 5.0, 5.0, 5.0, 20.0];
            let at = |tick, pitch| State {
                pitch_rad: pitch,
                ..state(tick, 0.1)
            };
            let mean = |t: &[f64; WHEELS]| t.iter().sum::<f64>() / WHEELS as f64;
            let mut ctl = Controller::new(&c);
            let mut out = WheelCmd::default();
            ctl.update(
                &at(10, p0),
                Some(&torques(10, mo, normals)),
                10,
                0.01,
                &mut out,
            );
            assert_eq!(out.status, CommandStatus::Normal);
            let normal = out.torque_nm;
            // The optimiser goes silent: its last Mo stays, the command with it.
            ctl.update(&at(11, p0), None, 11, 0.01, &mut out);
            assert_eq!(out.status, CommandStatus::Degraded, "{mode:?}");
            assert_eq!(out.optimal_nm, mo, "{mode:?}");
            for (a, b) in out.torque_nm.iter().zip(normal) {
                assert!(
                    (a - b).abs() < 1e-9,
                    "{mode:?}: {:?} then {normal:?}",
                    out.torque_nm
                );
            }
            // The slope steepens during the outage: the held Mo follows the gravity share.
            ctl.update(&at(12, p1), None, 12, 0.01, &mut out);
            let moved = GRAVITY * (p1.sin() - p0.sin()) * per_g;
            for (a, b) in out.optimal_nm.iter().zip(mo) {
                assert!(
                    (a - b - moved).abs() < 1e-9,
                    "{mode:?}: {:?}",
                    out.optimal_nm
                );
            }
            let degraded = mean(&out.torque_nm);
            // The optimiser returns with a lower Mo: the mean command is continuous.
            let back = mo.map(|m| m + moved - 0.2);
            ctl.update(
                &at(13, p1),
                Some(&torques(13, back, normals)),
                13,
                0.01,
                &mut out,
            );
            assert_eq!(out.status, CommandStatus::Normal);
            assert!(
                (mean(&out.torque_nm) - degraded).abs() < 1e-9,
                "{mode:?}: mean {} after {degraded}",
                mean(&out.torque_nm)
            );
        }
    }

    #[test]
    fn the_optimisers_return_while_the_driver_brakes_takes_no_degraded_bump() {
        // A controller restarted while the driver brakes starts degraded on the gravity share
        // of the body's pitch (over a crest: more than the rover needs); the optimiser's first
        // sample comes before the driver re-arms. Nothing the driver follows is to be kept
        // continuous: the loop's integral stays where it was.
        for mode in [ControllerMode::Torque, ControllerMode::Traction] {
            let mut c = cfg(mode);
            c.controller.slew_nm_per_s = 1e9;
            let s = |tick| State {
                pitch_rad: 15f64.to_radians(),
                ..state(tick, 0.0)
            };
            let integral = |ctl: &Controller| match mode {
                ControllerMode::Traction => ctl.traction().velocity_pid().integral(),
                _ => ctl.velocity_pid().integral(),
            };
            let mut ctl = Controller::new(&c);
            let mut out = WheelCmd::default();
            let braked = |tick| shm_types::HwMotors {
                header: Header {
                    tick,
                    ..Default::default()
                },
                state: DriverState::SafeBrake,
                ..Default::default()
            };
            ctl.observe_driver(&braked(10));
            ctl.update(&s(10), None, 10, 0.01, &mut out);
            assert_eq!(out.status, CommandStatus::Degraded);
            ctl.observe_driver(&braked(11));
            let low = [0.25; WHEELS];
            ctl.update(
                &s(11),
                Some(&torques(11, low, [10.0; WHEELS])),
                11,
                0.01,
                &mut out,
            );
            assert_eq!(out.status, CommandStatus::Normal);
            assert_eq!(integral(&ctl), 0.0, "{mode:?}");
        }
    }

    #[test]
    fn a_controller_that_never_saw_the_optimiser_drives_on_the_gravity_share() {
        let mut c = cfg(ControllerMode::Torque);
        c.controller.slew_nm_per_s = 1e9;
        let model = RoverModel::new(&c.rover, &c.model);
        let pitch = 12f64.to_radians();
        let share = GRAVITY * pitch.sin() * model.mass() * model.radius() / WHEELS as f64;
        let mut ctl = Controller::new(&c);
        let mut out = WheelCmd::default();
        let s = State {
            pitch_rad: pitch,
            ..state(10, 0.1)
        };
        ctl.update(&s, None, 10, 0.01, &mut out);
        assert_eq!(out.status, CommandStatus::Degraded);
        for m in out.optimal_nm {
            assert!(
                (m - share).abs() < 1e-12,
                "{:?} against {share}",
                out.optimal_nm
            );
        }
    }

    #[test]
    fn stale_or_unusable_optimiser_degrades_to_equal_distribution() {
        let mut c = cfg(ControllerMode::Torque);
        c.controller.degraded_speed_scale = 1.0;
        c.controller.slew_nm_per_s = 1e9;
        let stale = c.controller.stale_ticks;
        let mo = [0.3; WHEELS];
        let normals = [20.0, 5.0, 5.0, 5.0, 5.0, 20.0];
        let mut out = WheelCmd::default();
        let cases: Vec<(Option<Torques>, bool)> = vec![
            (Some(torques(10, mo, normals)), false),
            (Some(torques(10 - (stale - 1), mo, normals)), false),
            (Some(torques(10 - stale, mo, normals)), true),
            (Some(torques(11, mo, normals)), true), // from the future
            (None, true),
            (
                Some(Torques {
                    status: SolveStatus::Degenerate,
                    ..torques(10, mo, normals)
                }),
                true,
            ),
            (
                Some(Torques {
                    status: SolveStatus::BadInput,
                    ..torques(10, mo, normals)
                }),
                true,
            ),
            (
                Some(torques(10, [f64::NAN, 0.3, 0.3, 0.3, 0.3, 0.3], normals)),
                true,
            ),
        ];
        for (t, degraded) in cases {
            let mut ctl = Controller::new(&c);
            ctl.update(&state(10, 0.05), t.as_ref(), 10, 0.01, &mut out);
            if degraded {
                assert_eq!(out.status, CommandStatus::Degraded, "{t:?}");
                assert_eq!(out.optimal_nm, [0.0; WHEELS]);
                assert_eq!(out.correction_nm, [out.mc_nm; WHEELS]);
                assert_eq!(out.torque_nm, [out.mc_nm; WHEELS]);
            } else {
                assert_eq!(out.status, CommandStatus::Normal);
                assert_eq!(out.optimal_nm, mo);
                assert!(out.correction_nm[0] > out.correction_nm[1]);
            }
            assert!(out.mc_nm > 0.0);
        }
        // Infeasible answers are still used; their negative normals split the correction equally.
        let mut ctl = Controller::new(&c);
        let t = Torques {
            status: SolveStatus::Infeasible,
            ..torques(10, mo, [-1.0, 5.0, 5.0, 5.0, 5.0, 5.0])
        };
        ctl.update(&state(10, 0.05), Some(&t), 10, 0.01, &mut out);
        assert_eq!(out.status, CommandStatus::Normal);
        assert_eq!(out.correction_nm, [out.mc_nm; WHEELS]);
    }

    #[test]
    fn airborne_wheels_get_no_torque() {
        let mut c = cfg(ControllerMode::Torque);
        c.controller.slew_nm_per_s = 1e9;
        let mo = [0.3; WHEELS];
        let normals = [20.0, 10.0, 10.0, 10.0, 10.0, 20.0];
        let lf = Wheel::LeftFront.index();
        let mut s = state(10, 0.05);
        s.contact_source[lf] = ContactSource::Held;
        let mut out = WheelCmd::default();
        for t in [Some(torques(10, mo, normals)), None] {
            let mut ctl = Controller::new(&c);
            ctl.update(&s, t.as_ref(), 10, 0.01, &mut out);
            assert_eq!(out.torque_nm[lf], 0.0);
            assert_eq!(out.optimal_nm[lf], 0.0);
            let total: f64 = out.correction_nm.iter().sum();
            assert!(
                (total - 6.0 * out.mc_nm).abs() < 1e-12,
                "the correction is kept whole"
            );
        }
        // The optimiser's normals leave nothing for the wheels on the ground: equal shares
        // among them, still none for the airborne wheel.
        let mut ctl = Controller::new(&c);
        let only_lf = std::array::from_fn(|i| if i == lf { 30.0 } else { 0.0 });
        ctl.update(&s, Some(&torques(10, mo, only_lf)), 10, 0.01, &mut out);
        assert_eq!(out.torque_nm[lf], 0.0);
        assert!(out.correction_nm[Wheel::Front.index()] > out.mc_nm);
        // Held because the array is invalid: not known to be airborne, driven as usual.
        s.valid &= !sensor_valid::tactile(lf);
        let mut ctl = Controller::new(&c);
        ctl.update(&s, Some(&torques(10, mo, normals)), 10, 0.01, &mut out);
        assert!(out.torque_nm[lf] > 0.3);
        // All wheels in the air: nothing to drive.
        let mut s = state(10, 0.05);
        s.contact_source = [ContactSource::Held; WHEELS];
        let mut ctl = Controller::new(&c);
        ctl.update(&s, Some(&torques(10, mo, normals)), 10, 0.01, &mut out);
        assert_eq!(out.torque_nm, [0.0; WHEELS]);
    }

    #[test]
    fn a_state_that_is_not_valid_holds_the_rover() {
        let mut c = cfg(ControllerMode::Torque);
        c.controller.slew_nm_per_s = 1e9;
        let mo = [0.3; WHEELS];
        let mut out = WheelCmd::default();
        for s in [
            state(10, f64::NAN),
            state(3, 0.05), // stale
            // A restarted estimator whose filters have not converged: its speed reads as
            // plausible, but nothing may drive on it.
            State {
                status: EstimateStatus::Initialising,
                ..state(10, -0.5)
            },
        ] {
            let mut ctl = Controller::new(&c);
            ctl.update(
                &s,
                Some(&torques(10, mo, [10.0; WHEELS])),
                10,
                0.01,
                &mut out,
            );
            assert_eq!(out.status, CommandStatus::Hold);
            assert_eq!(out.mc_nm, 0.0);
            assert_eq!(out.correction_nm, [0.0; WHEELS]);
            assert_eq!(out.torque_nm, [0.0; WHEELS]);
            assert_eq!(out.speed_error_mps, 0.0);
        }
        // Once the state is valid again, the command ramps up from zero at the slew limit.
        let mut c = cfg(ControllerMode::Torque);
        c.controller.slew_nm_per_s = 10.0;
        let mut ctl = Controller::new(&c);
        for k in 0..5 {
            ctl.update(
                &state(k, 0.1),
                Some(&torques(k, mo, [10.0; WHEELS])),
                k,
                0.01,
                &mut out,
            );
        }
        assert_eq!(out.status, CommandStatus::Normal);
        let held = State {
            status: EstimateStatus::Initialising,
            ..state(5, 0.1)
        };
        ctl.update(
            &held,
            Some(&torques(5, mo, [10.0; WHEELS])),
            5,
            0.01,
            &mut out,
        );
        assert_eq!(out.torque_nm, [0.0; WHEELS]);
        ctl.update(
            &state(6, 0.1),
            Some(&torques(6, mo, [10.0; WHEELS])),
            6,
            0.01,
            &mut out,
        );
        assert!(
            out.torque_nm.iter().all(|t| (t - 0.1).abs() < 1e-12),
            "{:?}",
            out.torque_nm
        );
    }

    #[test]
    fn speed_mode_drives_each_wheel_to_the_nominal_rate() {
        let c = cfg(ControllerMode::Speed);
        let r = c.rover.wheel_radius();
        let mut ctl = Controller::new(&c);
        let mut out = WheelCmd::default();
        // No wheel rates yet: no command.
        ctl.update(&state(0, 0.0), None, 0, 0.01, &mut out);
        assert_eq!(out.status, CommandStatus::Hold);
        assert_eq!(out.torque_nm, [0.0; WHEELS]);
        let mut rates = [0.1 / r; WHEELS];
        rates[Wheel::LeftFront.index()] = 0.05 / r; // slow: more torque
        rates[Wheel::Rear.index()] = 0.15 / r; // fast: less
        for k in 1..50 {
            ctl.set_wheel_rates(k, 0, &rates, sensor_valid::ALL);
            ctl.update(&state(k, 0.1), None, k, 0.01, &mut out);
        }
        assert_eq!(out.status, CommandStatus::Normal);
        assert_eq!(out.mode, ControlMode::Speed);
        assert_eq!(out.wheel_setpoint_rad_s, [0.1 / r; WHEELS]);
        assert!(out.torque_nm[Wheel::LeftFront.index()] > out.torque_nm[Wheel::Front.index()]);
        assert!(out.torque_nm[Wheel::Rear.index()] < 0.0);
        assert_eq!(out.sync_flags, 0);
        // Same saturation as the torque controller.
        assert!(
            out.torque_nm
                .iter()
                .all(|t| t.abs() <= c.rover.torque_max_nm)
        );
    }

    #[test]
    fn speed_sync_flags_a_spinning_wheel_and_brings_it_to_the_consensus() {
        let c = cfg(ControllerMode::SpeedSync);
        let r = c.rover.wheel_radius();
        let mut ctl = Controller::new(&c);
        let mut out = WheelCmd::default();
        // The rover is held back at 0.08 m/s while one wheel spins.
        let mut rates = [0.08 / r; WHEELS];
        let spin = Wheel::RightFront.index();
        rates[spin] = 0.3 / r;
        for k in 0..60 {
            ctl.set_wheel_rates(k, 0, &rates, sensor_valid::ALL);
            ctl.update(&state(k, 0.08), None, k, 0.01, &mut out);
        }
        assert_eq!(out.mode, ControlMode::SpeedSync);
        assert_eq!(out.sync_flags, 1 << spin);
        let nominal = 0.1 / r;
        assert!((out.wheel_setpoint_rad_s[spin] - 0.08 / r).abs() < 1e-3);
        for i in (0..WHEELS).filter(|&i| i != spin) {
            assert_eq!(out.wheel_setpoint_rad_s[i], nominal);
        }
        // It regains grip: the flag clears and the set-point returns to nominal.
        rates[spin] = 0.08 / r;
        for k in 60..300 {
            ctl.set_wheel_rates(k, 0, &rates, sensor_valid::ALL);
            ctl.update(&state(k, 0.08), None, k, 0.01, &mut out);
        }
        assert_eq!(out.sync_flags, 0);
        assert!((out.wheel_setpoint_rad_s[spin] - nominal).abs() < 1e-6);
    }

    #[test]
    fn stale_wheel_rates_stop_the_speed_modes() {
        let c = cfg(ControllerMode::Speed);
        let mut ctl = Controller::new(&c);
        let mut out = WheelCmd::default();
        ctl.set_wheel_rates(0, 0, &[0.0; WHEELS], sensor_valid::ALL);
        ctl.update(&state(0, 0.0), None, 0, 0.01, &mut out);
        assert_eq!(out.status, CommandStatus::Normal);
        ctl.update(&state(10, 0.0), None, 10, 0.01, &mut out);
        assert_eq!(out.status, CommandStatus::Hold);
        // Encoders invalid: the same.
        ctl.set_wheel_rates(11, 0, &[0.0; WHEELS], 0);
        ctl.update(&state(11, 0.0), None, 11, 0.01, &mut out);
        assert_eq!(out.status, CommandStatus::Hold);
    }

    #[test]
    fn nan_in_any_input_never_reaches_the_command() {
        let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        for mode in [
            ControllerMode::Torque,
            ControllerMode::Speed,
            ControllerMode::SpeedSync,
            ControllerMode::SpeedKinematic,
            ControllerMode::SpeedKinematicLimited,
            ControllerMode::TorqueEqual,
        ] {
            let mut ctl = Controller::new(&cfg(mode));
            let mut out = WheelCmd::default();
            for k in 0..60u64 {
                let b = bad[k as usize % 3];
                let mut s = state(k, 0.08);
                let mut t = torques(k, [0.2; WHEELS], [10.0; WHEELS]);
                let mut rates = [1.3; WHEELS];
                let mut dt = 0.01;
                match k % 6 {
                    0 => s.speed_mps = b,
                    1 => t.torque_nm[k as usize % WHEELS] = b,
                    2 => t.normal_n[k as usize % WHEELS] = b,
                    3 => rates[k as usize % WHEELS] = b,
                    4 => dt = b,
                    _ => {
                        s.speed_mps = b;
                        t.torque_nm = [b; WHEELS];
                        t.normal_n = [b; WHEELS];
                        rates = [b; WHEELS];
                    }
                }
                ctl.set_wheel_rates(k, 0, &rates, sensor_valid::ALL);
                ctl.update(&s, Some(&t), k, dt, &mut out);
                assert!(finite(&out), "{mode:?} tick {k}: {out:?}");
            }
        }
    }

    /// Drives `ctl` for `ticks` ticks on `state` (its tick replaced) with wheel rates `rates`.
    fn drive_kinematic(ctl: &mut Controller, st: &State, rates: f64, ticks: u64) -> WheelCmd {
        let mut out = WheelCmd::default();
        for k in 0..ticks {
            let s = State {
                header: Header {
                    tick: k,
                    ..Header::default()
                },
                ..*st
            };
            ctl.set_wheel_rates(k, 0, &[rates; WHEELS], sensor_valid::ALL);
            let t = torques(k, [0.0; WHEELS], [2.0, 10.0, 10.0, 10.0, 10.0, 10.0]);
            ctl.update(&s, Some(&t), k, 0.01, &mut out);
        }
        out
    }

    #[test]
    fn the_kinematic_modes_drive_each_wheel_to_its_rolling_rate() {
        let mut c = cfg(ControllerMode::SpeedKinematic);
        c.controller.accel_mps2 = 0.0;
        let r = c.rover.wheel_radius();
        let model = RoverModel::new(&c.rover, &c.model);
        // Level on a plane: every wheel Vd/R.
        let flat = state(0, 0.1);
        let out = drive_kinematic(&mut Controller::new(&c), &flat, 0.1 / r, 20);
        assert_eq!(out.mode, ControlMode::SpeedKinematic);
        assert_eq!(out.status, CommandStatus::Normal);
        for sp in out.wheel_setpoint_rad_s {
            assert!((sp - 0.1 / r).abs() < 1e-9, "{sp}");
        }
        // Front bogie wheels on an edge: the set-points are the rolling kinematics'.
        let mut edge = flat;
        edge.contact_angle_rad[1] = 0.5;
        edge.contact_angle_rad[3] = 0.5;
        let out = drive_kinematic(&mut Controller::new(&c), &edge, 0.1 / r, 20);
        let want = model
            .rolling(
                &RoverState::from(&edge),
                0.1,
                0x3f,
                [0.0; 3],
                c.controller.kinematic_rate_weight_m,
            )
            .unwrap();
        for (sp, w) in out.wheel_setpoint_rad_s.iter().zip(want.wheel_rates) {
            assert!((sp - w).abs() < 1e-9, "{sp} vs {w}");
        }
        assert!(out.wheel_setpoint_rad_s[1] > out.wheel_setpoint_rad_s[2]);
        // Without a valid state the kinematic modes hold.
        let mut init = flat;
        init.status = EstimateStatus::Initialising;
        let out = drive_kinematic(&mut Controller::new(&c), &init, 0.1 / r, 5);
        assert_eq!(out.status, CommandStatus::Hold);
        assert_eq!(out.torque_nm, [0.0; WHEELS]);
    }

    /// A kinematic mode's wheel in the air, the bare wheel (its inertia only) in closed loop:
    /// the largest error from its set-point over the last half of `ticks`.
    fn free_wheel_error(airborne: bool, ticks: u64) -> f64 {
        let mut c = cfg(ControllerMode::SpeedKinematic);
        c.controller.accel_mps2 = 0.0;
        let r = c.rover.wheel_radius();
        let inertia = c.rover.wheel_inertia();
        let lf = Wheel::LeftFront.index();
        let mut st = state(0, 0.1);
        if airborne {
            st.contact_source[lf] = ContactSource::Held;
        }
        let mut ctl = Controller::new(&c);
        let mut rates = [0.1 / r; WHEELS];
        rates[lf] = 0.0;
        let mut out = WheelCmd::default();
        let mut worst: f64 = 0.0;
        for k in 0..ticks {
            let s = State {
                header: Header {
                    tick: k,
                    ..Header::default()
                },
                ..st
            };
            ctl.set_wheel_rates(k, 0, &rates, sensor_valid::ALL);
            let t = torques(k, [0.0; WHEELS], [10.0; WHEELS]);
            ctl.update(&s, Some(&t), k, 0.01, &mut out);
            rates[lf] += 0.01 * out.torque_nm[lf] / inertia;
            if k >= ticks / 2 {
                worst = worst.max((rates[lf] - out.wheel_setpoint_rad_s[lf]).abs());
            }
        }
        worst
    }

    #[test]
    fn a_wheel_in_the_air_settles_on_its_rolling_rate() {
        // The tuned gains act on a loaded wheel; on the bare wheel they are unstable (kp·dt/J
        // above 2 here) and the loop cycles between the torque limits.
        assert!(free_wheel_error(false, 400) > 0.3);
        assert!(free_wheel_error(true, 400) < 1e-3);
    }

    #[test]
    fn the_limited_mode_caps_each_torque_at_mu_n_r() {
        let mut c = cfg(ControllerMode::SpeedKinematicLimited);
        c.controller.accel_mps2 = 0.0;
        c.controller.slew_nm_per_s = 1e5;
        c.controller.limit_mu = 0.5;
        let r = c.rover.wheel_radius();
        // Stalled wheels: every loop pushes to its limit, the front one (N = 2 N) to µ̂·N·R.
        let out = drive_kinematic(&mut Controller::new(&c), &state(0, 0.0), 0.0, 200);
        assert!(
            (out.torque_nm[0] - 0.5 * 2.0 * r).abs() < 1e-12,
            "{:?}",
            out.torque_nm
        );
        let cap = (0.5 * 10.0 * r).min(c.rover.torque_max_nm);
        for t in &out.torque_nm[1..] {
            assert!((t - cap).abs() < 1e-12, "{t} vs {cap}");
        }
        // The same stall without the cap.
        c.controller.mode = ControllerMode::SpeedKinematic;
        let free = drive_kinematic(&mut Controller::new(&c), &state(0, 0.0), 0.0, 200);
        assert!(free.torque_nm[0] > out.torque_nm[0] + 0.01);
    }
}
