//! The process-facing optimiser: one call per tick, never panics, heap-free in steady state
//! (solver `exact` on the dense path).
//!
//! ```
//! use optimiser::{Optimiser, RoverState, SolverKind};
//! use shm_types::SolveStatus;
//! let cfg = rover_config::LaunchConfig::default();
//! let mut opt = Optimiser::new(&cfg.rover, &cfg.model, SolverKind::Exact);
//! let sol = opt.solve(&RoverState::plane(0.0, 10f64.to_radians()));
//! assert_eq!(sol.status, SolveStatus::Optimal);
//! assert!((sol.mu - 10f64.to_radians().tan()).abs() < 1e-9);
//! ```

use crate::exact::{self, ExactEnd, ExactOutcome, StartKind, Warm};
use crate::lp::Lp;
use crate::model::{Forces, ModelError, ModelMatrices, RoverModel, RoverState, UNKNOWNS};
use crate::paper::{self, PaperTrace};
use crate::problem::{Problem, Z};
use rover_config::{LaunchConfig, SolverKind};
use shm_types::{Header, SolveStatus, Solver, Torques, WHEELS};

/// Which LP engine the exact solver uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// The dense active-set LP (fast, warm-started), falling back to clarabel if it fails.
    #[default]
    Dense,
    /// clarabel for every LP (the reference; no warm start).
    Clarabel,
}

/// Tunables of an [`Optimiser`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// LP engine of `exact` (and of the 2D start of `exact3d`).
    pub backend: Backend,
    /// Carry the previous optimal vertex and ratio to the next solve.
    pub warm_start: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            backend: Backend::Dense,
            warm_start: true,
        }
    }
}

/// What produced a [`Solution`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// No optimisation (equal torques, or a fallback).
    None,
    /// Dense active-set LPs.
    Dense,
    /// clarabel LPs / SOCPs.
    Clarabel,
    /// The paper's chain.
    Paper,
}

/// The answer for one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// The solver that was asked for.
    pub solver: SolverKind,
    /// Outcome.
    pub status: SolveStatus,
    /// Motor torques M (N·m, forward positive), wheel order.
    pub torques: [f64; WHEELS],
    /// Predicted normal forces N (N).
    pub normal: [f64; WHEELS],
    /// Predicted traction forces T (N).
    pub traction: [f64; WHEELS],
    /// Predicted lateral forces of the front and rear wheels (N).
    pub lateral: [f64; 2],
    /// The achieved objective: `max_i |T_i|/N_i` (`exact3d`: with `‖(T_i, L_i)‖` for the front
    /// and rear wheels). +∞ when a wheel has N ≤ 0 (possible only for infeasible, degenerate or
    /// bad-input answers).
    pub mu: f64,
    /// Certified lower bound on the optimum (`exact`, `exact3d` when optimal); otherwise `mu`.
    pub lower_bound: f64,
    /// LPs (or SOCPs) solved, phase one included; for `paper`, fixed-point plus gradient steps.
    pub iterations: u32,
    /// Simplex pivots (dense) or interior-point iterations (clarabel).
    pub pivots: u32,
    /// Engine that produced the answer.
    pub engine: Engine,
    /// Where the exact solver started (None for the other solvers).
    pub start: Option<StartKind>,
    /// Branch counts of the paper chain.
    pub paper: Option<PaperTrace>,
    /// The model error behind a `BadInput` or `Degenerate` status.
    pub error: Option<ModelError>,
}

impl Solution {
    /// The forces and torques.
    pub fn forces(&self) -> Forces {
        Forces {
            normal: self.normal,
            traction: self.traction,
            lateral: self.lateral,
            torque: self.torques,
        }
    }

    /// The unknown vector `U` of the model.
    pub fn unknowns(&self) -> [f64; UNKNOWNS] {
        self.forces().unknowns()
    }

    /// `mu − lower_bound`.
    pub fn gap(&self) -> f64 {
        self.mu - self.lower_bound
    }

    /// True when the torques satisfy saturation and the normal force minimum (status
    /// `Optimal`, `Feasible` or `EqualTorques`).
    pub fn is_feasible(&self) -> bool {
        matches!(
            self.status,
            SolveStatus::Optimal | SolveStatus::Feasible | SolveStatus::EqualTorques
        )
    }

    /// The `rover/torques` sample for this solution.
    pub fn to_torques(&self, header: Header, solve_ns: u64) -> Torques {
        Torques {
            header,
            solver: solver_tag(self.solver),
            status: self.status,
            torque_nm: self.torques,
            normal_n: self.normal,
            traction_n: self.traction,
            lateral_n: self.lateral,
            mu: self.mu,
            lower_bound: self.lower_bound,
            solve_ns,
            iterations: self.iterations,
            reserved2: 0,
        }
    }
}

/// The shared-memory tag of a solver kind.
pub fn solver_tag(kind: SolverKind) -> Solver {
    match kind {
        SolverKind::Equal => Solver::Equal,
        SolverKind::Paper => Solver::Paper,
        SolverKind::Exact => Solver::Exact,
        SolverKind::Exact3d => Solver::Exact3d,
    }
}

/// The snake_case name of a status (JSON, CSV, summaries).
pub fn status_name(s: SolveStatus) -> &'static str {
    match s {
        SolveStatus::EqualTorques => "equal_torques",
        SolveStatus::Optimal => "optimal",
        SolveStatus::Feasible => "feasible",
        SolveStatus::Infeasible => "infeasible",
        SolveStatus::Degenerate => "degenerate",
        SolveStatus::BadInput => "bad_input",
    }
}

/// Torque optimiser for one rover: build the model for each state and solve it.
#[derive(Debug, Clone)]
pub struct Optimiser {
    model: RoverModel,
    kind: SolverKind,
    settings: Settings,
    lp: Lp,
    warm: Option<Warm>,
    last_model: Option<ModelMatrices>,
}

impl Optimiser {
    /// An optimiser for `rover` and the model switches, running `kind`.
    pub fn new(rover: &rover_config::Rover, model: &rover_config::Model, kind: SolverKind) -> Self {
        Self::with_settings(rover, model, kind, Settings::default())
    }

    /// As [`Optimiser::new`] with explicit settings.
    pub fn with_settings(
        rover: &rover_config::Rover,
        model: &rover_config::Model,
        kind: SolverKind,
        settings: Settings,
    ) -> Self {
        Self {
            model: RoverModel::new(rover, model),
            kind,
            settings,
            lp: Lp::default(),
            warm: None,
            last_model: None,
        }
    }

    /// The optimiser the launch description asks for (`[optimiser] solver`).
    /// `controller.mode = "torque-equal"` runs the `equal` solver whatever `optimiser.solver`
    /// says: that mode is torque control with equal quasi-static torques.
    pub fn from_config(cfg: &LaunchConfig) -> Self {
        let solver = if cfg.controller.mode == rover_config::ControllerMode::TorqueEqual {
            SolverKind::Equal
        } else {
            cfg.optimiser.solver
        };
        Self::new(&cfg.rover, &cfg.model, solver)
    }

    /// The model builder.
    pub fn model(&self) -> &RoverModel {
        &self.model
    }

    /// The solver kind.
    pub fn kind(&self) -> SolverKind {
        self.kind
    }

    /// Settings.
    pub fn settings(&self) -> Settings {
        self.settings
    }

    /// Forgets the warm start (the next solve is cold).
    pub fn reset(&mut self) {
        self.warm = None;
    }

    /// The model of the last solved state (None after a bad input or degenerate state).
    pub fn last_model(&self) -> Option<&ModelMatrices> {
        self.last_model.as_ref()
    }

    /// Solves one state. Never panics: invalid input gives `BadInput` and degenerate geometry
    /// `Degenerate`, both with equal torques (of the sanitised state, by least squares if need
    /// be) as the published answer.
    pub fn solve(&mut self, state: &RoverState) -> Solution {
        let kind = self.kind;
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.solve_inner(state))) {
            Ok(s) => s,
            Err(_) => {
                self.warm = None;
                self.last_model = None;
                let mut s = fallback(&self.model, &self.model.sanitise(state), kind);
                s.status = SolveStatus::Degenerate;
                s
            }
        }
    }

    fn solve_inner(&mut self, state: &RoverState) -> Solution {
        // Validated, a joint just past its stop clamped to it, then the rank checks.
        let mm = match self.model.build(state) {
            Ok(mm) => mm,
            Err(e) => {
                self.warm = None;
                self.last_model = None;
                let mut s = fallback(&self.model, &self.model.sanitise(state), self.kind);
                s.status = if e.is_degenerate() {
                    SolveStatus::Degenerate
                } else {
                    SolveStatus::BadInput
                };
                s.error = Some(e);
                return s;
            }
        };
        let sol = self.solve_model(&mm);
        // Reuse the stored model's storage (no allocation after the first call).
        match &mut self.last_model {
            Some(slot) => slot.clone_from(&mm),
            None => self.last_model = Some(mm),
        }
        sol
    }

    /// One tick of the optimiser process: solves a `rover/state` sample and packs the
    /// `rover/torques` sample (wall-clock solve time included, header supplied by the caller).
    /// The state's validity bits are not interpreted here: a wrapper that wants to treat an
    /// invalid channel as bad input should check `state.valid` first.
    pub fn solve_sample(&mut self, header: Header, state: &shm_types::State) -> Torques {
        let t0 = std::time::Instant::now();
        let sol = self.solve(&RoverState::from(state));
        let ns = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
        sol.to_torques(header, ns)
    }

    /// Solves an already built model (used by the sweep and benchmarks to time solvers alone).
    pub fn solve_model(&mut self, mm: &ModelMatrices) -> Solution {
        let p = Problem {
            red: mm.reduced(),
            tmax: self.model.traction_max(),
            nmin: self.model.normal_min(),
            radius: self.model.radius(),
        };
        match self.kind {
            SolverKind::Equal => solve_equal(&p, mm, self.kind),
            SolverKind::Paper => {
                let out = paper::solve(&p, &mut self.lp);
                let mut s = finish(&p, self.kind, &out.z, out.mu, out.mu);
                s.engine = Engine::Paper;
                s.paper = Some(out.trace);
                s.iterations = out.trace.fixed_point_steps + out.trace.gradient_steps;
                s.pivots = out.lps;
                s.status = if out.failed {
                    return degenerate_equal(&p, mm, self.kind);
                } else if out.infeasible {
                    SolveStatus::Infeasible
                } else {
                    SolveStatus::Feasible
                };
                s
            }
            SolverKind::Exact => {
                let (out, engine) = self.exact_2d(&p);
                if out.end == ExactEnd::Failed {
                    self.warm = None;
                    return degenerate_equal(&p, mm, self.kind);
                }
                exact_solution(&p, self.kind, &out, engine)
            }
            SolverKind::Exact3d => {
                let (out2, _) = self.exact_2d(&p);
                match out2.end {
                    ExactEnd::Failed => {
                        self.warm = None;
                        degenerate_equal(&p, mm, self.kind)
                    }
                    ExactEnd::Infeasible => {
                        let mut s = exact_solution(&p, self.kind, &out2, Engine::Dense);
                        s.mu = p.forces(&out2.z).mu_3d();
                        s.lower_bound = s.mu;
                        s
                    }
                    _ => {
                        let mut out = ExactOutcome {
                            end: ExactEnd::Failed,
                            ..out2
                        };
                        let mut engine = Engine::Clarabel;
                        if self.settings.backend == Backend::Dense {
                            out = exact::solve_3d_dense(&p, &mut self.lp, out2.z, out2.lb);
                            engine = Engine::Dense;
                        }
                        if !matches!(out.end, ExactEnd::Optimal) {
                            out = exact::solve_3d(&p, out2.z, out2.lb);
                            engine = Engine::Clarabel;
                        }
                        if out.end == ExactEnd::Failed {
                            // Keep the 2D optimum: feasible, not certified for the 3D objective.
                            let mut s = exact_solution(&p, self.kind, &out2, Engine::Dense);
                            s.mu = p.forces(&out2.z).mu_3d();
                            s.lower_bound = out2.lb;
                            s.status = SolveStatus::Feasible;
                            return s;
                        }
                        let mut s = exact_solution(&p, self.kind, &out, engine);
                        s.iterations += out2.lps;
                        s.pivots += out2.pivots;
                        s
                    }
                }
            }
        }
    }

    fn exact_2d(&mut self, p: &Problem) -> (ExactOutcome, Engine) {
        if self.settings.backend == Backend::Dense {
            let warm = if self.settings.warm_start {
                self.warm
            } else {
                None
            };
            let out = exact::solve_dense(p, &mut self.lp, warm.as_ref());
            if out.end != ExactEnd::Failed && out.end != ExactEnd::Stalled {
                self.warm = out.warm;
                return (out, Engine::Dense);
            }
            self.warm = None;
        }
        let out = exact::solve_clarabel(p, &mut self.lp);
        (out, Engine::Clarabel)
    }
}

fn exact_solution(p: &Problem, kind: SolverKind, out: &ExactOutcome, engine: Engine) -> Solution {
    let mut s = finish(p, kind, &out.z, out.mu, out.lb);
    s.status = match out.end {
        ExactEnd::Optimal => SolveStatus::Optimal,
        ExactEnd::Stalled => SolveStatus::Feasible,
        ExactEnd::Infeasible => SolveStatus::Infeasible,
        ExactEnd::Failed => SolveStatus::Degenerate,
    };
    if s.status != SolveStatus::Optimal {
        s.lower_bound = s.lower_bound.min(s.mu);
    }
    s.iterations = out.lps;
    s.pivots = out.pivots;
    s.engine = engine;
    s.start = Some(out.start);
    s
}

fn finish(p: &Problem, kind: SolverKind, z: &Z, mu: f64, lb: f64) -> Solution {
    let f = p.forces(z);
    Solution {
        solver: kind,
        status: SolveStatus::Optimal,
        torques: f.torque,
        normal: f.normal,
        traction: f.traction,
        lateral: f.lateral,
        mu,
        lower_bound: lb,
        iterations: 0,
        pivots: 0,
        engine: Engine::None,
        start: None,
        paper: None,
        error: None,
    }
}

fn solve_equal(p: &Problem, mm: &ModelMatrices, kind: SolverKind) -> Solution {
    match p.equal() {
        Some(z) => {
            let mu = p.ratio(&z);
            let mut s = finish(p, kind, &z, mu, mu);
            s.status = if p.in_x(&z) {
                SolveStatus::EqualTorques
            } else {
                SolveStatus::Infeasible
            };
            s
        }
        None => degenerate_equal(p, mm, kind),
    }
}

/// Equal torques by least squares when the reduced equal-torque system is singular.
fn degenerate_equal(_p: &Problem, mm: &ModelMatrices, kind: SolverKind) -> Solution {
    let f = crate::equal::least_squares(mm);
    let mut s = from_forces(kind, &f);
    s.status = SolveStatus::Degenerate;
    s
}

fn from_forces(kind: SolverKind, f: &Forces) -> Solution {
    let mu = f.mu();
    Solution {
        solver: kind,
        status: SolveStatus::EqualTorques,
        torques: f.torque,
        normal: f.normal,
        traction: f.traction,
        lateral: f.lateral,
        mu,
        lower_bound: mu,
        iterations: 0,
        pivots: 0,
        engine: Engine::None,
        start: None,
        paper: None,
        error: None,
    }
}

/// Equal torques for a state that cannot be optimised (bad input: already sanitised; or
/// degenerate): exact equal-torque solution when the model allows, least squares otherwise.
fn fallback(model: &RoverModel, state: &RoverState, kind: SolverKind) -> Solution {
    let mm = match model.build_unchecked(state) {
        Ok(mm) => mm,
        Err(_) => {
            let mm = model.assemble_only(state);
            return from_forces(kind, &crate::equal::least_squares(&mm));
        }
    };
    let p = Problem {
        red: mm.reduced(),
        tmax: model.traction_max(),
        nmin: model.normal_min(),
        radius: model.radius(),
    };
    match p.equal() {
        Some(z) => from_forces(kind, &p.forces(&z)),
        None => from_forces(kind, &crate::equal::least_squares(&mm)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::StateField;
    use shm_types::{ContactSource, State};

    #[test]
    fn a_state_sample_becomes_a_torques_sample() {
        let cfg = LaunchConfig::default();
        let mut opt = Optimiser::new(&cfg.rover, &cfg.model, SolverKind::Exact);
        let header = Header {
            tick: 7,
            stamp_ns: 1,
            origin_ns: 2,
            incarnation: 3,
        };
        let state = State {
            header,
            contact_angle_rad: [0.0; WHEELS],
            contact_source: [ContactSource::Tactile; WHEELS],
            bogie_rad: [0.0; 2],
            fork_rad: 0.0,
            roll_rad: 0.0,
            pitch_rad: 0.2,
            speed_mps: 0.1,
            valid: shm_types::sensor_valid::ALL,
            rejected_wheels: 0,
            status: shm_types::EstimateStatus::Valid,
            ..State::default()
        };
        let t = opt.solve_sample(header, &state);
        assert_eq!(t.header.tick, 7);
        assert_eq!(t.solver, Solver::Exact);
        assert_eq!(t.status, SolveStatus::Optimal);
        assert!((t.mu - 0.2f64.tan()).abs() < 1e-9);
        assert!(t.solve_ns > 0);
        assert!(t.iterations >= 1);
        let bad = State {
            fork_rad: f64::NAN,
            ..state
        };
        let t = opt.solve_sample(header, &bad);
        assert_eq!(t.status, SolveStatus::BadInput);
        assert!(t.torque_nm.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn a_joint_read_just_past_its_stop_is_solved_at_the_stop() {
        let cfg = LaunchConfig::default();
        let stop = cfg.rover.fork_limits_deg[1].to_radians();
        let at = |fork: f64| RoverState {
            fork,
            pitch: 0.1,
            ..RoverState::default()
        };
        let mut opt = Optimiser::new(&cfg.rover, &cfg.model, SolverKind::Exact);
        let want = opt.solve(&at(stop));
        assert_eq!(want.status, SolveStatus::Optimal);
        // A hundredth of a degree past the stop (a front wheel pressed up by an obstacle).
        let got = opt.solve(&at(stop + 0.01f64.to_radians()));
        assert_eq!(got.status, SolveStatus::Optimal);
        for (g, w) in got.torques.iter().zip(&want.torques) {
            assert!(
                (g - w).abs() < 1e-9,
                "{:?} vs {:?}",
                got.torques,
                want.torques
            );
        }
        // Two degrees past it is no longer a reading of the stop.
        let far = opt.solve(&at(stop + 2f64.to_radians()));
        assert_eq!(far.status, SolveStatus::BadInput);
        assert!(
            far.error
                .is_some_and(|e| e.field() == Some(StateField::Fork))
        );
    }
}
