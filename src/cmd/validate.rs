//! `rover validate-model [FILE] [--set k=v]... [--poses N] [--seed S] [--json]`: the quasi-static
//! model against the physics (issue 4, check 1).
//!
//! For each seeded pose the rover is dropped onto the terrain and settles with its brakes on
//! while the sensor and estimator libraries run on the simulator's raw readings, as the stack
//! would; the optimiser (`[optimiser] solver`) then solves the *estimated* state, its torques
//! are applied and held, and after [`HOLD_SETTLE_S`] a [`WINDOW_S`] window follows in which
//! the rover must not move more than [`DRIFT_BOUND_M`] and at whose end rapier's contact normal
//! forces must agree with the optimiser's predicted normal forces within [`NORMAL_BOUND_FRAC`]
//! of the rover's weight, per wheel. The same comparison for the *true* state (the simulator's
//! ground truth at the end of the window, the held torques) is reported alongside: it separates
//! model error from estimation error.
//!
//! Poses: half on type-1 and half on type-2 terrains ([`POSES_PER_TERRAIN`] per terrain seed,
//! seeds from `terrain.seed` up), or all on the launch file's terrain when it is not `flat` or
//! `--set terrain.kind=...` is given. A pose that does not fit the model (a wheel in the air,
//! the body on the ground, a link at its end stop), whose state the optimiser cannot solve
//! (infeasible, degenerate), or that needs more friction than the terrain has, is resampled on
//! the same terrain; the counts are reported.

use crate::cmd::common::LaunchArgs;
use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use optimiser::model::{COL_L_FRONT, COL_L_REAR, col_n, col_t};
use optimiser::{Optimiser, RoverModel, RoverState, Solution, status_name};
use rover_config::{LaunchConfig, TerrainKind};
use serde::Serialize;
use shm_types::{SimTruth, SolveStatus, State, WHEELS, Wheel};
use simulator::validate::{DriftMeter, Pose, PoseSampler, Unfit, check_resting, place};
use simulator::{GRAVITY, Simulator, Terrain};
use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Per-wheel bound on |N_model − N_rapier| as a fraction of the rover's weight.
pub const NORMAL_BOUND_FRAC: f64 = 0.05;
/// Bound on the rover's motion over the window (m).
pub const DRIFT_BOUND_M: f64 = 1.0e-3;
/// Braked settling with the estimator running, after the drop (s).
pub const BRAKE_S: f64 = 0.3;
/// Held torques before the window starts (s): contact forces redistribute.
pub const HOLD_SETTLE_S: f64 = 0.5;
/// The window over which the drift is measured (s).
pub const WINDOW_S: f64 = 2.0;
/// Measured normal forces are averaged over this many last ticks of the window.
pub const AVERAGE_TICKS: usize = 10;
/// Poses drawn on each generated terrain seed.
pub const POSES_PER_TERRAIN: usize = 5;
/// Samples tried per pose before giving up.
pub const MAX_ATTEMPTS: usize = 40;

/// Arguments of `rover validate-model`.
#[derive(clap::Args, Debug)]
pub struct ValidateArgs {
    /// Launch description and overrides; `--set terrain.kind=...` (or a launch file whose
    /// terrain is not flat) puts every pose on that terrain.
    #[command(flatten)]
    pub launch: LaunchArgs,
    /// Number of poses.
    #[arg(long, default_value_t = 50)]
    pub poses: usize,
    /// Seed of the pose generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: the machine's cores, at most 4).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// One validated pose.
#[derive(Debug, Clone, Serialize)]
pub struct PoseResult {
    /// Pose number (0-based).
    pub pose: usize,
    /// Terrain kind.
    pub terrain: String,
    /// Terrain seed.
    pub terrain_seed: u64,
    /// Reference point x, y (m) and heading (degrees).
    pub x_m: f64,
    /// See `x_m`.
    pub y_m: f64,
    /// See `x_m`.
    pub yaw_deg: f64,
    /// Samples drawn for this pose (1 = the first fitted).
    pub attempts: usize,
    /// Optimiser status for the estimated state.
    pub status: String,
    /// Friction the optimal torques need.
    pub mu: f64,
    /// Held torques (N·m, wheel order).
    pub torques_nm: [f64; WHEELS],
    /// Normal forces rapier measured (N, mean of the last ticks of the window).
    pub measured_n: [f64; WHEELS],
    /// Normal forces the optimiser predicted for the estimated state (N).
    pub predicted_n: [f64; WHEELS],
    /// Normal forces the model gives for the true state and the held torques (N).
    pub predicted_true_n: [f64; WHEELS],
    /// |predicted − measured| / weight per wheel (estimated state).
    pub error_frac_weight: [f64; WHEELS],
    /// Largest of `error_frac_weight`.
    pub worst_error_frac_weight: f64,
    /// Wheel of `worst_error_frac_weight`.
    pub worst_wheel: &'static str,
    /// Largest |predicted_true − measured| / weight.
    pub worst_true_error_frac_weight: f64,
    /// Largest estimated-minus-true angle over the state vector (degrees).
    pub state_error_deg: f64,
    /// Largest displacement of the body or a wheel centre over the window (m).
    pub drift_m: f64,
}

/// The whole run.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Poses validated.
    pub poses: usize,
    /// Largest per-wheel normal force error over all poses (fraction of the weight).
    pub worst_normal_error_frac_weight: f64,
    /// Same, for the true state.
    pub worst_true_state_normal_error_frac_weight: f64,
    /// Largest drift over all poses (m).
    pub worst_drift_m: f64,
    /// The bounds checked.
    pub normal_bound_frac_weight: f64,
    /// See `normal_bound_frac_weight`.
    pub drift_bound_m: f64,
    /// The rover's weight (N) as simulated.
    pub weight_n: f64,
    /// Solver used.
    pub solver: String,
    /// Whether the model includes the link weights.
    pub include_link_weights: bool,
    /// Resampled candidate poses, by reason.
    pub resampled: BTreeMap<String, usize>,
    /// Whether every bound held.
    pub passed: bool,
    /// One line per violated bound.
    pub failures: Vec<String>,
    /// Per pose.
    pub per_pose: Vec<PoseResult>,
}

/// One slot of the run: which terrain its poses come from.
#[derive(Debug, Clone, Copy)]
struct Slot {
    terrain: usize,
}

/// Runs `rover validate-model`.
pub fn run(args: &ValidateArgs) -> anyhow::Result<()> {
    let cfg = args.launch.load()?;
    let fixed = cfg.terrain.kind != TerrainKind::Flat
        || args
            .launch
            .set
            .iter()
            .any(|s| s.split('=').next().map(str::trim) == Some("terrain.kind"));
    let bar = ProgressBar::new(args.poses as u64);
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/{len} poses [{elapsed_precise} < {eta}]")
    {
        bar.set_style(style);
    }
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .min(4)
    });
    let report = validate(&cfg, fixed, args.poses, args.seed, jobs, &|| bar.inc(1))?;
    bar.finish_and_clear();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", render(&report));
    }
    if !report.passed {
        bail!(
            "the model does not match the physics: {}",
            report.failures.join("; ")
        );
    }
    Ok(())
}

/// Validates `poses` poses. `fixed`: all on `cfg`'s terrain, else half type 1, half type 2.
pub fn validate(
    cfg: &LaunchConfig,
    fixed: bool,
    poses: usize,
    seed: u64,
    jobs: usize,
    progress: &(dyn Fn() + Sync),
) -> anyhow::Result<Report> {
    // Terrains, built once each; slot k takes its poses from terrain `slots[k].terrain`.
    let mut terrains: Vec<(rover_config::Terrain, Terrain)> = Vec::new();
    let mut slots = Vec::with_capacity(poses);
    let build = |t: &rover_config::Terrain| {
        Terrain::from_config(t).with_context(|| format!("building terrain `{:?}`", t.kind))
    };
    if fixed {
        terrains.push((cfg.terrain.clone(), build(&cfg.terrain)?));
        slots.resize(poses, Slot { terrain: 0 });
    } else {
        let mut index: BTreeMap<(u8, u64), usize> = BTreeMap::new();
        for k in 0..poses {
            let (kind, tag) = if k % 2 == 0 {
                (TerrainKind::Type1, 1u8)
            } else {
                (TerrainKind::Type2, 2u8)
            };
            let tseed = cfg.terrain.seed + ((k / 2) / POSES_PER_TERRAIN) as u64;
            let at = match index.get(&(tag, tseed)) {
                Some(&i) => i,
                None => {
                    let t = rover_config::Terrain {
                        kind,
                        seed: tseed,
                        ..cfg.terrain.clone()
                    };
                    let built = build(&t)?;
                    terrains.push((t, built));
                    index.insert((tag, tseed), terrains.len() - 1);
                    terrains.len() - 1
                }
            };
            slots.push(Slot { terrain: at });
        }
    }

    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Outcome, String>>>> = Mutex::new(vec![None; poses]);
    let jobs = jobs.clamp(1, poses.max(1));
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= poses {
                        break;
                    }
                    let (tcfg, terrain) = &terrains[slots[k].terrain];
                    let mut c = cfg.clone();
                    c.terrain = tcfg.clone();
                    let r = validate_slot(&c, terrain, k, seed).map_err(|e| format!("{e:#}"));
                    if let Ok(mut v) = results.lock() {
                        v[k] = Some(r);
                    }
                    progress();
                }
            });
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a validation worker panicked"))?;

    let weight = simulator_weight(cfg);
    let mut per_pose = Vec::with_capacity(poses);
    let mut resampled: BTreeMap<String, usize> = BTreeMap::new();
    for (k, r) in results.into_iter().enumerate() {
        let out = match r {
            Some(Ok(o)) => o,
            Some(Err(e)) => bail!("pose {k}: {e}"),
            None => bail!("pose {k}: not run"),
        };
        for (reason, n) in out.rejected {
            *resampled.entry(reason).or_default() += n;
        }
        per_pose.push(out.result);
    }
    let worst = |f: &dyn Fn(&PoseResult) -> f64| per_pose.iter().map(f).fold(0.0, f64::max);
    let mut failures = Vec::new();
    for p in &per_pose {
        if !(p.worst_error_frac_weight <= NORMAL_BOUND_FRAC) {
            failures.push(format!(
                "pose {} ({} seed {}, x {:.3} y {:.3} yaw {:.1}°), {} wheel: normal force error \
                 {:.1}% of the weight (model {:.2} N, rapier {:.2} N) exceeds {:.0}%",
                p.pose,
                p.terrain,
                p.terrain_seed,
                p.x_m,
                p.y_m,
                p.yaw_deg,
                p.worst_wheel,
                100.0 * p.worst_error_frac_weight,
                p.predicted_n[wheel_index(p.worst_wheel)],
                p.measured_n[wheel_index(p.worst_wheel)],
                100.0 * NORMAL_BOUND_FRAC
            ));
        }
        if !(p.drift_m <= DRIFT_BOUND_M) {
            failures.push(format!(
                "pose {} ({} seed {}, x {:.3} y {:.3} yaw {:.1}°): the rover moved {:.2} mm in \
                 {WINDOW_S} s (bound {:.1} mm)",
                p.pose,
                p.terrain,
                p.terrain_seed,
                p.x_m,
                p.y_m,
                p.yaw_deg,
                p.drift_m * 1e3,
                DRIFT_BOUND_M * 1e3
            ));
        }
    }
    Ok(Report {
        poses,
        worst_normal_error_frac_weight: worst(&|p| p.worst_error_frac_weight),
        worst_true_state_normal_error_frac_weight: worst(&|p| p.worst_true_error_frac_weight),
        worst_drift_m: worst(&|p| p.drift_m),
        normal_bound_frac_weight: NORMAL_BOUND_FRAC,
        drift_bound_m: DRIFT_BOUND_M,
        weight_n: weight,
        solver: format!("{:?}", cfg.optimiser.solver).to_lowercase(),
        include_link_weights: cfg.model.include_link_weights,
        resampled,
        passed: failures.is_empty(),
        failures,
        per_pose,
    })
}

fn wheel_index(name: &str) -> usize {
    Wheel::ALL
        .iter()
        .position(|w| w.name() == name)
        .unwrap_or(0)
}

/// The rover's weight as simulated (every link, N).
fn simulator_weight(cfg: &LaunchConfig) -> f64 {
    cfg.rover.total_mass() * GRAVITY
}

#[derive(Debug, Clone)]
struct Outcome {
    result: PoseResult,
    rejected: BTreeMap<String, usize>,
}

/// The stack's sensing chain run in-process on the simulator's raw readings.
struct Chain {
    conv: sensor::SensorConverter,
    est: estimator::Estimator,
    hw: shm_types::HwSensors,
    sensors: shm_types::Sensors,
    truth: SimTruth,
    state: State,
    dt: f64,
}

impl Chain {
    fn new(cfg: &LaunchConfig) -> Self {
        Self {
            conv: sensor::SensorConverter::new(cfg),
            est: estimator::Estimator::new(cfg),
            hw: simulator::blank_hw_sensors(),
            sensors: sensor::blank_sensors(),
            truth: simulator::blank_truth(),
            state: estimator::blank_state(),
            dt: cfg.stack.control_dt(),
        }
    }

    /// Senses the current tick and updates the estimate.
    fn sense(&mut self, sim: &mut Simulator) {
        sim.sense(&mut self.hw, &mut self.truth);
        self.conv.convert(&self.hw, self.dt, &mut self.sensors);
        self.est.update(&self.sensors, &mut self.state);
    }
}

fn ticks(seconds: f64, cfg: &LaunchConfig) -> usize {
    (seconds * cfg.stack.control_hz).round().max(1.0) as usize
}

fn true_state(t: &SimTruth) -> RoverState {
    RoverState {
        contact_angle: t.contact_angle_rad,
        bogie: t.bogie_rad,
        fork: t.fork_rad,
        roll: t.rpy_rad[0],
        pitch: t.rpy_rad[1],
    }
}

fn state_error_deg(a: &RoverState, b: &RoverState) -> f64 {
    let (fa, fb) = (a.fields(), b.fields());
    fa.iter()
        .zip(fb.iter())
        .map(|(x, y)| (x.1 - y.1).abs().to_degrees())
        .fold(0.0, f64::max)
}

/// Draws poses for slot `k` until one fits, then validates it.
fn validate_slot(
    cfg: &LaunchConfig,
    terrain: &Terrain,
    k: usize,
    seed: u64,
) -> anyhow::Result<Outcome> {
    let slot_seed = seed
        .wrapping_mul(0x9e37_79b9_7f4a_7c15)
        .wrapping_add(k as u64);
    let mut sampler = PoseSampler::new(slot_seed, terrain, cfg);
    let mut opt = Optimiser::from_config(cfg);
    let weight = simulator_weight(cfg);
    let mut rejected: BTreeMap<String, usize> = BTreeMap::new();
    for attempt in 1..=MAX_ATTEMPTS {
        let pose = sampler.next_pose();
        match try_pose(cfg, terrain, pose, &mut opt, weight)? {
            Ok(mut result) => {
                result.pose = k;
                result.attempts = attempt;
                return Ok(Outcome { result, rejected });
            }
            Err(reason) => *rejected.entry(reason).or_default() += 1,
        }
    }
    bail!(
        "no fitting pose in {MAX_ATTEMPTS} samples on terrain `{:?}` seed {} (rejected: {:?})",
        cfg.terrain.kind,
        cfg.terrain.seed,
        rejected
    )
}

/// One pose: `Ok(Err(reason))` when it does not fit the model and must be resampled.
fn try_pose(
    cfg: &LaunchConfig,
    terrain: &Terrain,
    pose: Pose,
    opt: &mut Optimiser,
    weight: f64,
) -> anyhow::Result<Result<PoseResult, String>> {
    let mut sim = place(cfg, terrain, pose).context("building the simulated world")?;
    let mut chain = Chain::new(cfg);
    // Braked, the estimator converging on the raw readings.
    for _ in 0..ticks(BRAKE_S, cfg) {
        chain.sense(&mut sim);
        sim.step(None);
    }
    chain.sense(&mut sim);
    if let Some(u) = check_resting(&sim, &chain.truth, &cfg.rover) {
        return Ok(Err(u.tag().to_string()));
    }
    let est = if std::env::var("VTRUE").is_ok() { true_state(&chain.truth) } else { RoverState::from(&chain.state) };
    opt.reset();
    let sol = opt.solve(&est);
    match sol.status {
        SolveStatus::Infeasible => return Ok(Err("infeasible".into())),
        SolveStatus::Degenerate => return Ok(Err("degenerate".into())),
        SolveStatus::BadInput => return Ok(Err("bad_input".into())),
        _ => {}
    }
    if !(sol.mu <= cfg.terrain.friction) {
        return Ok(Err("needs_more_friction".into()));
    }
    let vmode: u32 = std::env::var("VMODE").ok().and_then(|v| v.parse().ok()).unwrap_or(0);
    let vsettle: f64 = std::env::var("VSETTLE").ok().and_then(|v| v.parse().ok()).unwrap_or(HOLD_SETTLE_S);
    let mut ctl_cfg = cfg.clone();
    ctl_cfg.controller.mode = rover_config::ControllerMode::Torque;
    ctl_cfg.controller.speed_mps = 0.0;
    let mut ctl = controller::Controller::new(&ctl_cfg);
    let mut cmd = controller::blank_cmd();
    let mut sol = sol;
    let mut torques = sol.torques;
    let dt = cfg.stack.control_dt();
    let mut loop_step = |sim: &mut Simulator, chain: &mut Chain, opt: &mut Optimiser, sol: &mut Solution| {
        let st = chain.state;
        *sol = opt.solve(&RoverState::from(&st));
        let t = sol.to_torques(st.header, 0);
        ctl.update(&st, Some(&t), st.header.tick, dt, &mut cmd);
        sim.step_torques(&cmd.torque_nm);
        chain.sense(sim);
        (cmd.torque_nm, cmd.mc_nm)
    };
    let mut mc = 0.0;
    for _ in 0..ticks(vsettle, cfg) {
        if vmode == 0 {
            sim.step_torques(&torques);
            chain.sense(&mut sim);
        } else {
            (torques, mc) = loop_step(&mut sim, &mut chain, opt, &mut sol);
        }
    }
    if vmode > 0 && std::env::var("VTRACE").is_ok() {
        eprintln!("LOOP x {:.3} mc {:.5} torques {:?} mo {:?}", pose.xy_m[0], mc, torques, sol.torques);
    }
    let mut drift = DriftMeter::new(&chain.truth);
    let n = ticks(WINDOW_S, cfg);
    let mut measured = [0.0; WHEELS];
    let avg = AVERAGE_TICKS.min(n);
    for tick in 0..n {
        if vmode == 2 {
            loop_step(&mut sim, &mut chain, opt, &mut sol);
        } else {
            sim.step_torques(&torques);
            chain.sense(&mut sim);
        }
        let d = drift.update(&chain.truth);
        if std::env::var("VTRACE").is_ok() && tick % 20 == 0 {
            let t = &chain.truth;
            eprintln!(
                "TRACE x {:.3} y {:.3} t {tick} d {:.4}mm v {:?} w {:?} slip {:?} lat {:?} trac {:?} N {:?}",
                pose.xy_m[0], pose.xy_m[1], d * 1e3,
                t.velocity_mps.map(|v| (v * 1e6).round() / 1e3),
                t.wheel_angle_rad.map(|v| (v * 1e4).round() / 1e4),
                t.wheel_slip_total_m.map(|v| (v * 1e6).round() / 1e3),
                t.lateral_n.map(|v| (v * 10.0).round() / 10.0),
                t.traction_n.map(|v| (v * 10.0).round() / 10.0),
                t.normal_n.map(|v| (v * 10.0).round() / 10.0),
            );
        }
        if tick + avg >= n {
            for (m, v) in measured.iter_mut().zip(chain.truth.normal_n) {
                *m += v / avg as f64;
            }
        }
    }
    if let Some(Unfit::WheelInAir(w)) = check_resting(&sim, &chain.truth, &cfg.rover) {
        // A wheel lifted under the held torques: the model said it carries load.
        tracing::debug!("the {} wheel lifted under the held torques", w.name());
    }
    let truth_state = true_state(&chain.truth);
    if std::env::var("VTRACE").is_ok() {
        let t = &chain.truth;
        if let Ok(mm) = opt.model().build(&truth_state) {
            let mut u = [0.0; optimiser::UNKNOWNS];
            for w in Wheel::ALL {
                let i = w.index();
                u[col_n(w)] = t.normal_n[i];
                u[col_t(w)] = t.traction_n[i];
                u[optimiser::model::col_m(w)] = torques[i];
            }
            u[COL_L_FRONT] = t.lateral_n[0];
            u[COL_L_REAR] = t.lateral_n[5];
            let res: Vec<f64> = (0..9).map(|r| {
                let mut a = -mm.r[r];
                for j in 0..optimiser::UNKNOWNS { a += mm.m[r][j] * u[j]; }
                (a * 1000.0).round() / 1000.0
            }).collect();
            eprintln!("RESID x {:.3} {:?} torques/R {:?} lat {:?} true {:?}", pose.xy_m[0], res,
                torques.map(|m| (m / opt.model().radius() * 100.0).round() / 100.0),
                t.lateral_n.map(|v| (v * 10.0).round() / 10.0),
                truth_state);
        }
    }
    let predicted_true = model_normals(opt.model(), &truth_state, &torques)
        .unwrap_or([f64::NAN; WHEELS]);
    Ok(Ok(pose_result(
        cfg,
        pose,
        &sol,
        measured,
        predicted_true,
        state_error_deg(&est, &true_state(&chain.truth)),
        drift.max_m(),
        weight,
    )))
}

#[allow(clippy::too_many_arguments)]
fn pose_result(
    cfg: &LaunchConfig,
    pose: Pose,
    sol: &Solution,
    measured: [f64; WHEELS],
    predicted_true: [f64; WHEELS],
    state_error_deg: f64,
    drift_m: f64,
    weight: f64,
) -> PoseResult {
    let err: [f64; WHEELS] = std::array::from_fn(|i| (sol.normal[i] - measured[i]).abs() / weight);
    let (wi, we) = err
        .iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |(bi, be), (i, &e)| {
            if e > be || e.is_nan() { (i, e) } else { (bi, be) }
        });
    let true_err = (0..WHEELS)
        .map(|i| (predicted_true[i] - measured[i]).abs() / weight)
        .fold(0.0, |a: f64, e| if e.is_nan() { f64::INFINITY } else { a.max(e) });
    PoseResult {
        pose: 0,
        terrain: format!("{:?}", cfg.terrain.kind).to_lowercase(),
        terrain_seed: cfg.terrain.seed,
        x_m: pose.xy_m[0],
        y_m: pose.xy_m[1],
        yaw_deg: pose.yaw_deg,
        attempts: 1,
        status: status_name(sol.status).to_string(),
        mu: sol.mu,
        torques_nm: sol.torques,
        measured_n: measured,
        predicted_n: sol.normal,
        predicted_true_n: predicted_true,
        error_frac_weight: err,
        worst_error_frac_weight: we,
        worst_wheel: Wheel::ALL[wi].name(),
        worst_true_error_frac_weight: true_err,
        state_error_deg,
        drift_m,
    }
}

/// The model's normal forces for `state` with the motor torques held at `torques`: the nine
/// force and moment equations (whole rover, bogies, fork) with `T_i = M_i / R`, solved for the
/// six normal and two lateral forces by least squares on row-normalised equations (exact when
/// the torques balance the state; the torques were solved for the estimated state, and the true
/// state differs from it slightly).
pub fn model_normals(
    model: &RoverModel,
    state: &RoverState,
    torques: &[f64; WHEELS],
) -> Result<[f64; WHEELS], optimiser::ModelError> {
    const ROWS: usize = 9;
    const COLS: usize = WHEELS + 2;
    let mm = model.build(state)?;
    let radius = model.radius();
    let cols: [usize; COLS] = std::array::from_fn(|j| match j {
        j if j < WHEELS => col_n(Wheel::ALL[j]),
        6 => COL_L_FRONT,
        _ => COL_L_REAR,
    });
    let mut a = [[0.0; COLS]; ROWS];
    let mut b = [0.0; ROWS];
    for r in 0..ROWS {
        let mut rhs = mm.r[r];
        for w in Wheel::ALL {
            rhs -= mm.m[r][col_t(w)] * torques[w.index()] / radius;
        }
        let row: [f64; COLS] = std::array::from_fn(|j| mm.m[r][cols[j]]);
        let scale = row.iter().map(|x| x * x).sum::<f64>().sqrt();
        let s = if scale > 0.0 { 1.0 / scale } else { 1.0 };
        a[r] = row.map(|x| x * s);
        b[r] = rhs * s;
    }
    // Normal equations (AᵀA) x = Aᵀb, Gaussian elimination with partial pivoting.
    let mut n = [[0.0; COLS + 1]; COLS];
    for i in 0..COLS {
        for j in 0..COLS {
            n[i][j] = (0..ROWS).map(|r| a[r][i] * a[r][j]).sum();
        }
        n[i][COLS] = (0..ROWS).map(|r| a[r][i] * b[r]).sum();
    }
    for c in 0..COLS {
        let p = (c..COLS)
            .max_by(|&x, &y| n[x][c].abs().total_cmp(&n[y][c].abs()))
            .unwrap_or(c);
        n.swap(c, p);
        let d = n[c][c];
        if d.abs() < 1e-12 {
            return Ok([f64::NAN; WHEELS]);
        }
        for r in 0..COLS {
            if r != c {
                let f = n[r][c] / d;
                for j in c..=COLS {
                    n[r][j] -= f * n[c][j];
                }
            }
        }
    }
    Ok(std::array::from_fn(|i| n[i][COLS] / n[i][i]))
}

/// The text report.
pub fn render(r: &Report) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "quasi-static model vs rapier: {} poses, solver {}, link weights {}, weight {:.1} N",
        r.poses,
        r.solver,
        if r.include_link_weights {
            "modelled"
        } else {
            "neglected"
        },
        r.weight_n
    );
    let _ = writeln!(
        s,
        "{:>4} {:>6} {:>4} {:>7} {:>7} {:>7} {:>6} {:>10} {:>11} {:>10} {:>9} {:>9}",
        "pose",
        "kind",
        "seed",
        "x m",
        "y m",
        "yaw°",
        "mu",
        "err est %W",
        "worst wheel",
        "err true %W",
        "state°",
        "drift mm"
    );
    for p in &r.per_pose {
        let _ = writeln!(
            s,
            "{:>4} {:>6} {:>4} {:>7.3} {:>7.3} {:>7.1} {:>6.3} {:>10.2} {:>11} {:>10.2} {:>9.2} {:>9.4}",
            p.pose,
            p.terrain,
            p.terrain_seed,
            p.x_m,
            p.y_m,
            p.yaw_deg,
            p.mu,
            100.0 * p.worst_error_frac_weight,
            p.worst_wheel,
            100.0 * p.worst_true_error_frac_weight,
            p.state_error_deg,
            p.drift_m * 1e3
        );
    }
    let _ = writeln!(
        s,
        "worst normal force error: {:.2}% of the weight for the estimated state, {:.2}% for the \
         true state (bound {:.0}%)",
        100.0 * r.worst_normal_error_frac_weight,
        100.0 * r.worst_true_state_normal_error_frac_weight,
        100.0 * r.normal_bound_frac_weight
    );
    let _ = writeln!(
        s,
        "worst drift: {:.4} mm in {WINDOW_S} s (bound {:.1} mm)",
        r.worst_drift_m * 1e3,
        r.drift_bound_m * 1e3
    );
    if r.resampled.is_empty() {
        let _ = writeln!(s, "resampled: none");
    } else {
        let list: Vec<String> = r.resampled.iter().map(|(k, v)| format!("{k} {v}")).collect();
        let _ = writeln!(s, "resampled: {}", list.join(", "));
    }
    let _ = writeln!(s, "{}", if r.passed { "PASS" } else { "FAIL" });
    s
}
