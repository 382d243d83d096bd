//! Small conic problems in six variables solved with clarabel (interior point):
//! `min qᵀy s.t. A y + s = b, s ∈ K` with K a product of nonnegative orthants and second-order
//! cones, in row order. Verbose output is off and the tolerances are tightened so the
//! Dinkelbach bound is certified well below 1e-7.

use crate::lp::NV;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// A cone of consecutive rows.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Cone {
    /// Nonnegative orthant of this many rows.
    Nonneg(usize),
    /// Second-order cone of this dimension (first row ≥ norm of the rest).
    Soc(usize),
}

/// The problem data.
#[derive(Debug, Clone)]
pub(crate) struct ConicProblem {
    q: [f64; NV],
    a: Vec<[f64; NV]>,
    b: Vec<f64>,
    cones: Vec<Cone>,
}

/// What clarabel returned.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ConicSolution {
    pub y: [f64; NV],
    /// A lower estimate of the optimal value: min(primal, dual objective).
    pub obj_lower: f64,
    pub iterations: u32,
    pub primal_infeasible: bool,
}

/// clarabel did not solve the problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("clarabel ended with status {0}")]
pub(crate) struct ConicError(pub &'static str);

impl ConicProblem {
    pub(crate) fn new(q: [f64; NV]) -> Self {
        Self {
            q,
            a: Vec::with_capacity(40),
            b: Vec::with_capacity(40),
            cones: Vec::with_capacity(4),
        }
    }

    /// Adds the row `a·y + s = b`.
    pub(crate) fn push(&mut self, a: [f64; NV], b: f64) {
        self.a.push(a);
        self.b.push(b);
    }

    /// Declares the cone of the next rows (in order).
    pub(crate) fn cone(&mut self, c: Cone) {
        self.cones.push(c);
    }
}

fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .tol_gap_abs(1e-11)
        .tol_gap_rel(1e-11)
        .tol_feas(1e-11)
        .tol_ktratio(1e-9)
        .max_iter(100)
        .build()
        .unwrap_or_default()
}

/// Solves the problem.
pub(crate) fn solve(p: &ConicProblem) -> Result<ConicSolution, ConicError> {
    let m = p.a.len();
    // Column-major A, keeping only nonzeros.
    let mut colptr = Vec::with_capacity(NV + 1);
    let mut rowval = Vec::with_capacity(m * NV);
    let mut nzval = Vec::with_capacity(m * NV);
    colptr.push(0);
    for j in 0..NV {
        for (i, row) in p.a.iter().enumerate() {
            if row[j] != 0.0 {
                rowval.push(i);
                nzval.push(row[j]);
            }
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(m, NV, colptr, rowval, nzval);
    let pm = CscMatrix::<f64>::zeros((NV, NV));
    let cones: Vec<SupportedConeT<f64>> = p
        .cones
        .iter()
        .map(|c| match *c {
            Cone::Nonneg(n) => SupportedConeT::NonnegativeConeT(n),
            Cone::Soc(n) => SupportedConeT::SecondOrderConeT(n),
        })
        .collect();
    let mut solver = DefaultSolver::new(&pm, &p.q, &a, &p.b, &cones, settings())
        .map_err(|_| ConicError("setup error"))?;
    solver.solve();
    let sol = &solver.solution;
    let status = sol.status;
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            return Ok(ConicSolution {
                y: [0.0; NV],
                obj_lower: f64::INFINITY,
                iterations: sol.iterations,
                primal_infeasible: true,
            });
        }
        other => return Err(ConicError(status_name(other))),
    }
    let mut y = [0.0; NV];
    y.copy_from_slice(&sol.x[..NV]);
    let obj_lower = sol.obj_val.min(sol.obj_val_dual);
    if !obj_lower.is_finite() || !y.iter().all(|v| v.is_finite()) {
        return Err(ConicError("non-finite solution"));
    }
    Ok(ConicSolution {
        y,
        obj_lower,
        iterations: sol.iterations,
        primal_infeasible: false,
    })
}

fn status_name(s: SolverStatus) -> &'static str {
    match s {
        SolverStatus::Unsolved => "unsolved",
        SolverStatus::Solved => "solved",
        SolverStatus::PrimalInfeasible => "primal infeasible",
        SolverStatus::DualInfeasible => "dual infeasible",
        SolverStatus::AlmostSolved => "almost solved",
        SolverStatus::AlmostPrimalInfeasible => "almost primal infeasible",
        SolverStatus::AlmostDualInfeasible => "almost dual infeasible",
        SolverStatus::MaxIterations => "iteration limit",
        SolverStatus::MaxTime => "time limit",
        SolverStatus::NumericalError => "numerical error",
        SolverStatus::InsufficientProgress => "insufficient progress",
        SolverStatus::CallbackTerminated => "callback terminated",
    }
}
