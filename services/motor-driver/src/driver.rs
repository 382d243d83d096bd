//! The motor driver's limits and safety latch.

use rover_config::{LaunchConfig, SafeState};
use shm_types::{
    CommandStatus, DriverState, Header, HwMotors, WHEELS, WheelCmd, finite_or, is_fresh,
};

/// The last accepted command.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    tick: u64,
    origin_ns: u64,
    hold: bool,
    torque: [f64; WHEELS],
}

/// Torque limits, slew limit and the command deadline with its latched safe state.
///
/// The driver starts in its safe state (`motor_driver.safe_state`: `SafeBrake`, in which the
/// amplifiers brake and hold the wheels, or `SafeZeroTorque`) and outputs zero torque there: the
/// amplifier executes the safe state. It arms after `rearm_ticks` consecutive ticks each
/// bringing a new fresh driving command (any status but [`CommandStatus::Hold`]); the torque
/// then ramps from zero at the slew limit. Armed, it follows commands within saturation and
/// slew limits; a tick without a fresh command ([`shm_types::is_fresh`] within
/// `deadline_periods`: with the default 2, the commands of the current and the previous tick)
/// or a fresh `Hold` command latches the safe state again. A command with a non-finite torque
/// is rejected (as if it had not arrived). A tick that goes backwards (the hardware side
/// restarted) forgets every command, so an armed driver goes safe and must be re-armed.
///
/// The amplifiers' own watchdog (the simulator's) is a different rule, on this driver's output
/// rather than on the commands: they apply `motor_driver.safe_state` themselves when in lockstep
/// no output of the tick arrives within 4 × `stack.lockstep_timeout_ms`, and when in real time
/// the newest output's stamp is `deadline_periods` control periods old or older.
#[derive(Debug, Clone)]
pub struct MotorDriver {
    safe: DriverState,
    deadline: u64,
    slew: f64,
    rearm_ticks: u32,
    torque_max: f64,
    nominal_dt: f64,
    state: DriverState,
    held: Option<Held>,
    last_tick: Option<u64>,
    fresh_run: u32,
    seen_command: bool,
    missed: u64,
    safe_entries: u64,
    output: [f64; WHEELS],
}

impl MotorDriver {
    /// A driver with the launch file's `[motor_driver]` settings and `rover.torque_max_nm`, in
    /// its safe state.
    pub fn new(cfg: &LaunchConfig) -> Self {
        let m = &cfg.motor_driver;
        let safe = match m.safe_state {
            SafeState::ZeroTorque => DriverState::SafeZeroTorque,
            SafeState::Brake => DriverState::SafeBrake,
        };
        Self {
            safe,
            deadline: m.deadline_periods.max(1),
            slew: finite_or(m.slew_nm_per_s, 0.0).max(0.0),
            rearm_ticks: m.rearm_ticks,
            torque_max: finite_or(cfg.rover.torque_max_nm, 0.0).max(0.0),
            nominal_dt: finite_or(cfg.stack.control_dt(), 0.01).max(1e-6),
            state: safe,
            held: None,
            last_tick: None,
            fresh_run: 0,
            seen_command: false,
            missed: 0,
            safe_entries: 0,
            output: [0.0; WHEELS],
        }
    }

    /// The latch state.
    pub fn state(&self) -> DriverState {
        self.state
    }

    /// Ticks without a fresh command since the first command arrived (cumulative).
    pub fn missed_deadlines(&self) -> u64 {
        self.missed
    }

    /// Entries into the safe state from the armed state (cumulative).
    pub fn safe_entries(&self) -> u64 {
        self.safe_entries
    }

    /// One tick. `cmd` is the latest wheel command received (if any; the same one may be passed
    /// again), `current_tick` the tick being actuated, `dt` (s) since the previous update (a bad
    /// value falls back to the control period). Writes every field of `out`; the header's tick
    /// is `current_tick` and its origin the followed command's; the wrapper then sets `stamp_ns`
    /// and `incarnation`.
    pub fn update(
        &mut self,
        cmd: Option<&WheelCmd>,
        current_tick: u64,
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
            self.seen_command = true;
            self.held = Some(Held {
                tick: c.header.tick,
                origin_ns: c.header.origin_ns,
                hold: c.status == CommandStatus::Hold,
                torque: c.torque_nm,
            });
        }
        let fresh = self
            .held
            .filter(|h| is_fresh(h.tick, current_tick, self.deadline));
        let driving = fresh.filter(|h| !h.hold);

        self.state = if self.state == DriverState::Armed {
            if driving.is_some() {
                DriverState::Armed
            } else {
                self.safe_entries += 1;
                self.fresh_run = 0;
                self.safe
            }
        } else {
            if driving.is_some() && new.is_some() {
                self.fresh_run = self.fresh_run.saturating_add(1);
            } else {
                self.fresh_run = 0;
            }
            if driving.is_some() && self.fresh_run >= self.rearm_ticks {
                self.fresh_run = 0;
                DriverState::Armed
            } else {
                self.safe
            }
        };
        if fresh.is_none() && self.seen_command {
            self.missed += 1;
        }

        let tmax = self.torque_max;
        let mut command_tick = u64::MAX;
        let mut origin_ns = 0;
        match (self.state, driving) {
            (DriverState::Armed, Some(h)) => {
                let step = self.slew * dt;
                for (o, t) in self.output.iter_mut().zip(h.torque) {
                    *o = t.clamp(-tmax, tmax).clamp(*o - step, *o + step);
                    // −0.0 reads oddly in traces.
                    *o += 0.0;
                }
                command_tick = h.tick;
                origin_ns = h.origin_ns;
            }
            // The amplifier executes the safe state; a re-armed driver ramps up from zero.
            _ => self.output = [0.0; WHEELS],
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
            safe_entries: self.safe_entries,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::ControlMode;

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
            // The driver reads none of the controller's diagnostics.
            ..WheelCmd::default()
        }
    }

    fn hold(tick: u64) -> WheelCmd {
        WheelCmd {
            status: CommandStatus::Hold,
            ..cmd(tick, 0.0)
        }
    }

    fn cfg(safe: SafeState) -> LaunchConfig {
        let mut c = LaunchConfig::default();
        c.motor_driver.safe_state = safe;
        c
    }

    fn safe_of(safe: SafeState) -> DriverState {
        match safe {
            SafeState::ZeroTorque => DriverState::SafeZeroTorque,
            SafeState::Brake => DriverState::SafeBrake,
        }
    }

    /// Drives `d` with fresh commands until it is armed; returns the next tick.
    fn arm(d: &mut MotorDriver, from: u64, t: f64, out: &mut HwMotors) -> u64 {
        let mut k = from;
        while d.state() != DriverState::Armed {
            d.update(Some(&cmd(k, t)), k, 0.01, out);
            k += 1;
            assert!(k < from + 100, "never armed");
        }
        k
    }

    #[test]
    fn starts_in_its_safe_state_and_arms_only_after_rearm_ticks_fresh_commands() {
        for safe in [SafeState::Brake, SafeState::ZeroTorque] {
            let c = cfg(safe);
            let rearm = u64::from(c.motor_driver.rearm_ticks);
            let mut d = MotorDriver::new(&c);
            assert_eq!(d.state(), safe_of(safe));
            let mut out = HwMotors::default();
            for k in 0..5 {
                d.update(None, k, 0.01, &mut out);
                assert_eq!(out.state, safe_of(safe), "{safe:?}");
                assert_eq!(out.torque_nm, [0.0; WHEELS]);
                assert_eq!(out.command_tick, u64::MAX);
            }
            assert_eq!(out.missed_deadlines, 0, "no command yet: nothing missed");
            for k in 5..5 + rearm {
                d.update(Some(&cmd(k, 0.3)), k, 0.01, &mut out);
                let armed = k == 5 + rearm - 1;
                assert_eq!(out.state == DriverState::Armed, armed, "{safe:?} tick {k}");
            }
            assert_eq!(out.command_tick, 5 + rearm - 1);
            assert_eq!(out.torque_nm, [0.3; WHEELS]);
            assert_eq!(out.safe_entries, 0);
        }
    }

    #[test]
    fn a_restarted_driver_is_safe_from_its_first_output_however_fresh_the_command() {
        // The command stream goes on while the driver restarts: the new incarnation's first
        // outputs are its safe state, not the command and not zero-torque idling.
        let c = cfg(SafeState::Brake);
        let mut d = MotorDriver::new(&c);
        let mut out = HwMotors::default();
        d.update(Some(&cmd(500, 1.0)), 500, 0.01, &mut out);
        assert_eq!(out.state, DriverState::SafeBrake);
        assert_eq!(out.torque_nm, [0.0; WHEELS]);
    }

    #[test]
    fn saturation_and_slew() {
        let c = cfg(SafeState::Brake);
        let tmax = c.rover.torque_max_nm;
        let step = c.motor_driver.slew_nm_per_s * 0.01;
        let mut d = MotorDriver::new(&c);
        let mut out = HwMotors::default();
        let k0 = arm(&mut d, 0, 0.0, &mut out);
        let mut prev = 0.0;
        for k in k0..k0 + 20 {
            let mut m = cmd(k, 100.0);
            m.torque_nm[3] = -100.0;
            d.update(Some(&m), k, 0.01, &mut out);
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
            let mut out = HwMotors::default();
            let k0 = arm(&mut d, 0, 0.5, &mut out);
            for k in k0..10 {
                d.update(Some(&cmd(k, 0.5)), k, 0.01, &mut out);
            }
            assert_eq!(out.state, DriverState::Armed);
            // Commands stop after tick 9: the last one keeps being offered (latest-value
            // buffer), but it ages.
            let last = cmd(9, 0.5);
            let mut safe_at = None;
            for k in 10..30 {
                d.update(Some(&last), k, 0.01, &mut out);
                if out.state != DriverState::Armed && safe_at.is_none() {
                    safe_at = Some(k);
                }
            }
            let safe_at = safe_at.unwrap();
            assert_eq!(safe_at, 9 + deadline, "{safe:?}");
            assert_eq!(out.state, safe_of(safe));
            assert_eq!(out.command_tick, u64::MAX);
            assert_eq!(out.torque_nm, [0.0; WHEELS]);
            assert_eq!(out.missed_deadlines, 30 - safe_at);
            assert_eq!(out.safe_entries, 1);

            // Commands resume: latched for rearm_ticks − 1 fresh commands, armed on the last.
            for k in 30..30 + rearm {
                d.update(Some(&cmd(k, 0.5)), k, 0.01, &mut out);
                if k < 30 + rearm - 1 {
                    assert_eq!(out.state, safe_of(safe), "still latched at {k}");
                }
            }
            assert_eq!(out.state, DriverState::Armed);
            assert_eq!(out.command_tick, 30 + rearm - 1);

            // A gap during re-arming restarts the count.
            let mut d2 = d.clone();
            let base = 100;
            d2.update(None, base, 0.01, &mut out);
            d2.update(None, base + 1, 0.01, &mut out);
            d2.update(None, base + 2, 0.01, &mut out);
            assert_ne!(out.state, DriverState::Armed);
            d2.update(Some(&cmd(base + 3, 0.5)), base + 3, 0.01, &mut out);
            d2.update(None, base + 4, 0.01, &mut out);
            for k in base + 5..base + 5 + rearm - 1 {
                d2.update(Some(&cmd(k, 0.5)), k, 0.01, &mut out);
                assert_ne!(out.state, DriverState::Armed, "{k}");
            }
            d2.update(
                Some(&cmd(base + 4 + rearm, 0.5)),
                base + 4 + rearm,
                0.01,
                &mut out,
            );
            assert_eq!(out.state, DriverState::Armed);
            assert_eq!(out.safe_entries, 2);
        }
    }

    #[test]
    fn a_hold_command_is_the_safe_state_without_a_missed_deadline() {
        let c = cfg(SafeState::Brake);
        let rearm = u64::from(c.motor_driver.rearm_ticks);
        let mut d = MotorDriver::new(&c);
        let mut out = HwMotors::default();
        // Holds from the start keep it safe however long they last.
        for k in 0..20 {
            d.update(Some(&hold(k)), k, 0.01, &mut out);
            assert_eq!(out.state, DriverState::SafeBrake, "tick {k}");
        }
        let k0 = arm(&mut d, 20, 0.4, &mut out);
        assert_eq!(k0, 20 + rearm);
        // A hold while armed: safe at once, zero torque, nothing missed.
        d.update(Some(&hold(k0)), k0, 0.01, &mut out);
        assert_eq!(out.state, DriverState::SafeBrake);
        assert_eq!(out.torque_nm, [0.0; WHEELS]);
        assert_eq!(out.missed_deadlines, 0);
        assert_eq!(out.safe_entries, 1);
        // Holds interleaved with driving commands never re-arm it.
        for k in k0 + 1..k0 + 20 {
            let c = if k % 2 == 0 { hold(k) } else { cmd(k, 0.4) };
            d.update(Some(&c), k, 0.01, &mut out);
            assert_eq!(out.state, DriverState::SafeBrake, "tick {k}");
        }
    }

    #[test]
    fn one_late_command_is_tolerated_within_the_deadline() {
        let c = cfg(SafeState::Brake);
        assert!(c.motor_driver.deadline_periods >= 2);
        let mut d = MotorDriver::new(&c);
        let mut out = HwMotors::default();
        let k = arm(&mut d, 0, 0.4, &mut out);
        d.update(Some(&cmd(k - 1, 0.4)), k, 0.01, &mut out); // tick k's command is late
        assert_eq!(out.state, DriverState::Armed);
        assert_eq!(out.command_tick, k - 1);
        assert_eq!(out.missed_deadlines, 0);
        d.update(Some(&cmd(k + 1, 0.4)), k + 1, 0.01, &mut out);
        assert_eq!(out.state, DriverState::Armed);
    }

    #[test]
    fn bad_commands_never_reach_the_motors() {
        let mut d = MotorDriver::new(&cfg(SafeState::Brake));
        let mut out = HwMotors::default();
        let k0 = arm(&mut d, 0, 0.2, &mut out);
        for k in k0..k0 + 2 {
            let mut m = cmd(k, 0.2);
            m.torque_nm[k as usize % WHEELS] = f64::NAN;
            d.update(Some(&m), k, f64::NAN, &mut out);
            assert!(out.torque_nm.iter().all(|t| t.is_finite()));
        }
        // Rejected commands age the held one: safe state, zero torque.
        assert_eq!(out.state, DriverState::SafeBrake);
        assert_eq!(out.torque_nm, [0.0; WHEELS]);
        // Commands from the future are not accepted.
        let mut d = MotorDriver::new(&cfg(SafeState::Brake));
        for k in 0..5 {
            d.update(Some(&cmd(7 + k, 0.2)), 3 + k, 0.01, &mut out);
        }
        assert_eq!(out.state, DriverState::SafeBrake);
        assert_eq!(out.command_tick, u64::MAX);
    }

    #[test]
    fn nan_in_any_input_never_reaches_an_output() {
        let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300];
        for safe in [SafeState::ZeroTorque, SafeState::Brake] {
            let mut d = MotorDriver::new(&cfg(safe));
            let mut out = HwMotors::default();
            for k in 0..200u64 {
                let b = bad[k as usize % bad.len()];
                let mut m = cmd(k, 0.3);
                let mut dt = 0.01;
                match k % 7 {
                    0 => m.torque_nm[k as usize % WHEELS] = b,
                    2 => dt = b,
                    3 => {
                        m.torque_nm = [b; WHEELS];
                        dt = b;
                    }
                    _ => {}
                }
                let c = (k % 11 != 0).then_some(&m);
                d.update(c, k, dt, &mut out);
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
        let mut out = HwMotors::default();
        let k0 = arm(&mut d, 100, 0.2, &mut out);
        for k in k0..110 {
            d.update(Some(&cmd(k, 0.2)), k, 0.01, &mut out);
        }
        d.update(Some(&cmd(109, 0.2)), 0, 0.01, &mut out);
        assert_eq!(out.state, DriverState::SafeZeroTorque);
        // New commands of the new tick count re-arm it.
        arm(&mut d, 1, 0.2, &mut out);
    }
}
