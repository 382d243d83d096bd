//! The report of one trace as a value: what the text prints and the JSON serialises.
//!
//! Every number carries its unit in its name (`_m`, `_s`, `_us`, `_pct`; µ and counts have
//! none); distributions are [`Quantiles`]; counts per enum value are keyed by the value's name
//! in snake_case (`optimal`, `safe_brake`). Anything the trace lacks is `None` (`null` in the
//! JSON), never a made-up zero.

use crate::cmd::compare::InOrder;
use crate::launcher::quantiles;
use serde::Serialize;
use std::collections::BTreeMap;

/// The friction the optimiser's µ is compared with when neither `--friction` nor the trace
/// gives one (the launch description's default).
pub const DEFAULT_FRICTION: f64 = 0.7;

/// Median, 99th percentile and largest value of a sample (nearest rank).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quantiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest value.
    pub max: f64,
}

impl Quantiles {
    /// The quantiles of `values`, `None` without any.
    pub fn of(values: Vec<f64>) -> Option<Self> {
        quantiles(values).map(|(p50, p99, max)| Self { p50, p99, max })
    }
}

/// The report of one trace.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The trace file.
    pub path: String,
    /// `complete`, `incomplete` (its writer did not finish it) or `damaged`.
    pub trace_status: &'static str,
    /// What stopped the reading of a damaged trace.
    pub damage: Option<String>,
    /// The run, from the trace's metadata.
    pub run: RunInfo,
    /// Tick continuity of each of the stack's topics, in data-flow order.
    pub topics: Vec<TopicTicks>,
    /// Channels that are not the stack's topics (not analysed), in topic order.
    pub other_channels: Vec<OtherChannelReport>,
    /// The optimiser's friction demand, solve time and outcomes (`rover/torques`).
    pub optimiser: Optimiser,
    /// The controller's command status per tick (`rover/wheel_cmd`).
    pub controller: StatusCounts,
    /// The estimator's readiness.
    pub readiness: Readiness,
    /// The traction mode's decisions (`rover/wheel_cmd`), `None` unless the trace holds commands
    /// of that mode.
    pub traction: Option<TractionDecisions>,
    /// The motor driver's state per tick (`rover/hw/motors`).
    pub driver: DriverCounts,
    /// Slip from the last ground-truth sample (`sim/truth`), `None` without one.
    pub slip: Option<Slip>,
    /// Latency end to end and per hop.
    pub latency: Latency,
}

/// The run as its metadata record (`rover.run`) describes it; `None` for what it lacks.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunInfo {
    /// Controller mode (`torque`, `speed`, ...).
    pub controller_mode: Option<String>,
    /// `lockstep` or `realtime`.
    pub stack_mode: Option<String>,
    /// Run seed.
    pub seed: Option<u64>,
    /// Optimiser solver.
    pub solver: Option<String>,
    /// Terrain kind.
    pub terrain: Option<String>,
    /// The ground's friction coefficient.
    pub friction: Option<f64>,
}

/// Messages and tick continuity of one topic.
#[derive(Debug, Clone, Serialize)]
pub struct TopicTicks {
    /// The topic.
    pub topic: &'static str,
    /// Whether the trace has its channel at all.
    pub recorded: bool,
    /// Messages read.
    pub messages: usize,
    /// Lowest tick.
    pub first_tick: Option<u64>,
    /// Highest tick.
    pub last_tick: Option<u64>,
    /// Runs of ticks between the first and the last without a message.
    pub gaps: Vec<Gap>,
    /// Ticks in `gaps`.
    pub missing_ticks: u64,
    /// Ticks with more than one message.
    pub duplicate_ticks: Vec<u64>,
    /// Messages whose tick is lower than the one before.
    pub out_of_order: usize,
    /// Messages without a `header.tick`.
    pub without_tick: usize,
}

/// Ticks `first_tick..=last_tick` without a message.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Gap {
    /// First missing tick.
    pub first_tick: u64,
    /// Last missing tick.
    pub last_tick: u64,
}

/// A channel the report does not analyse.
#[derive(Debug, Clone, Serialize)]
pub struct OtherChannelReport {
    /// Its topic.
    pub topic: String,
    /// Its schema's name (empty without one).
    pub schema: String,
    /// Messages read.
    pub messages: usize,
}

/// The optimiser's side of the run.
#[derive(Debug, Clone, Serialize)]
pub struct Optimiser {
    /// `rover/torques` messages.
    pub ticks: usize,
    /// The friction coefficient its torques need (max |T|/N per tick) over the finite ones.
    pub mu: Option<Quantiles>,
    /// The friction coefficient µ is compared with.
    pub friction: f64,
    /// Where `friction` comes from: `--friction`, `run` (the trace's launch description) or
    /// `default`.
    pub friction_source: &'static str,
    /// Ticks whose µ exceeds `friction`.
    pub ticks_above_friction: usize,
    /// The same, in percent of the ticks with a finite µ.
    pub ticks_above_friction_pct: f64,
    /// Ticks without a finite µ.
    pub ticks_without_finite_mu: usize,
    /// Wall-clock solve time per tick (µs).
    pub solve_time_us: Option<Quantiles>,
    /// Ticks per solve status.
    pub status_ticks: BTreeMap<String, usize>,
}

/// Messages per command status.
#[derive(Debug, Clone, Serialize)]
pub struct StatusCounts {
    /// Messages.
    pub ticks: usize,
    /// Ticks whose status is not `normal` (`hold`: no valid, fresh state; `degraded`).
    pub not_normal_ticks: usize,
    /// Ticks per status.
    pub status_ticks: BTreeMap<String, usize>,
}

/// How the estimate became valid, and every warning of a long spell without one.
#[derive(Debug, Clone, Serialize)]
pub struct Readiness {
    /// `rover/state` messages.
    pub ticks: usize,
    /// Ticks whose state is not valid.
    pub not_valid_ticks: usize,
    /// The first tick with a valid state.
    pub first_valid_tick: Option<u64>,
    /// Each warning: the estimate not valid for longer than `estimator.ready_warn_s`.
    pub warnings: Vec<ReadinessWarning>,
}

/// One readiness warning: when, for how long, and the criterion that failed.
#[derive(Debug, Clone, Serialize)]
pub struct ReadinessWarning {
    /// The tick the warning was raised.
    pub tick: u64,
    /// Time without a valid state by then (s).
    pub not_valid_s: f64,
    /// The failing criterion, as a person reads it.
    pub criterion: String,
    /// Its value.
    pub value: f64,
    /// The unit of the value.
    pub unit: String,
}

/// What the traction mode decided over the run, from its commands.
#[derive(Debug, Clone, Serialize)]
pub struct TractionDecisions {
    /// Commands of the traction mode.
    pub ticks: usize,
    /// Ticks with at least one wheel spinning.
    pub spin_ticks: usize,
    /// Ticks with at least one wheel's torque reduced by its spin cap.
    pub spin_limited_ticks: usize,
    /// Ticks each wheel's torque was reduced by its spin cap, by wheel name in wheel order.
    pub spin_limited_wheel_ticks: InOrder<usize>,
    /// Ticks with at least one wheel stalled (turning slower than it rolls).
    pub stall_ticks: usize,
    /// µ̂ per wheel in the last command, by wheel name in wheel order.
    pub mu_hat_final: InOrder<Option<f64>>,
    /// Lowest set-point scale while driving forwards (slow-down and retries), `None` without one.
    pub setpoint_scale_min: Option<f64>,
    /// Ticks whose set-point scale was below 1 (slowed, backing off or retrying).
    pub slowed_ticks: usize,
    /// Recoveries started (summed over the controller's incarnations).
    pub recoveries: u64,
    /// Ticks backing off.
    pub backing_off_ticks: usize,
    /// Ticks retrying at a lower set-point.
    pub retrying_ticks: usize,
    /// Ticks retrying on the wheel-rate loops.
    pub rate_retry_ticks: usize,
    /// |heading correction| per tick (N·m).
    pub heading_correction_nm: Option<Quantiles>,
}

/// Messages per driver state.
#[derive(Debug, Clone, Serialize)]
pub struct DriverCounts {
    /// Messages.
    pub ticks: usize,
    /// Ticks in one of its safe states.
    pub safe_state_ticks: usize,
    /// Ticks per state.
    pub state_ticks: BTreeMap<String, usize>,
}

/// Slip summed since tick 0, as of the last ground-truth sample.
#[derive(Debug, Clone, Serialize)]
pub struct Slip {
    /// Its tick.
    pub tick: Option<u64>,
    /// Simulated time (s).
    pub time_s: Option<f64>,
    /// Path length of the body reference point (m).
    pub distance_m: Option<f64>,
    /// S of equation (9): the sum of the wheels' slip (m), over the wheels recorded.
    pub total_slip_m: f64,
    /// Σ|s| per wheel, by wheel name in wheel order (m).
    pub wheel_slip_m: InOrder<Option<f64>>,
}

/// Latency read from the sample headers.
#[derive(Debug, Clone, Serialize)]
pub struct Latency {
    /// Sensor sample to motor command, per tick (µs).
    pub end_to_end_us: Option<Quantiles>,
    /// Publisher to publisher within a lockstep tick, in the chain's order (none in real time).
    pub hops: Vec<Hop>,
}

/// One hop of the lockstep chain.
#[derive(Debug, Clone, Serialize)]
pub struct Hop {
    /// `simulator → sensor`, ...
    pub label: String,
    /// The publisher the hop starts at.
    pub from: String,
    /// The publisher it ends at.
    pub to: String,
    /// Whether it ends at the next tick (the simulator's physics step).
    pub next_tick: bool,
    /// Its latency (µs).
    pub latency_us: Quantiles,
}
