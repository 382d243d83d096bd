//! The end-of-run summary: what scripts read (`--summary-json`) and what a person sees.

use super::watch::Watch;
use rover_config::{LaunchConfig, Process};
use serde::Serialize;
use shm_types::{WHEEL_NAMES, WHEELS};
use std::collections::BTreeMap;

/// How a run ended. Only [`Outcome::Finished`] is a success.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The distance (or, with none set, the duration) was reached, on the terrain.
    Finished,
    /// The duration ran out before the distance was reached.
    TimeLimit,
    /// The rover left the terrain's extent or dropped below its surface.
    FellOff,
    /// A required process gave up or could not start, or the simulation stalled.
    Aborted,
    /// SIGINT or SIGTERM stopped the launcher.
    Interrupted,
}

impl Outcome {
    /// The name used in the JSON and the text.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Finished => "finished",
            Self::TimeLimit => "time_limit",
            Self::FellOff => "fell_off",
            Self::Aborted => "aborted",
            Self::Interrupted => "interrupted",
        }
    }
}

/// One thing the supervisor did or saw, for the summary.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RunEvent {
    /// Wall time since the processes were started (s).
    pub t_s: f64,
    /// The process.
    pub process: String,
    /// `exited`, `hung`, `restarted` or `gave_up`.
    pub event: String,
    /// Exit status and the process's own error message, or the new PID.
    pub detail: String,
}

/// Numbers of one run, taken from the last ground-truth, motor and sensor samples.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    /// `torque`, `speed` or `speed-sync`.
    pub controller_mode: String,
    /// `lockstep` or `realtime`.
    pub stack_mode: String,
    /// Terrain kind.
    pub terrain: String,
    /// Run seed.
    pub seed: u64,
    /// Service prefix of the run.
    pub prefix: String,
    /// Path length of the body reference point (m).
    pub distance_m: f64,
    /// Progress along the start heading, horizontally (m): what `stack.distance_m` asks for.
    pub progress_m: f64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Control ticks run.
    pub ticks: u64,
    /// S of equation (9): Σ over wheels and ticks of |slip| (m).
    pub total_slip_m: f64,
    /// Σ|slip| per wheel, in wheel order (m).
    pub wheel_slip_m: [f64; WHEELS],
    /// S counted only while each wheel touches the ground (m).
    pub contact_slip_m: f64,
    /// Final body position (world, m).
    pub final_position_m: [f64; 3],
    /// Motor-driver deadline misses plus metronome periods skipped, over every incarnation.
    pub missed_deadlines: u64,
    /// Entries of the motor driver into its safe state, over every incarnation.
    pub safe_state_entries: u64,
    /// Ticks the simulator stepped without a motor command.
    pub missed_commands: u64,
    /// Process restarts.
    pub restarts: u32,
    /// Restarts per process.
    pub restarts_by_process: BTreeMap<String, u32>,
    /// Mechanical energy delivered by the motors (J).
    pub motor_energy_j: f64,
    /// Mean |motor torque| over wheels and ticks (N·m), from the trace (absent without one).
    pub mean_abs_torque_nm: Option<f64>,
    /// Largest |motor torque| of any wheel at any tick (N·m), from the trace.
    pub peak_abs_torque_nm: Option<f64>,
    /// Sensor sample to motor command latency per tick (µs): median, p99, max, from the trace.
    pub latency_us: Option<[f64; 3]>,
    /// Wall time from the first to the last tick of the trace (s): the run without its start-up
    /// and shutdown.
    pub ticking_wall_s: Option<f64>,
    /// Per topic, ticks between its first and last that have no message in the trace: never
    /// published (a process was down) or overwritten before the recorder read them; for the
    /// simulator's topics, every tick of the run without one (a lost head or tail too). Topics
    /// without gaps are left out.
    pub trace_gaps: BTreeMap<String, u64>,
    /// Per topic, samples the recorders counted as overwritten in their buffers before they read
    /// them (every incarnation's count, from the trace's `rover.recorder` records): ticks a
    /// producer's incarnation skipped while the recorder read a backlog at least its buffer long,
    /// an upper bound (a producer's own skip in such a backlog counts too), so it is reported
    /// and does not by itself make the trace incomplete. Topics without drops are left out.
    pub recorder_dropped: BTreeMap<String, u64>,
    /// Why the trace does not hold the whole run (ticks of the simulator's topics missing, it is
    /// damaged, or it cannot be read); absent when it does, or when nothing was recorded.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace_incomplete: Option<String>,
    /// The MCAP trace (empty when the recorder was disabled).
    pub mcap: String,
    /// What the launcher found of the trace at the end: complete as recorded, repaired (its
    /// recorder was killed), or merged from one segment per recorder incarnation.
    pub trace: String,
    /// Wall-clock time of the run, start-up to stop (s).
    pub wall_time_s: f64,
    /// Simulated seconds per wall-clock second.
    pub realtime_factor: f64,
    /// How the run ended.
    pub outcome: Outcome,
    /// Why, in words (the process and its own message, for `aborted`).
    pub outcome_reason: String,
    /// What the supervisor did, in order.
    pub events: Vec<RunEvent>,
}

impl Summary {
    /// Builds the summary from what the launcher's watch saw.
    pub fn new(
        cfg: &LaunchConfig,
        watch: &Watch,
        restarts: BTreeMap<String, u32>,
        wall_time_s: f64,
        (outcome, outcome_reason): (Outcome, String),
        events: Vec<RunEvent>,
    ) -> Self {
        let progress = watch.truth.as_ref().map_or(0.0, |t| t.progress_m);
        let (distance, time, ticks, slip, contact_slip, pos, missed_cmd, energy) =
            match &watch.truth {
                Some(t) => (
                    t.distance_m,
                    t.time_s,
                    t.header.tick + 1,
                    t.wheel_slip_total_m,
                    t.contact_slip_total_m.iter().sum(),
                    t.position_m,
                    t.missed_commands,
                    t.motor_energy_j,
                ),
                None => (0.0, 0.0, 0, [0.0; WHEELS], 0.0, [0.0; 3], 0, 0.0),
            };
        let missed = watch.driver.total(0) + watch.metronome.total(0);
        Self {
            controller_mode: cfg.controller.mode.as_str().into(),
            stack_mode: format!("{:?}", cfg.stack.mode).to_lowercase(),
            terrain: format!("{:?}", cfg.terrain.kind).to_lowercase(),
            seed: cfg.stack.seed,
            prefix: cfg.stack.prefix.clone(),
            distance_m: distance,
            progress_m: progress,
            duration_s: time,
            ticks,
            total_slip_m: slip.iter().sum(),
            wheel_slip_m: slip,
            contact_slip_m: contact_slip,
            final_position_m: pos,
            missed_deadlines: missed,
            safe_state_entries: watch.driver.total(1),
            missed_commands: missed_cmd,
            restarts: restarts.values().sum(),
            restarts_by_process: restarts,
            motor_energy_j: energy,
            mean_abs_torque_nm: None,
            peak_abs_torque_nm: None,
            latency_us: None,
            ticking_wall_s: None,
            trace_gaps: BTreeMap::new(),
            recorder_dropped: BTreeMap::new(),
            trace_incomplete: None,
            trace: String::new(),
            mcap: if cfg.enabled(Process::Recorder) {
                cfg.recorder.path.clone()
            } else {
                String::new()
            },
            wall_time_s,
            realtime_factor: if wall_time_s > 0.0 {
                time / wall_time_s
            } else {
                0.0
            },
            outcome,
            outcome_reason,
            events,
        }
    }

    /// Whether the run finished (the only successful outcome).
    pub fn finished(&self) -> bool {
        self.outcome == Outcome::Finished
    }

    /// Adds what the recorded trace shows: applied motor torques, chain latency, ticking time,
    /// ticks missing per topic, and the driver's and metronome's counters over every
    /// incarnation (exact where the watch may have missed an incarnation's last samples).
    pub fn add_trace_stats(&mut self, trace: &recorder::Trace) {
        let mut driver = super::watch::Tally::default();
        for m in trace.messages(shm_types::HW_MOTORS.name) {
            let v = &m.value;
            let n = |k: &str| v[k].as_u64().unwrap_or(0);
            let inc = v["header"]["incarnation"].as_u64().unwrap_or(0);
            driver.record(inc, &[n("missed_deadlines"), n("safe_entries")]);
        }
        let mut metronome = super::watch::Tally::default();
        for m in trace.messages(shm_types::SENSORS.name) {
            let v = &m.value;
            let inc = v["header"]["incarnation"].as_u64().unwrap_or(0);
            metronome.record(inc, &[v["missed_periods"].as_u64().unwrap_or(0)]);
        }
        self.missed_deadlines = self
            .missed_deadlines
            .max(driver.total(0) + metronome.total(0));
        self.safe_state_entries = self.safe_state_entries.max(driver.total(1));
        let mut sum = 0.0;
        let mut n = 0usize;
        let mut peak: f64 = 0.0;
        for m in trace.messages(shm_types::SIM_TRUTH.name) {
            if let Some(a) = m.value["applied_torque_nm"].as_array() {
                for x in a.iter().filter_map(|x| x.as_f64()) {
                    sum += x.abs();
                    n += 1;
                    peak = peak.max(x.abs());
                }
            }
        }
        if n > 0 {
            self.mean_abs_torque_nm = Some(sum / n as f64);
            self.peak_abs_torque_nm = Some(peak);
        }
        self.latency_us = quantiles(recorder::chain_latencies_us(trace)).map(|(m, p, x)| [m, p, x]);
        let stamps = trace.messages(shm_types::HW_SENSORS.name);
        let stamp = |m: Option<&recorder::TraceMessage>| m?.value["header"]["stamp_ns"].as_f64();
        self.ticking_wall_s = match (stamp(stamps.first()), stamp(stamps.last())) {
            (Some(a), Some(b)) if b > a => Some((b - a) * 1e-9),
            _ => None,
        };
        // The simulator publishes its topics at every tick of the run, so a lost head or tail
        // counts there; the chain's topics may start late or end early by design.
        let run = 0..=self.ticks.saturating_sub(1);
        let from_simulator = [shm_types::SIM_TRUTH.name, shm_types::HW_SENSORS.name];
        self.trace_gaps = shm_types::ALL_TOPICS
            .iter()
            .map(|t| {
                let r = trace.check_ticks(t.name);
                let missing = if self.ticks > 0 && from_simulator.contains(&t.name) {
                    r.missing_in(run.clone())
                } else {
                    r.missing
                };
                (t.name.to_string(), missing)
            })
            .filter(|(_, missing)| *missing > 0)
            .collect();
        // The simulator's topics have a sample at every tick, so a tick missing there is the
        // recorder's loss; the chain's gaps may be a process that was down, recorded faithfully.
        let mut lost: Vec<String> = from_simulator
            .iter()
            .filter_map(|t| self.trace_gaps.get(*t).map(|n| format!("{n} ticks of {t}")))
            .collect();
        if let Some(n) =
            recorder::invariants::command_tail_lost(trace, self.ticks, self.missed_commands)
        {
            let t = shm_types::HW_MOTORS.name;
            *self.trace_gaps.entry(t.to_string()).or_default() += n;
            lost.push(format!("the last {n} ticks of {t}"));
        }
        self.recorder_dropped = BTreeMap::new();
        for m in trace
            .metadata
            .iter()
            .filter(|m| m.name == recorder::RECORDER_METADATA)
        {
            for (k, v) in &m.entries {
                if let (Some(topic), Ok(n)) =
                    (k.strip_prefix(recorder::DROPPED_PREFIX), v.parse::<u64>())
                    && n > 0
                {
                    *self.recorder_dropped.entry(topic.to_string()).or_default() += n;
                }
            }
        }
        let mut why = Vec::new();
        if !lost.is_empty() {
            why.push(format!("{} missing", lost.join(", ")));
        }
        if !why.is_empty() {
            self.trace_incomplete = Some(why.join("; "));
        }
    }

    /// The human-readable table.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let p = self.final_position_m;
        s.push_str(&format!(
            "run {} ({} mode, {} control, terrain {}, seed {}): {}\n",
            self.prefix,
            self.stack_mode,
            self.controller_mode,
            self.terrain,
            self.seed,
            self.outcome.as_str()
        ));
        if self.outcome != Outcome::Finished {
            s.push_str(&format!("  why             {}\n", self.outcome_reason));
        }
        s.push_str(&format!(
            "  distance        {:8.3} m in {:.2} s simulated ({} ticks), {:.2} s wall, {:.1}x real time\n",
            self.distance_m, self.duration_s, self.ticks, self.wall_time_s, self.realtime_factor
        ));
        s.push_str(&format!(
            "  progress        {:8.3} m along the start heading\n",
            self.progress_m
        ));
        s.push_str(&format!(
            "  final position  [{:.3}, {:.3}, {:.3}] m\n",
            p[0], p[1], p[2]
        ));
        s.push_str(&format!(
            "  total slip S    {:8.4} m   (eq. 9)\n",
            self.total_slip_m
        ));
        for (i, name) in WHEEL_NAMES.iter().enumerate() {
            s.push_str(&format!("    {name:<12}  {:8.4} m\n", self.wheel_slip_m[i]));
        }
        s.push_str(&format!(
            "  motor energy    {:8.3} J\n  missed deadlines {} (commands missing at the simulator: {}), safe-state entries {}, restarts {}\n",
            self.motor_energy_j,
            self.missed_deadlines,
            self.missed_commands,
            self.safe_state_entries,
            self.restarts
        ));
        if let (Some(mean), Some(peak)) = (self.mean_abs_torque_nm, self.peak_abs_torque_nm) {
            s.push_str(&format!(
                "  motor torque    mean |M| {mean:.3} N·m, peak |M| {peak:.3} N·m\n"
            ));
        }
        if let Some([med, p99, max]) = self.latency_us {
            s.push_str(&format!(
                "  latency         sensor sample to motor command: median {med:.0} µs, p99 {p99:.0} µs, max {max:.0} µs\n"
            ));
        }
        for e in &self.events {
            s.push_str(&format!(
                "  {:>7.2} s       {} {}: {}\n",
                e.t_s, e.process, e.event, e.detail
            ));
        }
        if !self.mcap.is_empty() {
            s.push_str(&format!("  trace           {}\n", self.mcap));
        }
        if !self.recorder_dropped.is_empty() {
            s.push_str(&format!(
                "  samples the recorder may have dropped (ticks skipped in a backlog as long as its buffer): {}\n",
                per_topic(&self.recorder_dropped)
            ));
        }
        if !self.trace_gaps.is_empty() {
            s.push_str(&format!(
                "  ticks missing from the trace: {} (`rover report` lists them)\n",
                per_topic(&self.trace_gaps)
            ));
        }
        s
    }
}

/// `topic n, topic n, ...` of a per-topic count.
fn per_topic(counts: &BTreeMap<String, u64>) -> String {
    let parts: Vec<String> = counts.iter().map(|(t, n)| format!("{t} {n}")).collect();
    parts.join(", ")
}

/// (median, p99, max) of a sample, None when it is empty.
pub fn quantiles(mut v: Vec<f64>) -> Option<(f64, f64, f64)> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    Some((at(0.5), at(0.99), v[v.len() - 1]))
}
