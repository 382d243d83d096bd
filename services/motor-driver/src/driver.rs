//! The motor driver's limits and safety latch.

use rover_config::{LaunchConfig, SafeState};
use shm_types::{DriverState, Header, HwMotors, WHEELS, WheelCmd};

/// Whether a command of tick `cmd_tick` is fresh at tick `now`: not from the future and less
/// than `deadline_periods` ticks old. With the default 2, the commands of the current and the
/// previous tick are fresh; the second tick in a row without a new command is the safe state.
/// The simulator's actuator model should apply the same rule.
pub fn command_is_fresh(cmd_tick: u64, now: u64, deadline_periods: u64) -> bool {
    cmd_tick <= now && now - cmd_tick < deadline_periods.max(1)
}

/// An [`HwMotors`] sample with zero torques, `Idle`, no command.
pub fn blank_motors() -> HwMotors {
    HwMotors {
        command_tick: u64::MAX,
        ..HwMotors::default()
    }
}

/// The last accepted command.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    tick: u64,
    origin_ns: u64,
    torque: [f64; WHEELS],
}

/// Torque limits, slew limit and the command deadline with its latched safe state.
///
/// States: `Idle` (zero torque) until the first fresh command, then `Armed` (following commands
/// within saturation and slew limits). A tick without a fresh command ([`command_is_fresh`]) in
/// `Armed` latches the safe state (`SafeZeroTorque`: zero at once; `SafeBrake`: `−k·ω` per wheel,
/// saturated, zero for a wheel whose rate is unknown; k is `brake_gain` capped at the stability
/// bound [`deadbeat_brake_gain`]). The latch releases only after
/// `rearm_ticks` consecutive ticks each bringing a new fresh command; the torque then ramps from
/// the safe output at the slew limit. A command with a non-finite torque is rejected (as if it
/// had not arrived). A tick that goes backwards (the hardware side restarted) forgets every
/// command, so an armed driver goes safe and must be re-armed.
#[derive(Debug, Clone)]
pub struct MotorDriver {
    safe_state: SafeState,
    deadline: u64,
    slew: f64,
    rearm_ticks: u32,
    brake_gain: f64,
    torque_max: f64,
    nominal_dt: f64,
    state: DriverState,
    held: Option<Held>,
    last_tick: Option<u64>,
    fresh_run: u32,
    missed: u64,
    output: [f64; WHEELS],
}

fn finite_or(x: f64, d: f64) -> f64 {
    if x.is_finite() { x } else { d }
}

/// The largest brake gain used (N·m per rad/s): `0.5·J/dt`, which halves a rolling rover's
/// speed every control period; J is the inertia one wheel sees when all six roll together
/// ([`rover_config::Rover::rolling_inertia_per_wheel`]).
///
/// Why a cap: the brake torque is computed from the wheel rate once per tick and held for the
/// whole period. A sampled viscous brake `−k·ω` with `k·dt/J > 2` overshoots more each tick:
/// the wheels end up reversing at full torque every period instead of stopping (with the default
/// rover, 13.9 kg, R = 0.075 m at 100 Hz, `J/dt` ≈ 1.5 N·m·s/rad, below the default `brake_gain`
/// of 5). Half the one-period (deadbeat) gain keeps a margin of four on the inertia, e.g. for a
/// wheel carrying less than its share, and does not turn encoder quantisation into a limit cycle.
pub fn deadbeat_brake_gain(cfg: &LaunchConfig) -> f64 {
    let k = 0.5 * cfg.rover.rolling_inertia_per_wheel() / cfg.stack.control_dt();
    if k.is_finite() && k > 0.0 { k } else { 0.0 }
}

impl MotorDriver {
    /// A driver with the launch file's `[motor_driver]` settings and `rover.torque_max_nm`.
    pub fn new(cfg: &LaunchConfig) -> Self {
        let m = &cfg.motor_driver;
        Self {
            safe_state: m.safe_state,
            deadline: m.deadline_periods.max(1),
            slew: finite_or(m.slew_nm_per_s, 0.0).max(0.0),
            rearm_ticks: m.rearm_ticks,
            brake_gain: finite_or(m.brake_gain, 0.0)
                .max(0.0)
                .min(deadbeat_brake_gain(cfg)),
            torque_max: finite_or(cfg.rover.torque_max_nm, 0.0).max(0.0),
            nominal_dt: finite_or(cfg.stack.control_dt(), 0.01).max(1e-6),
            state: DriverState::Idle,
            held: None,
            last_tick: None,
            fresh_run: 0,
            missed: 0,
            output: [0.0; WHEELS],
        }
    }

    /// The latch state.
    pub fn state(&self) -> DriverState {
        self.state
    }

    /// The brake gain in use: `motor_driver.brake_gain`, capped at [`deadbeat_brake_gain`].
    pub fn brake_gain(&self) -> f64 {
        self.brake_gain
    }

    /// Ticks without a fresh command since the first one (cumulative).
    pub fn missed_deadlines(&self) -> u64 {
        self.missed
    }

    /// One tick. `cmd` is the latest wheel command received (if any; the same one may be passed
    /// again), `current_tick` the tick being actuated, `wheel_rates` the wheel rates (rad/s) for
    /// the brake (`None` or a non-finite entry: that wheel is not braked), `dt` (s) since the
    /// previous update (a bad value falls back to the control period). Writes every field of
    /// `out`; the header's tick is `current_tick` and its origin the followed command's; the
    /// wrapper then sets `stamp_ns` and `incarnation`.
    pub fn update(
        &mut self,
        cmd: Option<&WheelCmd>,
        current_tick: u64,
        wheel_rates: Option<[f64; WHEELS]>,
        dt: f64,
        out: &mut HwMotors,
    ) {
        let dt = if dt.is_finite() && dt > 0.0 {
            dt
        } else {
            self.nominal_dt
        };
        if self.last_tick.is_some_and(|t| current_tick < t) {
            self.held = None;
        }
        self.last_tick = Some(current_tick);

        // Accept a new command: finite, not from the future, newer than the one held.
        let new = cmd.filter(|c| {
            c.header.tick <= current_tick
                && c.torque_nm.iter().all(|t| t.is_finite())
                && self.held.is_none_or(|h| c.header.tick > h.tick)
        });
        if let Some(c) = new {
            self.held = Some(Held {
                tick: c.header.tick,
                origin_ns: c.header.origin_ns,
                torque: c.torque_nm,
            });
        }
        let fresh = self
            .held
            .filter(|h| command_is_fresh(h.tick, current_tick, self.deadline));
        let safe = match self.safe_state {
            SafeState::ZeroTorque => DriverState::SafeZeroTorque,
            SafeState::Brake => DriverState::SafeBrake,
        };

        self.state = match (self.state, fresh) {
            (DriverState::Idle, None) => DriverState::Idle,
            (DriverState::Idle, Some(_)) => DriverState::Armed,
            (DriverState::Armed, Some(_)) => DriverState::Armed,
            (DriverState::Armed, None) => {
                self.fresh_run = 0;
                safe
            }
            (DriverState::SafeZeroTorque | DriverState::SafeBrake, f) => {
                if f.is_some() && new.is_some() {
                    self.fresh_run = self.fresh_run.saturating_add(1);
                } else {
                    self.fresh_run = 0;
                }
                if self.fresh_run >= self.rearm_ticks && f.is_some() {
                    self.fresh_run = 0;
                    DriverState::Armed
                } else {
                    safe
                }
            }
        };
        if fresh.is_none() && self.state != DriverState::Idle {
            self.missed += 1;
        }

        let tmax = self.torque_max;
        let mut command_tick = u64::MAX;
        let mut origin_ns = 0;
        match (self.state, fresh) {
            (DriverState::Armed, Some(h)) => {
                let step = self.slew * dt;
                for (o, t) in self.output.iter_mut().zip(h.torque) {
                    *o = t.clamp(-tmax, tmax).clamp(*o - step, *o + step);
                }
                command_tick = h.tick;
                origin_ns = h.origin_ns;
            }
            (DriverState::SafeBrake, _) => {
                let rates = wheel_rates.unwrap_or([f64::NAN; WHEELS]);
                for (o, w) in self.output.iter_mut().zip(rates) {
                    *o = if w.is_finite() {
                        (-self.brake_gain * w).clamp(-tmax, tmax)
                    } else {
                        0.0
                    };
                }
            }
            _ => self.output = [0.0; WHEELS],
        }
        for o in &mut self.output {
            // Non-finite cannot happen with the checks above; −0.0 reads oddly in traces.
            *o = if o.is_finite() { *o + 0.0 } else { 0.0 };
        }

        *out = HwMotors {
            header: Header {
                tick: current_tick,
                stamp_ns: 0,
                origin_ns,
                incarnation: 0,
            },
            state: self.state,
            reserved: 0,
            torque_nm: self.output,
            command_tick,
            missed_deadlines: self.missed,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{CommandStatus, ControlMode};

    fn cmd(tick: u64, t: f64) -> WheelCmd {
        WheelCmd {
            header: Header {
                tick,
                ..Header::default()
            },
            mode: ControlMode::Torque,
            status: CommandStatus::Normal,
            torque_nm: [t; WHEELS],
            optimal_nm: [0.0; WHEELS],
            correction_nm: [0.0; WHEELS],
            mc_nm: 0.0,
            speed_error_mps: 0.0,
            wheel_setpoint_rad_s: [0.0; WHEELS],
            sync_flags: 0,
            reserved2: 0,
        }
    }

    fn cfg(safe: SafeState) -> LaunchConfig {
        let mut c = LaunchConfig::default();
        c.motor_driver.safe_state = safe;
        c
    }

    #[test]
    fn idle_until_the_first_command_then_armed() {
        let mut d = MotorDriver::new(&cfg(SafeState::Brake));
        let mut out = blank_motors();
        for k in 0..5 {
            d.update(None, k, Some([1.0; WHEELS]), 0.01, &mut out);
            assert_eq!(out.state, DriverState::Idle);
            assert_eq!(out.torque_nm, [0.0; WHEELS]);
            assert_eq!(out.command_tick, u64::MAX);
        }
        assert_eq!(out.missed_deadlines, 0);
        d.update(Some(&cmd(5, 0.3)), 5, None, 0.01, &mut out);
        assert_eq!(out.state, DriverState::Armed);
        assert_eq!(out.command_tick, 5);
        assert_eq!(out.torque_nm, [0.3; WHEELS]);
    }

    #[test]
    fn saturation_and_slew() {
        let c = cfg(SafeState::Brake);
        let tmax = c.rover.torque_max_nm;
        let step = c.motor_driver.slew_nm_per_s * 0.01;
        let mut d = MotorDriver::new(&c);
        let mut out = blank_motors();
        let mut prev = 0.0;
        for k in 0..20 {
            let mut m = cmd(k, 100.0);
            m.torque_nm[3] = -100.0;
            d.update(Some(&m), k, None, 0.01, &mut out);
            assert!((out.torque_nm[0] - prev).abs() <= step + 1e-12);
            assert!(out.torque_nm.iter().all(|t| t.abs() <= tmax));
            prev = out.torque_nm[0];
        }
        assert_eq!(out.torque_nm[0], tmax);
        assert_eq!(out.torque_nm[3], -tmax);
    }

    #[test]
    fn safe_state_when_commands_stop_latched_and_rearmed() {
        for safe in [SafeState::ZeroTorque, SafeState::Brake] {
            let c = cfg(safe);
            let deadline = c.motor_driver.deadline_periods;
            let rearm = u64::from(c.motor_driver.rearm_ticks);
            let mut d = MotorDriver::new(&c);
            let mut out = blank_motors();
            let rates = Some([2.0; WHEELS]);
            for k in 0..10 {
                d.update(Some(&cmd(k, 0.5)), k, rates, 0.01, &mut out);
            }
            assert_eq!(out.state, DriverState::Armed);
            // Commands stop after tick 9: the last one keeps being offered (latest-value
            // buffer), but it ages.
            let last = cmd(9, 0.5);
            let mut safe_at = None;
            for k in 10..30 {
                d.update(Some(&last), k, rates, 0.01, &mut out);
                if out.state != DriverState::Armed && safe_at.is_none() {
                    safe_at = Some(k);
                }
            }
            let safe_at = safe_at.unwrap();
            assert_eq!(safe_at, 9 + deadline, "{safe:?}");
            let expect_state = match safe {
                SafeState::ZeroTorque => DriverState::SafeZeroTorque,
                SafeState::Brake => DriverState::SafeBrake,
            };
            assert_eq!(out.state, expect_state);
            assert_eq!(out.command_tick, u64::MAX);
            match safe {
                SafeState::ZeroTorque => assert_eq!(out.torque_nm, [0.0; WHEELS]),
                SafeState::Brake => {
                    let k = c.motor_driver.brake_gain.min(deadbeat_brake_gain(&c));
                    assert_eq!(k, d.brake_gain());
                    let b = (-k * 2.0).max(-c.rover.torque_max_nm);
                    assert_eq!(out.torque_nm, [b; WHEELS]);
                }
            }
            assert_eq!(out.missed_deadlines, 30 - safe_at);

            // Commands resume: latched for rearm_ticks − 1 fresh commands, armed on the last.
            for k in 30..30 + rearm {
                d.update(Some(&cmd(k, 0.5)), k, rates, 0.01, &mut out);
                if k < 30 + rearm - 1 {
                    assert_eq!(out.state, expect_state, "still latched at {k}");
                }
            }
            assert_eq!(out.state, DriverState::Armed);
            assert_eq!(out.command_tick, 30 + rearm - 1);

            // A gap during re-arming restarts the count.
            let mut d2 = d.clone();
            let base = 100;
            d2.update(None, base, rates, 0.01, &mut out);
            d2.update(None, base + 1, rates, 0.01, &mut out);
            d2.update(None, base + 2, rates, 0.01, &mut out);
            assert_ne!(out.state, DriverState::Armed);
            d2.update(Some(&cmd(base + 3, 0.5)), base + 3, rates, 0.01, &mut out);
            d2.update(None, base + 4, rates, 0.01, &mut out);
            for k in base + 5..base + 5 + rearm - 1 {
                d2.update(Some(&cmd(k, 0.5)), k, rates, 0.01, &mut out);
                assert_ne!(out.state, DriverState::Armed, "{k}");
            }
            d2.update(
                Some(&cmd(base + 4 + rearm, 0.5)),
                base + 4 + rearm,
                rates,
                0.01,
                &mut out,
            );
            assert_eq!(out.state, DriverState::Armed);
        }
    }

    #[test]
    fn one_late_command_is_tolerated_within_the_deadline() {
        let c = cfg(SafeState::Brake);
        assert!(c.motor_driver.deadline_periods >= 2);
        let mut d = MotorDriver::new(&c);
        let mut out = blank_motors();
        for k in 0..5 {
            d.update(Some(&cmd(k, 0.4)), k, None, 0.01, &mut out);
        }
        d.update(Some(&cmd(4, 0.4)), 5, None, 0.01, &mut out); // tick 5's command is late
        assert_eq!(out.state, DriverState::Armed);
        assert_eq!(out.command_tick, 4);
        assert_eq!(out.missed_deadlines, 0);
        d.update(Some(&cmd(6, 0.4)), 6, None, 0.01, &mut out);
        assert_eq!(out.state, DriverState::Armed);
    }

    #[test]
    fn bad_commands_and_rates_never_reach_the_motors() {
        let mut d = MotorDriver::new(&cfg(SafeState::Brake));
        let mut out = blank_motors();
        for k in 0..3 {
            d.update(Some(&cmd(k, 0.2)), k, None, 0.01, &mut out);
        }
        for k in 3..5 {
            let mut m = cmd(k, 0.2);
            m.torque_nm[k as usize] = f64::NAN;
            d.update(Some(&m), k, Some([f64::NAN; WHEELS]), f64::NAN, &mut out);
            assert!(out.torque_nm.iter().all(|t| t.is_finite()));
        }
        // Rejected commands age the held one: safe state, braking only wheels with a known rate.
        assert_ne!(out.state, DriverState::Armed);
        let mut rates = [f64::INFINITY; WHEELS];
        rates[1] = 1.0;
        d.update(None, 5, Some(rates), 0.01, &mut out);
        assert_eq!(out.torque_nm[0], 0.0);
        assert!(out.torque_nm[1] < 0.0);
        assert!(out.torque_nm.iter().all(|t| t.is_finite()));
        // Commands from the future are not accepted.
        let mut d = MotorDriver::new(&cfg(SafeState::Brake));
        d.update(Some(&cmd(7, 0.2)), 3, None, 0.01, &mut out);
        assert_eq!(out.state, DriverState::Idle);
    }

    #[test]
    fn nan_in_any_input_never_reaches_an_output() {
        let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300];
        for safe in [SafeState::ZeroTorque, SafeState::Brake] {
            let mut d = MotorDriver::new(&cfg(safe));
            let mut out = blank_motors();
            for k in 0..200u64 {
                let b = bad[k as usize % bad.len()];
                let mut m = cmd(k, 0.3);
                let mut rates = Some([1.0; WHEELS]);
                let mut dt = 0.01;
                match k % 7 {
                    0 => m.torque_nm[k as usize % WHEELS] = b,
                    1 => rates = Some([b; WHEELS]),
                    2 => dt = b,
                    3 => {
                        m.torque_nm = [b; WHEELS];
                        rates = None;
                        dt = b;
                    }
                    _ => {}
                }
                let c = (k % 11 != 0).then_some(&m);
                d.update(c, k, rates, dt, &mut out);
                assert!(
                    out.torque_nm
                        .iter()
                        .all(|t| t.is_finite() && t.abs() <= 2.5),
                    "{safe:?} tick {k}: {out:?}"
                );
            }
        }
    }

    #[test]
    fn tick_going_backwards_drops_to_the_safe_state() {
        let mut d = MotorDriver::new(&cfg(SafeState::ZeroTorque));
        let mut out = blank_motors();
        for k in 100..110 {
            d.update(Some(&cmd(k, 0.2)), k, None, 0.01, &mut out);
        }
        d.update(Some(&cmd(109, 0.2)), 0, None, 0.01, &mut out);
        assert_eq!(out.state, DriverState::SafeZeroTorque);
        // New commands of the new tick count re-arm it.
        for k in 1..=3 {
            d.update(Some(&cmd(k, 0.2)), k, None, 0.01, &mut out);
        }
        assert_eq!(out.state, DriverState::Armed);
    }
}
