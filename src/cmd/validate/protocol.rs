//! The validation protocol: terrains and poses, each pose dropped, held at rest by the stack's
//! torque controller and measured over the window.

use super::model::{state_error, true_state, weight};
use super::report::{PoseResult, Report, exceeds, failures};
use super::*;
use anyhow::{Context, bail};
use optimiser::{Optimiser, RoverState, Solution, status_name};
use rover_chain::Chain;
use rover_config::{ControllerMode, LaunchConfig, TerrainKind};
use shm_types::{HwSensors, SimTruth, SolveStatus, WHEELS, Wheel};
use simulator::validate::{DriftMeter, Pose, PoseSampler, Unfit, check_resting, place};
use simulator::{Simulator, Terrain};
use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What to validate.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// All poses on the launch description's terrain (else half type 1, half type 2).
    pub fixed_terrain: bool,
    /// Number of poses.
    pub poses: usize,
    /// Seed of the pose generator.
    pub seed: u64,
    /// How the rover is held.
    pub hold: Hold,
    /// Worker threads.
    pub jobs: usize,
    /// Only this pose of the set.
    pub only: Option<usize>,
}

/// Validates the model on `opts.poses` poses; `progress` is called once per finished pose.
pub fn validate(
    cfg: &LaunchConfig,
    opts: &Options,
    progress: &(dyn Fn() + Sync),
) -> anyhow::Result<Report> {
    let poses = opts.poses;
    // Terrains, built once each; pose k is drawn on terrain `slots[k]`.
    let mut terrains: Vec<(rover_config::Terrain, Terrain)> = Vec::new();
    let mut slots = Vec::with_capacity(poses);
    let build = |t: &rover_config::Terrain| {
        Terrain::from_config(t).with_context(|| format!("building terrain `{:?}`", t.kind))
    };
    if opts.fixed_terrain {
        terrains.push((cfg.terrain.clone(), build(&cfg.terrain)?));
        slots.resize(poses, 0);
    } else {
        let mut index: BTreeMap<(bool, u64), usize> = BTreeMap::new();
        for k in 0..poses {
            let type1 = k % 2 == 0;
            let tseed = cfg.terrain.seed + ((k / 2) / POSES_PER_TERRAIN) as u64;
            let at = match index.get(&(type1, tseed)) {
                Some(&i) => i,
                None => {
                    let t = rover_config::Terrain {
                        kind: if type1 {
                            TerrainKind::Type1
                        } else {
                            TerrainKind::Type2
                        },
                        seed: tseed,
                        ..cfg.terrain.clone()
                    };
                    let built = build(&t)?;
                    terrains.push((t, built));
                    index.insert((type1, tseed), terrains.len() - 1);
                    terrains.len() - 1
                }
            };
            slots.push(at);
        }
    }

    let ks: Vec<usize> = match opts.only {
        Some(k) if k >= poses => {
            bail!(
                "--pose {k}: the set has poses 0 to {} (--poses {poses})",
                poses.saturating_sub(1)
            )
        }
        Some(k) => vec![k],
        None => (0..poses).collect(),
    };
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<anyhow::Result<Outcome>>>> =
        Mutex::new((0..ks.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..opts.jobs.clamp(1, ks.len().max(1)) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&k) = ks.get(i) else {
                        break;
                    };
                    let (tcfg, terrain) = &terrains[slots[k]];
                    let mut c = cfg.clone();
                    c.terrain = tcfg.clone();
                    let r = validate_slot(&c, terrain, k, opts);
                    if let Ok(mut v) = results.lock() {
                        v[i] = Some(r);
                    }
                    progress();
                }
            });
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a validation worker panicked"))?;

    let mut per_pose = Vec::with_capacity(ks.len());
    let mut resampled: BTreeMap<String, usize> = BTreeMap::new();
    for (&k, r) in ks.iter().zip(results) {
        let out = match r {
            Some(Ok(o)) => o,
            Some(Err(e)) => return Err(e.context(format!("pose {k}"))),
            None => bail!("pose {k}: not run"),
        };
        for (reason, n) in out.rejected {
            *resampled.entry(reason).or_default() += n;
        }
        per_pose.push(out.result);
    }
    let failures = failures(&per_pose);
    let worst = |f: &dyn Fn(&PoseResult) -> f64| per_pose.iter().map(f).fold(0.0, f64::max);
    let mut corrections: Vec<f64> = per_pose
        .iter()
        .map(|p| p.hold_correction_frac_weight)
        .collect();
    corrections.sort_by(f64::total_cmp);
    Ok(Report {
        poses: per_pose.len(),
        worst_normal_error_frac_weight: worst(&|p| p.worst_error_frac_weight),
        worst_drift_m: worst(&|p| p.drift_m),
        worst_true_state_normal_error_frac_weight: worst(&|p| p.worst_true_error_frac_weight),
        worst_hold_correction_frac_weight: corrections.last().copied().unwrap_or(0.0),
        median_hold_correction_frac_weight: corrections
            .get(corrections.len() / 2)
            .copied()
            .unwrap_or(0.0),
        normal_bound_frac_weight: NORMAL_BOUND_FRAC,
        drift_bound_m: DRIFT_BOUND_M,
        weight_n: weight(cfg),
        solver: format!("{:?}", cfg.optimiser.solver).to_lowercase(),
        include_link_weights: cfg.model.include_link_weights,
        hold: opts.hold,
        resampled,
        passed: failures.is_empty(),
        failures,
        per_pose,
    })
}

#[derive(Debug, Clone)]
struct Outcome {
    result: PoseResult,
    rejected: BTreeMap<String, usize>,
}

/// The stack's sensing chain on the simulator's raw readings, with the sample buffers.
struct Sensing {
    chain: Chain,
    hw: HwSensors,
    truth: SimTruth,
}

impl Sensing {
    fn new(cfg: &LaunchConfig) -> Self {
        Self {
            chain: Chain::new(cfg),
            hw: HwSensors::default(),
            truth: SimTruth::default(),
        }
    }

    /// Senses the current tick and updates the estimate.
    fn sense(&mut self, sim: &mut Simulator) {
        sim.sense(&mut self.hw, &mut self.truth);
        self.chain.sense(&self.hw);
    }

    /// The estimated state.
    fn state(&self) -> &shm_types::State {
        &self.chain.state
    }
}

/// The stack's torque controller at Vd = 0 around the optimiser.
struct Holder {
    ctl: controller::Controller,
    cmd: shm_types::WheelCmd,
    dt: f64,
}

impl Holder {
    fn new(cfg: &LaunchConfig) -> Self {
        let mut c = cfg.clone();
        c.controller.mode = ControllerMode::Torque;
        c.controller.speed_mps = 0.0;
        Self {
            ctl: controller::Controller::new(&c),
            cmd: shm_types::WheelCmd::default(),
            dt: cfg.stack.control_dt(),
        }
    }

    /// The command for this tick: `sol` solved for the estimated state, the velocity loop fed
    /// the true speed (see the module docs).
    fn command(&mut self, chain: &Sensing, sol: &Solution) -> [f64; WHEELS] {
        let mut state = *chain.state();
        state.speed_mps = chain.truth.speed_mps;
        // The speed is the truth's, so the state is valid whatever the estimator's readiness
        // (which waits for the rover to be steady: the hold is what makes it so).
        state.status = shm_types::EstimateStatus::Valid;
        let torques = sol.to_torques(state.header, 0);
        self.ctl.update(
            &state,
            Some(&torques),
            state.header.tick,
            self.dt,
            &mut self.cmd,
        );
        self.cmd.torque_nm
    }
}

fn ticks(seconds: f64, cfg: &LaunchConfig) -> usize {
    (seconds * cfg.stack.control_hz).round().max(0.0) as usize
}

/// Draws poses for slot `k` until one fits, then validates it.
fn validate_slot(
    cfg: &LaunchConfig,
    terrain: &Terrain,
    k: usize,
    opts: &Options,
) -> anyhow::Result<Outcome> {
    let slot_seed = opts
        .seed
        .wrapping_mul(0x9e37_79b9_7f4a_7c15)
        .wrapping_add(k as u64);
    let mut sampler = PoseSampler::new(slot_seed, terrain, cfg);
    let mut opt = Optimiser::from_config(cfg);
    let mut rejected: BTreeMap<String, usize> = BTreeMap::new();
    for attempt in 1..=MAX_ATTEMPTS {
        let pose = sampler.next_pose();
        match try_pose(cfg, terrain, pose, &mut opt, opts.hold)? {
            Attempt::Fits(mut result) => {
                result.pose = k;
                result.attempts = attempt;
                return Ok(Outcome {
                    result: *result,
                    rejected,
                });
            }
            Attempt::Resample(reason) => {
                *rejected.entry(reason.tag().to_string()).or_default() += 1
            }
        }
    }
    bail!(
        "no pose fits the model in {MAX_ATTEMPTS} samples on terrain `{:?}` seed {} \
         (rejected: {rejected:?})",
        cfg.terrain.kind,
        cfg.terrain.seed
    )
}

/// Why a settled pose cannot be used (it is resampled), if it cannot.
fn unusable(
    sim: &Simulator,
    chain: &Sensing,
    sol: &Solution,
    cfg: &LaunchConfig,
) -> Option<Rejection> {
    match check_resting(sim, &chain.truth, &cfg.rover) {
        // Motion is what the window measures.
        None | Some(Unfit::Moving { .. }) => {}
        Some(u) => return Some(Rejection::Unfit(u)),
    }
    match sol.status {
        SolveStatus::Infeasible | SolveStatus::Degenerate | SolveStatus::BadInput => {
            Some(Rejection::Solver(sol.status))
        }
        _ if exceeds(sol.mu, cfg.terrain.friction) => Some(Rejection::NeedsMoreFriction),
        _ => None,
    }
}

/// Why a settled pose is drawn again.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rejection {
    /// It does not fit the model (a wheel in the air, the body on the ground, a link at a stop).
    Unfit(Unfit),
    /// The optimiser finds no usable solution for its state.
    Solver(SolveStatus),
    /// Its optimum needs more friction than `terrain.friction`.
    NeedsMoreFriction,
}

impl Rejection {
    /// The name the report counts it under.
    fn tag(&self) -> &'static str {
        match self {
            Self::Unfit(u) => u.tag(),
            Self::Solver(s) => status_name(*s),
            Self::NeedsMoreFriction => "needs_more_friction",
        }
    }
}

/// What one drawn pose gives.
#[derive(Debug)]
enum Attempt {
    /// It fits: the measurements.
    Fits(Box<PoseResult>),
    /// It must be drawn again.
    Resample(Rejection),
}

/// One pose: measured when it fits the model.
fn try_pose(
    cfg: &LaunchConfig,
    terrain: &Terrain,
    pose: Pose,
    opt: &mut Optimiser,
    hold: Hold,
) -> anyhow::Result<Attempt> {
    // Dropped with no braked settling: the stack's torques hold it from the first tick.
    let mut placed = cfg.clone();
    placed.sim.settle_s = 0.0;
    let mut sim = place(&placed, terrain, pose).context("building the simulated world")?;
    let mut chain = Sensing::new(cfg);
    let mut holder = Holder::new(cfg);
    opt.reset();
    chain.sense(&mut sim);
    let mut sol = opt.solve(&RoverState::from(chain.state()));
    let mut applied = sol.torques;
    // Landing under the optimal torques alone (the loop would integrate the landing into a
    // position offset that takes its slow time constant to unwind), then, for the
    // velocity-loop hold, settling with the loop.
    let settle = match hold {
        Hold::VelocityLoop => SETTLE_S,
        Hold::Torques => 0.0,
    };
    let land = ticks(LAND_S, cfg);
    for tick in 0..land + ticks(settle, cfg) {
        applied = if tick < land {
            sol.torques
        } else {
            holder.command(&chain, &sol)
        };
        sim.step_torques(&applied);
        chain.sense(&mut sim);
        sol = opt.solve(&RoverState::from(chain.state()));
    }
    if let Some(reason) = unusable(&sim, &chain, &sol, cfg) {
        return Ok(Attempt::Resample(reason));
    }
    if hold == Hold::Torques {
        // Frozen from here on.
        applied = sol.torques;
        for _ in 0..ticks(FROZEN_SETTLE_S, cfg) {
            sim.step_torques(&applied);
            chain.sense(&mut sim);
        }
    }

    let mut drift = DriftMeter::new(&chain.truth);
    let slip0: f64 = chain.truth.wheel_slip_total_m.iter().sum();
    let n = ticks(WINDOW_S, cfg).max(1);
    let avg = AVERAGE_TICKS.clamp(1, n);
    let mut measured = [0.0; WHEELS];
    let mut predicted = [0.0; WHEELS];
    let mut last = sol;
    for tick in 0..n {
        if hold == Hold::VelocityLoop {
            applied = holder.command(&chain, &sol);
        }
        sim.step_torques(&applied);
        chain.sense(&mut sim);
        drift.update(&chain.truth);
        if hold == Hold::VelocityLoop {
            sol = opt.solve(&RoverState::from(chain.state()));
        }
        if tick + avg >= n {
            for i in 0..WHEELS {
                measured[i] += chain.truth.normal_n[i] / avg as f64;
                predicted[i] += sol.normal[i] / avg as f64;
            }
            last = sol;
        }
    }
    let slip = chain.truth.wheel_slip_total_m.iter().sum::<f64>() - slip0;
    let est = RoverState::from(chain.state());
    let truth = true_state(&chain.truth);
    let predicted_true = opt
        .model()
        .normals_for_torques(&truth, &applied)
        .unwrap_or([f64::NAN; WHEELS]);
    let w = weight(cfg);
    let radius = cfg.rover.wheel_radius();
    let correction = (0..WHEELS)
        .map(|i| (applied[i] - last.torques[i]).abs() / radius)
        .sum::<f64>()
        / w;
    let err: [f64; WHEELS] = std::array::from_fn(|i| (predicted[i] - measured[i]).abs() / w);
    let wi = (0..WHEELS)
        .max_by(|&a, &b| err[a].total_cmp(&err[b]))
        .unwrap_or(0);
    let worst = if err.iter().any(|e| e.is_nan()) {
        f64::NAN
    } else {
        err[wi]
    };
    let true_err = (0..WHEELS)
        .map(|i| (predicted_true[i] - measured[i]).abs() / w)
        .fold(
            0.0,
            |a: f64, e| if e.is_nan() { f64::INFINITY } else { a.max(e) },
        );
    let (state_err, state_field) = state_error(&est, &truth);
    Ok(Attempt::Fits(Box::new(PoseResult {
        pose: 0,
        terrain: format!("{:?}", cfg.terrain.kind).to_lowercase(),
        terrain_seed: cfg.terrain.seed,
        x_m: pose.xy_m[0],
        y_m: pose.xy_m[1],
        yaw_deg: pose.yaw_deg,
        attempts: 1,
        status: status_name(last.status).to_string(),
        mu: last.mu,
        optimal_nm: last.torques,
        applied_nm: applied,
        hold_correction_frac_weight: correction,
        measured_n: measured,
        predicted_n: predicted,
        predicted_true_n: predicted_true,
        error_frac_weight: err,
        worst_error_frac_weight: worst,
        worst_wheel: Wheel::ALL[wi],
        worst_true_error_frac_weight: true_err,
        state_error_deg: state_err,
        state_error_field: state_field,
        drift_m: drift.max_m(),
        window_slip_m: slip,
    })))
}
