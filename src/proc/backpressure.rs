//! The lockstep simulator's wait for the processes that follow its clock. The simulator runs as
//! fast as the control chain answers, and two processes may need it to wait before a tick:
//!
//! - the **recorder**, at a lower priority, catches up in the gaps; on a loaded machine it can
//!   fall further behind than its buffers hold, and the oldest samples would be overwritten
//!   unrecorded. So the simulator waits while the recorder's newest written tick is more than
//!   [`RECORDER_MAX_LAG`] ticks behind (`recorder/progress`);
//! - the **viewer**, while it paces a live view (a client connected), serves ticks at
//!   `viewer.pace` × real time, and the simulator waits while it is more than
//!   [`VIEWER_MAX_LAG`] ticks ahead of the newest tick served (`viewer/progress`).
//!
//! Both report a [`RecorderProgress`], and the same rules hold for each: a viewer that has not
//! reported is not waited for, a recorder that has not is taken for a new incarnation (its taps
//! were connected at the start-up barrier); `written` 0 from the viewer (it stopped pacing) ends any wait for
//! it, while `written` 0 from a recorder (a new incarnation, which records from the tick it
//! subscribed at) counts as progress up to the tick the simulator first saw it at, so that a
//! recorder busy with its first samples still holds the clock; one that makes no progress for its
//! stall bound (its `hang_timeout_ms` plus
//! [`RESTART_MARGIN`]: by then the launcher has replaced a hung one) is not waited for again
//! until it moves. What no recorder saw is counted in the summary's trace gaps.

use super::Ctx;
use anyhow::Result;
use rover_runtime::{Input, Runtime, Wake};
use shm_types::{Process, RECORDER_PROGRESS, RecorderProgress, Topic, VIEWER_PROGRESS};
use std::time::{Duration, Instant};

/// Ticks the recorder may lag before the simulator waits: a quarter of its buffers.
pub const RECORDER_MAX_LAG: u64 = 256;
/// Ticks the simulator may run ahead of the tick a pacing viewer has served: enough for the chain
/// to have the next ticks ready when they are due, few enough for the view to stay live.
pub const VIEWER_MAX_LAG: u64 = 8;
/// Beyond a follower's hang timeout, how long the simulator waits for one that makes no progress:
/// time for the launcher to kill and restart a hung one.
pub const RESTART_MARGIN: Duration = Duration::from_secs(2);

/// One process the clock waits for, through its progress topic.
struct Follower {
    process: Process,
    progress: Input<RecorderProgress>,
    /// Ticks the simulator may be ahead of the follower's newest tick.
    max_lag: u64,
    /// The follower's (incarnation, tick) at which it stalled, if it has not moved since.
    stalled_at: Option<(u64, u64)>,
    /// How long it may make no progress before it is not waited for.
    stall: Duration,
    /// Whether a new incarnation (`written` 0) is waited for from the tick it was first seen at.
    waits_when_new: bool,
    /// The (incarnation, tick) at which a new incarnation was first seen.
    new_at: Option<(u64, u64)>,
}

/// The simulator's view of its followers' progress (none in real time).
pub struct Gate {
    followers: Vec<Follower>,
}

impl Gate {
    /// The gate of the run `ctx` describes: the recorder and the viewer when each is enabled, in
    /// lockstep only.
    pub fn new(ctx: &Ctx) -> Result<Self> {
        let mut followers = Vec::new();
        if ctx.lockstep() {
            let table = ctx.cfg.process_table();
            let follows = [
                (
                    Process::Recorder,
                    &RECORDER_PROGRESS,
                    RECORDER_MAX_LAG,
                    true,
                ),
                (Process::Viewer, &VIEWER_PROGRESS, VIEWER_MAX_LAG, false),
            ];
            for (process, topic, max_lag, waits_when_new) in follows {
                if let Some(p) = table.iter().find(|p| p.name == process && p.enabled) {
                    let hang = Duration::from_secs_f64(p.hang_timeout_ms / 1e3);
                    let mut f = Follower::new(&ctx.rt, process, topic, max_lag, hang)?;
                    f.waits_when_new = waits_when_new;
                    followers.push(f);
                }
            }
        }
        Ok(Self { followers })
    }

    /// Returns once every follower is at most its lag behind `tick`, has not reported yet,
    /// stopped pacing (the viewer), or has stalled.
    pub fn wait(&mut self, tick: u64) -> Result<()> {
        // While the clock waits nothing new is published, so a follower waited for earlier only
        // gets closer while a later one is waited for.
        for f in &mut self.followers {
            f.wait(tick)?;
        }
        Ok(())
    }
}

impl Follower {
    fn new(
        rt: &Runtime,
        process: Process,
        topic: &Topic,
        max_lag: u64,
        hang_timeout: Duration,
    ) -> Result<Self> {
        Ok(Self {
            process,
            progress: rt.input::<RecorderProgress>(topic)?,
            max_lag,
            stalled_at: None,
            stall: hang_timeout + RESTART_MARGIN,
            waits_when_new: false,
            new_at: None,
        })
    }

    fn wait(&mut self, tick: u64) -> Result<()> {
        let mut since = Instant::now();
        let mut seen = None;
        loop {
            let p = match self.progress.latest()? {
                Some(p) => p,
                // A recorder not heard from yet (its first report may precede this process's
                // subscription, or be slow on a loaded machine) is a new incarnation: its taps
                // were connected at the start-up barrier, and their buffers hold only so much.
                None if self.waits_when_new => RecorderProgress::default(),
                None => return Ok(()),
            };
            let incarnation = p.header.incarnation;
            let done = match self.new_at {
                _ if p.written > 0 => p.header.tick,
                _ if !self.waits_when_new => {
                    self.stalled_at = None;
                    return Ok(());
                }
                Some((i, seen)) if i == incarnation => seen,
                _ => {
                    self.new_at = Some((incarnation, tick));
                    tick
                }
            };
            let at = (incarnation, done);
            if tick <= done.saturating_add(self.max_lag) {
                self.stalled_at = None;
                return Ok(());
            }
            if self.stalled_at == Some(at) {
                return Ok(());
            }
            if seen != Some(at) {
                seen = Some(at);
                since = Instant::now();
            }
            let left = self.stall.saturating_sub(since.elapsed());
            if left.is_zero() {
                tracing::warn!(
                    "the {} has made no progress past tick {done} for {:?}: the simulator goes \
                     on without waiting for it",
                    self.process,
                    self.stall
                );
                self.stalled_at = Some(at);
                return Ok(());
            }
            if self.progress.wait(left)? == Wake::Terminate {
                return Ok(());
            }
        }
    }
}
