//! The run's log as `foxglove.Log` messages: the launcher's entries (`rover/log`) as they come,
//! and the events the samples show, each once, when it happens: the motor driver's safe-state
//! latches and releases, the controller's degraded and holding spells, the estimator's readiness
//! warning, the simulator's end of the run. A new incarnation of a producer starts its story
//! afresh.

use shm_types::{
    CommandStatus, DriverState, EstimateStatus, HwMotors, LogEntry, LogLevel, Process, RunEnd,
    SimTruth, State, WheelCmd,
};

use crate::messages::{Log, Time};

const INFO: u8 = 2;
const WARNING: u8 = 3;
const ERROR: u8 = 4;

/// A log message from `name` at `stamp`.
fn log(stamp: Time, level: u8, name: &str, message: String) -> Log {
    Log {
        timestamp: stamp,
        level,
        message,
        name: name.into(),
        file: String::new(),
        line: 0,
    }
}

/// A launcher entry as a `foxglove.Log`.
pub fn entry(e: &LogEntry, stamp: Time) -> Log {
    let level = match e.level {
        LogLevel::Info => INFO,
        LogLevel::Warning => WARNING,
        LogLevel::Error => ERROR,
    };
    log(stamp, level, e.subject(), e.text().to_string())
}

/// What the event watch remembers of each producer.
#[derive(Debug, Default)]
pub struct Events {
    /// The motor driver's (incarnation, state, tick it entered the state).
    driver: Option<(u64, DriverState, u64)>,
    /// The controller's (incarnation, status, tick it entered the status).
    controller: Option<(u64, CommandStatus, u64)>,
    /// The estimator's (incarnation, whether its readiness warning of this spell was told).
    estimator: Option<(u64, bool)>,
    /// Whether the end of the run has been told.
    ended: bool,
}

fn driver_state(s: DriverState) -> &'static str {
    match s {
        DriverState::SafeBrake => "safe state (brakes on)",
        DriverState::SafeZeroTorque => "safe state (zero torque)",
        DriverState::Armed => "armed",
    }
}

impl Events {
    /// The motor driver's transitions: a new incarnation's first state, every latch into a
    /// safe state and every release.
    pub fn motors(&mut self, m: &HwMotors, stamp: Time) -> Option<Log> {
        let (inc, tick) = (m.header.incarnation, m.header.tick);
        let name = Process::MotorDriver.name();
        let msg = match self.driver {
            Some((i, s, _)) if i == inc && s == m.state => return None,
            Some((i, s, since)) if i == inc => {
                let held = tick.saturating_sub(since);
                if m.state.is_safe() {
                    let text = format!(
                        "tick {tick}: {} latched after {held} armed ticks \
                         ({} missed deadlines so far)",
                        driver_state(m.state),
                        m.missed_deadlines
                    );
                    Some(log(stamp, WARNING, name, text))
                } else {
                    let text = format!(
                        "tick {tick}: armed after {held} ticks in {}",
                        driver_state(s)
                    );
                    Some(log(stamp, INFO, name, text))
                }
            }
            _ => {
                let text = format!(
                    "tick {tick}: incarnation {} (pid {}) starts {}",
                    inc & 0xffff_ffff,
                    inc >> 32,
                    driver_state(m.state)
                );
                Some(log(stamp, INFO, name, text))
            }
        };
        self.driver = Some((inc, m.state, tick));
        msg
    }

    /// The controller's spells of degraded commands (the optimiser's output unusable) and of
    /// holding (no valid, fresh state), each told when it begins and when it ends.
    pub fn wheel_cmd(&mut self, c: &WheelCmd, stamp: Time) -> Option<Log> {
        let (inc, tick) = (c.header.incarnation, c.header.tick);
        let name = Process::Controller.name();
        let prev = self.controller.filter(|p| p.0 == inc);
        self.controller = match prev {
            Some((_, s, since)) if s == c.status => Some((inc, s, since)),
            _ => Some((inc, c.status, tick)),
        };
        let (_, was, since) = prev?;
        if was == c.status {
            return None;
        }
        let spell = tick.saturating_sub(since);
        let text = match (was, c.status) {
            (_, CommandStatus::Degraded) => {
                format!(
                    "tick {tick}: degraded: the optimiser's torques are stale or unusable, holding its last ones"
                )
            }
            (_, CommandStatus::Hold) => {
                format!("tick {tick}: holding: no valid, fresh state estimate")
            }
            (CommandStatus::Degraded, _) => {
                format!("tick {tick}: normal again after {spell} degraded ticks")
            }
            _ => format!("tick {tick}: driving after {spell} ticks of holding"),
        };
        let level = if c.status == CommandStatus::Normal {
            INFO
        } else {
            WARNING
        };
        Some(log(stamp, level, name, text))
    }

    /// The estimator's readiness warning, once per spell without a valid estimate: which
    /// criterion fails and its value; and when the estimate becomes valid after a warning.
    pub fn state(&mut self, s: &State, stamp: Time) -> Option<Log> {
        let inc = s.header.incarnation;
        let told = self.estimator.filter(|e| e.0 == inc).is_some_and(|e| e.1);
        let name = Process::Estimator.name();
        let tick = s.header.tick;
        let (now, msg) = match (told, s.ready_warning != 0, s.status) {
            (false, true, _) => (true, Some(log(stamp, WARNING, name, s.not_ready_text()))),
            (true, _, EstimateStatus::Valid) => (
                false,
                Some(log(stamp, INFO, name, format!("tick {tick}: state valid"))),
            ),
            (t, _, _) => (t, None),
        };
        self.estimator = Some((inc, now));
        msg
    }

    /// The simulator's end of the run, once.
    pub fn truth(&mut self, t: &SimTruth, stamp: Time) -> Option<Log> {
        if self.ended || t.end == RunEnd::Running {
            return None;
        }
        self.ended = true;
        let (level, what) = match t.end {
            RunEnd::Finished => (INFO, "finished: the distance is driven"),
            RunEnd::TimeLimit => (WARNING, "time limit: stack.duration_s ran out"),
            _ => (ERROR, "fell off: the rover left the terrain"),
        };
        let text = format!(
            "tick {}: {what} ({:.3} m in {:.2} s, slip {:.4} m)",
            t.header.tick,
            t.distance_m,
            t.time_s,
            t.wheel_slip_total_m.iter().sum::<f64>()
        );
        Some(log(stamp, level, Process::Simulator.name(), text))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::Header;

    fn motors(inc: u64, tick: u64, state: DriverState) -> HwMotors {
        HwMotors {
            header: Header {
                tick,
                incarnation: inc,
                ..Header::default()
            },
            state,
            ..HwMotors::default()
        }
    }

    #[test]
    fn the_driver_is_told_once_per_transition_and_afresh_per_incarnation() {
        let mut e = Events::default();
        let t = Time::from_ns(0);
        let logs: Vec<_> = [
            (1, 0, DriverState::SafeBrake),
            (1, 1, DriverState::SafeBrake),
            (1, 5, DriverState::Armed),
            (1, 6, DriverState::Armed),
            (1, 9, DriverState::SafeBrake),
            (2, 10, DriverState::SafeBrake),
        ]
        .into_iter()
        .filter_map(|(i, k, s)| e.motors(&motors(i, k, s), t))
        .collect();
        let levels: Vec<_> = logs.iter().map(|l| l.level).collect();
        assert_eq!(levels, [INFO, INFO, WARNING, INFO], "{logs:?}");
        assert!(
            logs[2].message.contains("latched after 4 armed ticks"),
            "{}",
            logs[2].message
        );
        assert!(logs[3].message.contains("incarnation 2"));
        assert!(logs.iter().all(|l| l.name == "motor-driver"));
    }

    #[test]
    fn a_degraded_spell_is_told_when_it_begins_and_ends() {
        let mut e = Events::default();
        let t = Time::from_ns(0);
        let cmd = |tick, status| WheelCmd {
            header: Header {
                tick,
                incarnation: 7,
                ..Header::default()
            },
            status,
            ..WheelCmd::default()
        };
        let logs: Vec<_> = [
            (0, CommandStatus::Normal),
            (3, CommandStatus::Degraded),
            (4, CommandStatus::Degraded),
            (8, CommandStatus::Normal),
        ]
        .into_iter()
        .filter_map(|(k, s)| e.wheel_cmd(&cmd(k, s), t))
        .collect();
        assert_eq!(logs.len(), 2);
        assert_eq!(logs[0].level, WARNING);
        assert!(
            logs[1].message.contains("after 5 degraded ticks"),
            "{}",
            logs[1].message
        );
    }

    #[test]
    fn a_readiness_warning_is_told_once_per_spell_with_its_criterion() {
        let mut ev = Events::default();
        let state = |tick, warn: bool, valid: bool| State {
            header: Header {
                tick,
                incarnation: 5,
                ..Header::default()
            },
            status: if valid {
                EstimateStatus::Valid
            } else {
                EstimateStatus::Initialising
            },
            not_ready: if valid {
                shm_types::NotReady::None
            } else {
                shm_types::NotReady::Spread
            },
            not_ready_value: if valid { 0.0 } else { 0.31 },
            not_ready_s: 0.01 * tick as f64,
            ready_warning: u32::from(warn),
            ..State::default()
        };
        let logs: Vec<Log> = [(50, false, false), (101, true, false), (102, true, false)]
            .into_iter()
            .chain([(150, false, true), (151, false, true)])
            .filter_map(|(t, w, v)| ev.state(&state(t, w, v), Time::from_ns(0)))
            .collect();
        assert_eq!(logs.len(), 2, "{logs:?}");
        assert_eq!(logs[0].level, WARNING);
        assert!(
            logs[0].message.contains("specific force spread") && logs[0].message.contains("0.3100"),
            "{}",
            logs[0].message
        );
        assert!(logs[1].message.contains("state valid"));
    }

    #[test]
    fn the_end_of_the_run_is_told_once() {
        let mut e = Events::default();
        let t = Time::from_ns(0);
        let mut truth = SimTruth::default();
        assert!(e.truth(&truth, t).is_none());
        truth.end = RunEnd::FellOff;
        assert_eq!(e.truth(&truth, t).map(|l| l.level), Some(ERROR));
        assert!(e.truth(&truth, t).is_none());
    }

    #[test]
    fn launcher_entries_keep_level_subject_and_text() {
        let entry_in = LogEntry::new(
            Header::default(),
            LogLevel::Warning,
            "controller",
            "exited (signal 9)",
        );
        let l = entry(&entry_in, Time::from_ns(1_500_000_000));
        assert_eq!(
            (l.level, l.name.as_str(), l.message.as_str()),
            (WARNING, "controller", "exited (signal 9)")
        );
        assert_eq!((l.timestamp.sec, l.timestamp.nsec), (1, 500_000_000));
    }
}
