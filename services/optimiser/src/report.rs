//! The output of `rover solve`: JSON (`--json`) and a human-readable table.
//!
//! The JSON object has the fields `solver`, `status`, `mu` (achieved max ratio), `lower_bound`,
//! `torques_nm` (6), `normal_n` (6), `traction_n` (6), `lateral_n` (front, rear), `solve_us`,
//! `limits` {`torque_max_nm`, `normal_min_n`} and `model` {`unknowns` (20), `m` (15 rows of
//! 20), `r` (15)}, so the printed model can be re-solved with another solver; plus `mu_3d`,
//! `iterations`, `pivots`, `engine`, `residual` (relative, of `M U = R`), `equations` (row
//! names) and, for the paper chain, `paper` {`start`, `finish`, steps}. Non-finite numbers
//! (a ratio with N ≤ 0) are written as `null`.

use crate::model::{EQUATION_NAMES, ModelMatrices, RoverModel, UNKNOWN_NAMES};
use crate::optimiser::{Engine, Solution, status_name};
use crate::paper::{PaperFinish, PaperStart};
use serde::Serialize;
use shm_types::{WHEELS, Wheel};
use std::fmt::Write;

/// Motor and contact limits.
#[derive(Debug, Clone, Serialize)]
pub struct Limits {
    /// |M_i| ≤ this (N·m).
    pub torque_max_nm: f64,
    /// N_i ≥ this (N).
    pub normal_min_n: f64,
}

/// The model as printed.
#[derive(Debug, Clone, Serialize)]
pub struct ModelJson {
    /// Unknown names, `U` order.
    pub unknowns: Vec<&'static str>,
    /// Equation names, row order.
    pub equations: Vec<&'static str>,
    /// `M`, 15 rows of 20.
    pub m: Vec<Vec<f64>>,
    /// `R`, 15.
    pub r: Vec<f64>,
}

/// The paper chain's branches.
#[derive(Debug, Clone, Serialize)]
pub struct PaperJson {
    /// `equal` or `phase_one`.
    pub start: &'static str,
    /// `fixed_point` or `gradient`.
    pub finish: &'static str,
    /// Fixed-point steps.
    pub fixed_point_steps: u32,
    /// Gradient steps.
    pub gradient_steps: u32,
}

/// The `rover solve --json` object.
#[derive(Debug, Clone, Serialize)]
pub struct SolveReport {
    /// `equal`, `paper`, `exact` or `exact3d`.
    pub solver: &'static str,
    /// Status, snake_case.
    pub status: &'static str,
    /// Achieved objective (null when infinite).
    pub mu: Option<f64>,
    /// Certified lower bound (null when infinite).
    pub lower_bound: Option<f64>,
    /// Max friction demand including the lateral forces of the front and rear wheels.
    pub mu_3d: Option<f64>,
    /// Motor torques (N·m).
    pub torques_nm: [f64; WHEELS],
    /// Normal forces (N).
    pub normal_n: [f64; WHEELS],
    /// Traction forces (N).
    pub traction_n: [f64; WHEELS],
    /// Lateral forces, front and rear (N).
    pub lateral_n: [f64; 2],
    /// Wall-clock time of one cold solve, model building included (µs).
    pub solve_us: f64,
    /// Limits.
    pub limits: Limits,
    /// LPs (exact) or steps (paper).
    pub iterations: u32,
    /// Pivots / interior-point iterations.
    pub pivots: u32,
    /// `dense`, `clarabel`, `paper` or `none`.
    pub engine: &'static str,
    /// Relative residual of the model equations at the answer.
    pub residual: Option<f64>,
    /// Paper chain branches.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paper: Option<PaperJson>,
    /// The model.
    pub model: ModelJson,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Engine name.
pub fn engine_name(e: Engine) -> &'static str {
    match e {
        Engine::None => "none",
        Engine::Dense => "dense",
        Engine::Clarabel => "clarabel",
        Engine::Paper => "paper",
    }
}

impl SolveReport {
    /// Builds the report from a solution and the model it was solved on.
    pub fn new(model: &RoverModel, mm: &ModelMatrices, sol: &Solution, solve_us: f64) -> Self {
        let forces = sol.forces();
        Self {
            solver: sol.solver.as_str(),
            status: status_name(sol.status),
            mu: finite(sol.mu),
            lower_bound: finite(sol.lower_bound),
            mu_3d: finite(forces.mu_3d()),
            torques_nm: sol.torques,
            normal_n: sol.normal,
            traction_n: sol.traction,
            lateral_n: sol.lateral,
            solve_us,
            limits: Limits {
                torque_max_nm: model.torque_max(),
                normal_min_n: model.normal_min(),
            },
            iterations: sol.iterations,
            pivots: sol.pivots,
            engine: engine_name(sol.engine),
            residual: finite(mm.residual(&sol.unknowns())),
            paper: sol.paper.map(|t| PaperJson {
                start: match t.start {
                    PaperStart::Equal => "equal",
                    PaperStart::PhaseOne => "phase_one",
                },
                finish: match t.finish {
                    PaperFinish::FixedPoint => "fixed_point",
                    PaperFinish::Gradient => "gradient",
                },
                fixed_point_steps: t.fixed_point_steps,
                gradient_steps: t.gradient_steps,
            }),
            model: ModelJson {
                unknowns: UNKNOWN_NAMES.to_vec(),
                equations: EQUATION_NAMES.to_vec(),
                m: mm.m.iter().map(|r| r.to_vec()).collect(),
                r: mm.r.to_vec(),
            },
        }
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// A human-readable summary.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let num = |v: Option<f64>| v.map_or("inf".to_string(), |x| format!("{x:.6}"));
        let _ = writeln!(
            s,
            "solver {}  status {}  mu {}  lower bound {}  (with lateral: {})",
            self.solver,
            self.status,
            num(self.mu),
            num(self.lower_bound),
            num(self.mu_3d)
        );
        let _ = writeln!(
            s,
            "{:<12} {:>10} {:>10} {:>10} {:>10} {:>8}",
            "wheel", "torque Nm", "N (N)", "T (N)", "L (N)", "|T|/N"
        );
        for w in Wheel::ALL {
            let i = w.index();
            let l = match w {
                Wheel::Front => format!("{:>10.4}", self.lateral_n[0]),
                Wheel::Rear => format!("{:>10.4}", self.lateral_n[1]),
                _ => format!("{:>10}", "-"),
            };
            let r = if self.normal_n[i] > 0.0 {
                format!("{:>8.4}", self.traction_n[i].abs() / self.normal_n[i])
            } else {
                format!("{:>8}", "inf")
            };
            let _ = writeln!(
                s,
                "{:<12} {:>10.4} {:>10.4} {:>10.4} {} {}",
                w.name(),
                self.torques_nm[i],
                self.normal_n[i],
                self.traction_n[i],
                l,
                r
            );
        }
        let _ = writeln!(
            s,
            "limits |M| <= {} N·m, N >= {} N; {} iterations ({} pivots, {}); residual {}; {:.1} µs",
            self.limits.torque_max_nm,
            self.limits.normal_min_n,
            self.iterations,
            self.pivots,
            self.engine,
            self.residual.map_or("n/a".into(), |r| format!("{r:.1e}")),
            self.solve_us
        );
        if let Some(p) = &self.paper {
            let _ = writeln!(
                s,
                "paper chain: start {}, finished in {} ({} fixed-point, {} gradient steps)",
                p.start, p.finish, p.fixed_point_steps, p.gradient_steps
            );
        }
        s
    }
}
