//! Recovery when stuck: without progress for `controller.stuck_s` the rover backs off briefly,
//! then retries at a lower set-point, and never ends up more than `controller.max_backoff_m`
//! behind the farthest point it reached.
//!
//! Progress is the slip-aware speed estimate integrated along the direction of travel (the
//! controller knows no position), judged over windows of `stuck_s`: a window is stuck when the
//! rover covered less than [`TRACK_FRACTION`] of what its set-point asked (and less than
//! [`PROGRESS_FRACTION`] of what full speed would cover), or when most wheels on the ground
//! spun (digging) for most of it, since the estimate is then itself suspect: six wheels
//! slipping alike all read a crawl where the rover stands. Backing off unloads the wheels that
//! dug in and lets the rover meet the obstacle again with its bogies settled; each retry runs
//! at `controller.traction_retry_scale` of the one before (not below `traction_min_scale`), and
//! once past the point where it stuck the set-point climbs back to full speed. The attempts
//! since then ([`Recovery::attempts`]) are what the spin limit may relax by.

/// Fraction of the distance full speed would cover in `stuck_s` below which a window is
/// stuck whatever its set-point.
pub const PROGRESS_FRACTION: f64 = 0.1;

/// Fraction of the distance the set-point asked for below which a window is stuck.
pub const TRACK_FRACTION: f64 = 0.5;

/// Fraction of a window spent digging above which it is stuck.
pub const DIGGING_FRACTION: f64 = 0.5;

/// Set-point scale while backing off (negative: backwards, at this fraction of the speed).
pub const BACKOFF_SCALE: f64 = -0.5;

fn finite_abs(x: f64) -> f64 {
    if x.is_finite() { x.abs() } else { 0.0 }
}

/// Distance past the point where it last stuck (m) that clears an obstacle: the attempts count
/// again from 0 only beyond it, and after [`CLEAR_WINDOWS`] windows of driving (the distance is
/// the speed estimate's, which spinning wheels inflate), so that a rover inching past one stuck
/// point into the next of the same rough stretch keeps its count.
pub const CLEAR_M: f64 = 0.25;

/// Windows of `stuck_s` of driving after a retry before its obstacle can be cleared.
pub const CLEAR_WINDOWS: f64 = 3.0;

/// Rate at which the retry scale climbs back to 1 once past the stuck point (1/s).
pub const RECOVER_PER_S: f64 = 0.1;

/// What a recovery is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RecoveryPhase {
    /// Driving on.
    #[default]
    Driving = 0,
    /// Backing off.
    BackingOff = 1,
    /// Retrying at a lower set-point until past the point where it stuck.
    Retrying = 2,
}

/// The recovery's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryParams {
    /// Seconds without progress that count as stuck.
    pub stuck_s: f64,
    /// Farthest behind the farthest point reached a back-off may go (m).
    pub max_backoff_m: f64,
    /// Scale of each retry relative to the one before.
    pub retry_scale: f64,
    /// Lowest retry scale.
    pub min_scale: f64,
    /// The desired speed (m/s): its sign is the direction of travel.
    pub speed_mps: f64,
}

/// Stuck detection, back-off and retry.
#[derive(Debug, Clone)]
pub struct Recovery {
    p: RecoveryParams,
    /// Distance travelled along the direction of travel (m).
    pos: f64,
    farthest: f64,
    /// The current window: its time, the distance covered and asked for (m), time digging (s).
    window: Window,
    /// Time in the current phase (s).
    phase_s: f64,
    phase: RecoveryPhase,
    /// Where it stuck (m).
    stuck_at: f64,
    level: f64,
    count: u32,
    /// Recoveries since the rover last got past the point where it stuck.
    attempts: u32,
    /// Time driving since the last retry got past its stuck point (s).
    clear_s: f64,
}

/// One window of the stuck detection.
#[derive(Debug, Clone, Copy, Default)]
struct Window {
    time_s: f64,
    moved_m: f64,
    asked_m: f64,
    digging_s: f64,
}

impl Recovery {
    /// A recovery that has not started.
    pub fn new(p: RecoveryParams) -> Self {
        Self {
            p,
            pos: 0.0,
            farthest: 0.0,
            window: Window::default(),
            phase_s: 0.0,
            phase: RecoveryPhase::Driving,
            stuck_at: 0.0,
            level: 1.0,
            count: 0,
            attempts: 0,
            clear_s: 0.0,
        }
    }

    /// One step with the speed estimate `v` (m/s) and the set-point before this recovery's
    /// scale `setpoint` (m/s) over `dt` (s; 0 while the rover is held: the clocks stop),
    /// `digging` when most wheels on the ground spin. Returns the set-point scale (negative
    /// while backing off).
    pub fn update(&mut self, v: f64, setpoint: f64, dt: f64, digging: bool) -> f64 {
        let dir = if self.p.speed_mps < 0.0 { -1.0 } else { 1.0 };
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let moved = if v.is_finite() { v * dir * dt } else { 0.0 };
        self.pos += moved;
        self.farthest = self.farthest.max(self.pos);
        self.phase_s += dt;
        let progress = (PROGRESS_FRACTION * self.p.speed_mps.abs() * self.p.stuck_s).max(1e-3);
        let limit = self.farthest - self.p.max_backoff_m;
        match self.phase {
            RecoveryPhase::Driving | RecoveryPhase::Retrying => {
                let w = &mut self.window;
                w.time_s += dt;
                w.moved_m += moved;
                w.asked_m += finite_abs(setpoint * self.level) * dt;
                if digging {
                    w.digging_s += dt;
                }
                if w.time_s >= self.p.stuck_s {
                    let stuck = w.moved_m < progress.max(TRACK_FRACTION * w.asked_m)
                        || w.digging_s > DIGGING_FRACTION * w.time_s;
                    self.window = Window::default();
                    if stuck {
                        self.count += 1;
                        self.attempts += 1;
                        self.stuck_at = self.pos;
                        self.level = (self.level * self.p.retry_scale).max(self.p.min_scale);
                        self.enter(RecoveryPhase::BackingOff);
                    }
                }
            }
            RecoveryPhase::BackingOff => {
                if self.pos <= limit || self.phase_s >= self.p.stuck_s {
                    self.enter(RecoveryPhase::Retrying);
                }
            }
        }
        match self.phase {
            RecoveryPhase::Retrying if self.pos > self.stuck_at + progress => {
                self.phase = RecoveryPhase::Driving;
                self.clear_s = 0.0;
            }
            RecoveryPhase::Driving => {
                self.level = (self.level + RECOVER_PER_S * dt).min(1.0);
                self.clear_s += dt;
                if self.pos > self.stuck_at + CLEAR_M
                    && self.clear_s >= CLEAR_WINDOWS * self.p.stuck_s
                {
                    self.attempts = 0;
                }
            }
            _ => {}
        }
        match self.phase {
            // At the bound it stops backing: the set-point is zero there.
            RecoveryPhase::BackingOff if self.pos <= limit => 0.0,
            RecoveryPhase::BackingOff => BACKOFF_SCALE,
            _ => self.level,
        }
    }

    fn enter(&mut self, phase: RecoveryPhase) {
        self.phase = phase;
        self.phase_s = 0.0;
        self.window = Window::default();
    }

    /// The current phase.
    pub fn phase(&self) -> RecoveryPhase {
        self.phase
    }

    /// Recoveries started.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// Recoveries since the rover last cleared the point where it stuck ([`CLEAR_M`]; 0 once it
    /// has).
    pub fn attempts(&self) -> u32 {
        self.attempts
    }

    /// Distance travelled along the direction of travel (m), and the farthest reached.
    pub fn position(&self) -> (f64, f64) {
        (self.pos, self.farthest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> RecoveryParams {
        RecoveryParams {
            stuck_s: 3.0,
            max_backoff_m: 0.1,
            retry_scale: 0.6,
            min_scale: 0.3,
            speed_mps: 0.1,
        }
    }

    /// Runs `r` for `s` seconds with the rover doing what the set-point asks at `speed`
    /// times it, or standing still when `stuck`.
    fn drive(r: &mut Recovery, s: f64, stuck: bool, min_pos: &mut f64) -> f64 {
        let mut scale = 1.0;
        for _ in 0..(s / 0.01).round() as usize {
            let v = if stuck && scale > 0.0 {
                0.0
            } else {
                0.1 * scale
            };
            scale = r.update(v, 0.1, 0.01, false);
            *min_pos = min_pos.min(r.position().0 - r.position().1);
        }
        scale
    }

    #[test]
    fn stuck_backs_off_within_its_bound_and_retries_slower() {
        let mut r = Recovery::new(params());
        let mut behind = 0.0f64;
        drive(&mut r, 2.0, false, &mut behind);
        assert_eq!(r.phase(), RecoveryPhase::Driving);
        // Against an obstacle: the window that started 1 s before (at 2 s it had made its
        // progress) ends at 3 s and passes; the next, without progress, ends at 6 s and backs
        // off.
        drive(&mut r, 3.95, true, &mut behind);
        assert_eq!(r.count(), 0);
        let scale = drive(&mut r, 0.1, true, &mut behind);
        assert_eq!(r.count(), 1);
        assert_eq!(r.phase(), RecoveryPhase::BackingOff);
        assert_eq!(scale, BACKOFF_SCALE);
        // It backs 0.1 m at most (0.05 m/s for 2 s), then retries at 0.6.
        let scale = drive(&mut r, 2.5, true, &mut behind);
        assert_eq!(r.phase(), RecoveryPhase::Retrying);
        assert!((scale - 0.6).abs() < 1e-12, "{scale}");
        assert!(behind >= -0.1 - 0.0051, "backed {behind} m");
        // Stuck again: a second back-off, never beyond the bound behind the farthest point,
        // and a slower retry; then no further than min_scale.
        for _ in 0..4 {
            drive(&mut r, 12.0, true, &mut behind);
        }
        assert!(r.count() >= 3, "{}", r.count());
        assert_eq!(r.attempts(), r.count());
        assert!(behind >= -0.1 - 0.0051, "backed {behind} m");
        let scale = drive(&mut r, 0.5, true, &mut behind);
        assert!(scale == 0.3 || scale <= 0.0, "{scale}");
        // Free again: past the stuck point it drives on and climbs back to full speed.
        drive(&mut r, 60.0, false, &mut behind);
        assert_eq!(r.phase(), RecoveryPhase::Driving);
        assert_eq!(r.attempts(), 0);
        let scale = drive(&mut r, 0.01, false, &mut behind);
        assert_eq!(scale, 1.0);
    }

    #[test]
    fn a_crawl_far_below_the_set_point_or_digging_is_stuck() {
        // Six wheels slipping alike read 0.012 m/s where the set-point asks 0.1: stuck.
        let mut r = Recovery::new(params());
        for _ in 0..302 {
            r.update(0.012, 0.1, 0.01, false);
        }
        assert_eq!(r.phase(), RecoveryPhase::BackingOff);
        // Digging, even an estimate that follows the set-point is no progress.
        let mut r = Recovery::new(params());
        for _ in 0..302 {
            r.update(0.1, 0.1, 0.01, true);
        }
        assert_eq!(r.phase(), RecoveryPhase::BackingOff);
        // A slow set-point followed is progress: 0.03 m/s asked, 0.025 m/s done.
        let mut r = Recovery::new(params());
        for _ in 0..3000 {
            r.update(0.025, 0.03, 0.01, false);
        }
        assert_eq!(r.count(), 0);
    }

    #[test]
    fn no_backoff_allowed_means_an_immediate_retry() {
        let mut r = Recovery::new(RecoveryParams {
            max_backoff_m: 0.0,
            ..params()
        });
        let mut behind = 0.0f64;
        drive(&mut r, 3.05, true, &mut behind);
        let scale = drive(&mut r, 0.02, true, &mut behind);
        assert_eq!(r.phase(), RecoveryPhase::Retrying);
        assert!((scale - 0.6).abs() < 1e-12);
        assert!(behind >= -1e-9, "{behind}");
    }
}
