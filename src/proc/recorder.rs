//! The recorder process: every topic into one MCAP file, never on the control path, with the
//! Foxglove channels a person opens the trace for (frame trees, 3D scene, log; see
//! `rover_view`). Deep subscriber buffers absorb its lag; on SIGTERM it drains every buffer
//! before it finishes the file. Each incarnation records into its own segment of
//! `recorder.path` (the path itself, or `<path>.part<k>` when an earlier incarnation of the run
//! left one), so a restart never touches what was recorded before; the launcher joins the
//! segments with `recorder::finalize`, which drops what two segments both hold.
//!
//! Nothing is lost across a recorder kill in lockstep: it closes its chunks itself, at the end
//! of a pass, at least every [`FLUSH_TICKS`] ticks, and reports as its progress only the tick
//! through which its file holds every topic; the simulator stays within
//! [`RECORDER_MAX_LAG`] of that, and a successor's taps receive the publishers' last
//! [`rover_runtime::HISTORY`] samples, which reach back past it.
//! Log times follow [`LogClock`]: simulated time on the run's UTC start in lockstep, the wall
//! clock in real time; publish times are the producers' stamps.

use super::Ctx;
use super::backpressure::RECORDER_MAX_LAG;
use super::log_time::{LogClock, utc_now_ns};
use super::run_info;
use anyhow::{Context, Result};
use recorder::{ChannelId, JsonChannel, McapRecorder};
use rover_runtime::{Input, Runtime, monotonic_ns, terminating};
use rover_view::{Message, View};
use serde::Serialize;
use shm_types::*;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Samples the recorder may lag behind before the oldest are overwritten.
const BUFFER: usize = 1024;
/// Samples taken from one tap per pass, so that progress is reported while it catches up.
const PASS: usize = 64;
/// Ticks written after which the recorder closes its chunk: well within the simulator's lag
/// bound, so the clock never waits for a flush that waits for the clock.
pub const FLUSH_TICKS: u64 = RECORDER_MAX_LAG / 2;
/// Wall time after which the recorder closes its chunk whatever it holds (real time).
const FLUSH_INTERVAL: Duration = Duration::from_secs(1);

// What a successor must recover (the lag bound past the last flush, a pass beyond the flush
// bound) fits in the publishers' history.
const _: () = assert!(
    RECORDER_MAX_LAG + FLUSH_TICKS + PASS as u64 <= rover_runtime::HISTORY as u64,
    "the publishers' history must reach back past the recorder's last flush"
);

/// What a sample of one topic adds to the Foxglove channels.
type Feed<T> = fn(&mut View, &T, u64, &mut Vec<Message>);

/// One recorded topic.
struct Tap<T: rover_runtime::Payload> {
    topic: &'static str,
    input: Input<T>,
    channel: ChannelId<T>,
    sequence: u32,
    /// The buffer has not been found empty since the newest sample was taken.
    backlogged: bool,
    /// Samples taken since the buffer was last found empty.
    run: u64,
    /// Ticks skipped within one producer incarnation in that run.
    skipped: u64,
    /// Ticks skipped while backlogged: samples overwritten before they were read.
    lost: u64,
    /// The producer's incarnation in the newest sample taken.
    incarnation: Option<u64>,
    /// The newest tick written.
    newest: Option<u64>,
    /// The publish stamp of the newest sample taken (ns).
    stamp: u64,
    feed: Feed<T>,
}

/// What one bounded drain of a tap did.
struct Drained {
    /// Samples written.
    written: usize,
    /// The buffer was found empty: every sample published so far is written.
    emptied: bool,
}

trait Drain {
    /// Writes at most `max` waiting samples.
    fn drain(&mut self, rec: &mut McapRecorder, scene: &mut Scene, max: usize) -> Result<Drained>;
    /// (topic, samples overwritten before they were read).
    fn overflows(&self) -> (&'static str, u64);
    /// The newest tick written.
    fn newest_tick(&self) -> Option<u64>;
}

impl<T> Drain for Tap<T>
where
    T: rover_runtime::Payload + Serialize + schemars::JsonSchema + HasHeader,
{
    fn drain(&mut self, rec: &mut McapRecorder, scene: &mut Scene, max: usize) -> Result<Drained> {
        let mut n = 0;
        let mut emptied = false;
        while n < max {
            let Some(s) = self.input.take()? else {
                emptied = true;
                break;
            };
            let h = s.header();
            // A repeat: a replaced subscriber receives the publisher's history again.
            if self.incarnation == Some(h.incarnation) && h.stamp_ns <= self.stamp {
                continue;
            }
            // A skip within one producer incarnation, with samples waiting all along: overwritten,
            // if the run of reads turns out long enough for the buffer to have been full.
            if self.backlogged
                && self.incarnation == Some(h.incarnation)
                && let Some(newest) = self.newest
                && h.tick > newest + 1
            {
                self.skipped += h.tick - newest - 1;
            }
            self.backlogged = true;
            self.run += 1;
            self.incarnation = Some(h.incarnation);
            self.stamp = h.stamp_ns;
            let log_time = scene.clock.log_time_ns(h.tick, utc_now_ns());
            rec.write(self.channel, log_time, h.stamp_ns, self.sequence, &s)?;
            self.sequence = self.sequence.wrapping_add(1);
            self.newest = self.newest.max(Some(h.tick));
            if let Some(view) = scene.view.as_mut() {
                (self.feed)(view, &s, log_time, &mut scene.out);
            }
            scene.write(rec, log_time, h.stamp_ns)?;
            n += 1;
        }
        if emptied {
            // Samples are overwritten only in a full buffer, which takes `buffer` reads to empty:
            // a shorter run's skips are the producer's own.
            if self.run >= self.input.buffer() as u64 && self.skipped > 0 {
                self.note_lost(self.skipped);
            }
            self.backlogged = false;
            (self.run, self.skipped) = (0, 0);
        }
        Ok(Drained {
            written: n,
            emptied,
        })
    }

    fn overflows(&self) -> (&'static str, u64) {
        (self.topic, self.lost)
    }

    fn newest_tick(&self) -> Option<u64> {
        self.newest
    }
}

impl<T: rover_runtime::Payload> Tap<T> {
    /// Counts (and once, warns of) samples overwritten: ticks skipped in a run of reads from a
    /// buffer never found empty, long enough for it to have been full (a producer that was
    /// silent leaves an empty buffer instead).
    fn note_lost(&mut self, ticks: u64) {
        if self.lost == 0 {
            tracing::warn!(
                "{}: the recorder fell more than {} samples behind and lost {ticks} \
                 (is it pinned beside the simulator?)",
                self.input.service(),
                self.input.buffer()
            );
        }
        self.lost += ticks;
    }
}

fn tap<T>(
    rt: &Runtime,
    rec: &mut McapRecorder,
    topic: &Topic,
    feed: Feed<T>,
) -> Result<Box<dyn Drain>>
where
    T: rover_runtime::Payload + Serialize + schemars::JsonSchema + HasHeader,
{
    let channel = rec.add_topic::<T>(topic.name)?;
    let input = rt.recording_reader::<T>(topic, BUFFER)?;
    Ok(Box::new(Tap {
        topic: topic.name,
        input,
        channel,
        sequence: 0,
        backlogged: false,
        run: 0,
        skipped: 0,
        lost: 0,
        incarnation: None,
        newest: None,
        stamp: 0,
        feed,
    }))
}

/// The Foxglove channels of the recording, and the view that fills them.
struct Scene {
    clock: LogClock,
    /// `None` when the run's terrain cannot be drawn: the log is still written.
    view: Option<View>,
    /// Channel and next sequence number by topic.
    channels: BTreeMap<&'static str, (JsonChannel, u32)>,
    /// Messages waiting to be written.
    out: Vec<Message>,
}

impl Scene {
    fn new(ctx: &Ctx, rec: &mut McapRecorder, clock: LogClock) -> Result<Self> {
        let view = View::new(&ctx.cfg)
            .inspect_err(|e| tracing::warn!("no 3D scene in the trace: {e}"))
            .ok();
        let mut channels = BTreeMap::new();
        for c in rover_view::CHANNELS {
            let id = rec.add_json_channel(c.topic, c.schema_name, c.schema)?;
            channels.insert(c.topic, (id, 0));
        }
        Ok(Self {
            clock,
            view,
            channels,
            out: Vec::new(),
        })
    }

    /// Writes the waiting messages at `log_time_ns`, published at `publish_ns`.
    fn write(&mut self, rec: &mut McapRecorder, log_time_ns: u64, publish_ns: u64) -> Result<()> {
        for m in self.out.drain(..) {
            if let Some((id, seq)) = self.channels.get_mut(m.channel) {
                rec.write_json(*id, log_time_ns, publish_ns, *seq, &m.json)?;
                *seq = seq.wrapping_add(1);
            }
        }
        Ok(())
    }
}

/// The launcher's log, as `foxglove.Log` messages.
struct LogTap {
    input: Input<LogEntry>,
}

impl LogTap {
    fn drain(&mut self, rec: &mut McapRecorder, scene: &mut Scene) -> Result<usize> {
        let mut n = 0;
        while let Some(e) = self.input.take()? {
            let log_time = scene.clock.log_time_ns(e.header.tick, utc_now_ns());
            scene.out.push(rover_view::log_entry(&e, log_time));
            scene.write(rec, log_time, e.header.stamp_ns)?;
            n += 1;
        }
        Ok(n)
    }
}

/// Niceness of the recorder: it yields the cores to the control chain and catches up while the
/// simulator steps (its subscriber buffers hold [`BUFFER`] samples of lag).
const NICENESS: libc::c_int = 10;

pub fn main(ctx: &Ctx) -> Result<()> {
    // SAFETY: setpriority only changes this process's scheduling weight.
    if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, NICENESS) } != 0 {
        tracing::warn!(
            "could not lower the recorder's priority: {}",
            std::io::Error::last_os_error()
        );
    }
    let cfg = &ctx.cfg;
    let path = std::path::Path::new(&cfg.recorder.path);
    // The first free segment, taken exclusively; earlier segments are not read.
    let mut rec =
        McapRecorder::create_segment_manual(path, cfg.recorder.compression, cfg.recorder.chunk_kib)
            .with_context(|| format!("recorder.path = {}", path.display()))?;
    if rec.path() != path {
        tracing::warn!(
            "{} exists (left by an earlier recorder): recording into {}",
            path.display(),
            rec.path().display()
        );
    }
    let clock = LogClock::of_run(ctx.lockstep(), ctx.period());
    let start_utc_ns = clock.log_time_ns(0, utc_now_ns());
    rec.write_metadata(
        recorder::RUN_METADATA,
        run_info::metadata(cfg, start_utc_ns)?,
    )?;

    let rt = &ctx.rt;
    let mut scene = Scene::new(ctx, &mut rec, clock)?;
    // Ground truth first in each pass, so the estimated tree borrows the newest true pose.
    let mut taps: Vec<Box<dyn Drain>> = vec![
        tap::<SimTruth>(rt, &mut rec, &SIM_TRUTH, View::truth)?,
        tap::<HwSensors>(rt, &mut rec, &HW_SENSORS, |_, _, _, _| {})?,
        tap::<Sensors>(rt, &mut rec, &SENSORS, |v, s, _, _| v.sensors(s))?,
        tap::<State>(rt, &mut rec, &STATE, View::state)?,
        tap::<Torques>(rt, &mut rec, &TORQUES, |_, _, _, _| {})?,
        tap::<WheelCmd>(rt, &mut rec, &WHEEL_CMD, View::wheel_cmd)?,
        tap::<HwMotors>(rt, &mut rec, &HW_MOTORS, View::motors)?,
    ];
    let mut log = LogTap {
        input: rt.recording_reader::<LogEntry>(&LOG, BUFFER)?,
    };
    if let Some(view) = &scene.view {
        view.scene(start_utc_ns, &mut scene.out);
        scene.write(&mut rec, start_utc_ns, monotonic_ns())?;
    }
    // Woken by the last sample of each tick (the motor command), bounded so that a dead motor
    // driver does not stop the recording of everything else.
    let mut wake = rt.input::<HwMotors>(&HW_MOTORS)?;
    let progress = rt.output::<RecorderProgress>(&RECORDER_PROGRESS)?;
    // A new incarnation says so at once: the simulator stops waiting for its predecessor.
    progress.publish(&RecorderProgress {
        header: rt.header(0, monotonic_ns()),
        written: 0,
    })?;
    let mut written = 0;
    let mut caught_up = true;
    // The tick through which every topic is in the file, and when the chunk was last closed.
    let mut flushed: Option<u64> = None;
    let mut last_flush = Instant::now();
    while !terminating() {
        // A pass is progress: a recorder catching up on a backlog (it does not wait then) is
        // busy, not hung.
        rover_runtime::heartbeat::beat();
        if caught_up {
            wake.wait(Duration::from_millis(10))?;
            let _ = wake.latest()?;
        }
        let before = written;
        let mut behind: Option<u64> = None;
        caught_up = true;
        for t in taps.iter_mut() {
            let d = t.drain(&mut rec, &mut scene, PASS)?;
            written += d.written as u64;
            if !d.emptied {
                caught_up = false;
                behind = match (behind, t.newest_tick()) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                };
            }
        }
        log.drain(&mut rec, &mut scene)?;
        // The tick every topic is written up to: the slowest tap still behind, or, all caught
        // up, the newest tick written (a topic whose producer is gone does not hold it back).
        let done = if caught_up {
            taps.iter().filter_map(|t| t.newest_tick()).max()
        } else {
            behind
        };
        let due = rec.chunk_full()
            || last_flush.elapsed() >= FLUSH_INTERVAL
            || done.is_some_and(|d| d >= flushed.map_or(0, |f| f + FLUSH_TICKS));
        let mut closed = false;
        if due && rec.has_unflushed() {
            rec.flush()?;
            last_flush = Instant::now();
            flushed = done.max(flushed);
            closed = true;
        }
        if let Some(tick) = flushed.filter(|_| written != before || closed) {
            progress.publish(&RecorderProgress {
                header: rt.header(tick, monotonic_ns()),
                written,
            })?;
        }
    }
    for t in taps.iter_mut() {
        t.drain(&mut rec, &mut scene, usize::MAX)?;
    }
    log.drain(&mut rec, &mut scene)?;
    let mut drops = BTreeMap::new();
    for t in &taps {
        let (topic, lost) = t.overflows();
        if lost > 0 {
            tracing::warn!(
                "{topic}: {lost} samples were overwritten before the recorder read them"
            );
        }
        drops.insert(
            format!("{}{topic}", recorder::DROPPED_PREFIX),
            lost.to_string(),
        );
    }
    rec.write_metadata(recorder::RECORDER_METADATA, drops)?;
    let done = rec.finish()?;
    for (topic, n) in &done.non_finite {
        if *n > 0 {
            tracing::warn!("{n} samples on {topic} held NaN or infinity (recorded as null)");
        }
    }
    tracing::info!("wrote {} ({} bytes)", done.path.display(), done.bytes);
    Ok(())
}
