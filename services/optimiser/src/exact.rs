//! The exact solvers: a Dinkelbach-type iteration (Crouzeix–Ferland–Schaible, with the
//! denominators normalised at the previous iterate) over linear programmes.
//!
//! For a parameter `t` and weights `w_i > 0`, let
//! `F(t) = min_{x ∈ X} max_i w_i (|T_i| − t N_i)` (one LP). If x* has ratios ≤ t* < t, then
//! `F(t) ≤ (t* − t)·min_i w_i N_i(x*) ≤ (t* − t)·N_min·min_i w_i`, so
//!
//! `t* ≥ t + min(F(t), 0) / (N_min · min_i w_i)`:
//!
//! every LP gives a certified lower bound, and the achieved ratio of its solution an upper bound.
//! With `w_i = 1/N_i(x_k)` and `t` = the ratio of `x_k`, the iteration converges superlinearly;
//! it stops when the gap is below [`GAP_TOL`]. The same argument holds for the convex numerators
//! `‖(T_i, L_i)‖` of the 3D variant (second-order cones).
//!
//! Acceleration: the ratio rows of an LP vertex at `s = 0` do not depend on the weights, so with
//! the vertex's active rows held fixed, Newton's method on `s(t) = 0` gives the parameter where
//! that vertex is optimal; if the point is feasible its ratio is the next upper bound, and the
//! next LP (warm-started from the same vertex) certifies it. The warm start across ticks does
//! the same from the previous tick's active set, without an LP.

use crate::clarabel_lp::{self, Cone, ConicProblem};
use crate::lp::{Lp, LpStatus, NV};
use crate::model::FREEDOM;
use crate::problem::{Problem, Start, X_ROWS, Z, feasible_start};
use shm_types::WHEELS;

/// The exact solvers stop when `upper − lower` is below this.
pub const GAP_TOL: f64 = 1e-10;
/// Target gap of the 3D variant (its cut approximation adds rounding to the bound).
pub const GAP_TOL_3D: f64 = 1e-9;
/// A stalled 3D solve whose gap is below this still counts as certified optimal.
const GAP_ACCEPT_3D: f64 = 1e-8;
/// Dinkelbach iterations at most (LPs besides phase one).
const MAX_ITERATIONS: u32 = 40;

/// How an exact solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExactEnd {
    /// Certified optimal (gap ≤ [`GAP_TOL`]).
    Optimal,
    /// Stopped before the gap closed (the answer is feasible).
    Stalled,
    /// X is empty: the least-bad point is returned.
    Infeasible,
    /// The LP solver failed (the caller falls back).
    Failed,
}

/// Where a feasible start came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartKind {
    /// Equal torques were feasible.
    Equal,
    /// A phase-one LP found a feasible point.
    PhaseOne,
    /// The previous solve's optimal vertex (warm start).
    Warm,
    /// The exact 2D optimum (start of the 3D variant).
    Exact2d,
}

/// The warm start carried from one solve to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Warm {
    pub hint: [usize; NV],
    pub t: f64,
    pub normal: [f64; WHEELS],
}

/// Result of an exact solve in reduced coordinates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ExactOutcome {
    pub end: ExactEnd,
    pub start: StartKind,
    pub z: Z,
    pub mu: f64,
    pub lb: f64,
    pub lps: u32,
    pub pivots: u32,
    pub warm: Option<Warm>,
}

impl ExactOutcome {
    fn failed(lps: u32, pivots: u32) -> Self {
        Self {
            end: ExactEnd::Failed,
            start: StartKind::Equal,
            z: [0.0; FREEDOM],
            mu: f64::INFINITY,
            lb: 0.0,
            lps,
            pivots,
            warm: None,
        }
    }
}

fn weights(p: &Problem, z: &Z) -> ([f64; WHEELS], f64) {
    let mut nmax: f64 = 0.0;
    let w = std::array::from_fn(|i| {
        let n = p.n(i, z).max(p.nmin);
        nmax = nmax.max(n);
        1.0 / n
    });
    (w, nmax)
}

/// Exact solve with the dense active-set LP, warm-started from `warm` when its vertex is still
/// feasible.
pub(crate) fn solve_dense(p: &Problem, lp: &mut Lp, warm: Option<&Warm>) -> ExactOutcome {
    let mut lps = 0u32;
    let mut pivots = 0u32;
    let mut lb: f64 = 0.0;
    let mut hint: Option<[usize; NV]> = None;
    let mut start_kind = StartKind::Warm;
    let mut z: Option<Z> = None;

    if let Some(w) = warm
        && w.t.is_finite()
    {
        let weights: [f64; WHEELS] = std::array::from_fn(|i| 1.0 / w.normal[i].max(p.nmin));
        // Newton on the previous optimal active set: when the state moved a little, this is
        // the new optimum and a single LP certifies it.
        if let Some(zh) = p.active_root(&w.hint, w.t, &weights, 0.0, f64::INFINITY)
            && p.in_x(&zh)
        {
            z = Some(zh);
            hint = Some(w.hint);
        } else {
            // Otherwise one LP at the previous optimum from the previous vertex.
            let nmax = w.normal.iter().fold(p.nmin, |m, &n| m.max(n));
            p.dinkelbach_lp(lp, w.t, &weights);
            let sol = lp.solve(None, Some(&w.hint));
            if sol.status == LpStatus::Optimal {
                lps += 1;
                pivots += sol.pivots;
                let f = sol.y[FREEDOM];
                lb = lb.max(w.t + f.min(0.0) * nmax / p.nmin);
                z = Some(std::array::from_fn(|k| sol.y[k]));
                hint = sol.vertex();
            }
        }
    }
    let z = match z {
        Some(z) => z,
        None => match feasible_start(p, lp) {
            Start::Equal(z) => {
                start_kind = StartKind::Equal;
                z
            }
            Start::PhaseOne(z, piv) => {
                start_kind = StartKind::PhaseOne;
                lps += 1;
                pivots += piv;
                z
            }
            Start::Infeasible(z, piv) => {
                let mu = p.ratio(&z);
                return ExactOutcome {
                    end: ExactEnd::Infeasible,
                    start: StartKind::PhaseOne,
                    z,
                    mu,
                    lb: mu,
                    lps: lps + 1,
                    pivots: pivots + piv,
                    warm: None,
                };
            }
            Start::Failed => return ExactOutcome::failed(lps + 1, pivots),
        },
    };
    dinkelbach_dense(p, lp, z, lb, hint, start_kind, lps, pivots)
}

#[allow(clippy::too_many_arguments)]
fn dinkelbach_dense(
    p: &Problem,
    lp: &mut Lp,
    mut z: Z,
    mut lb: f64,
    mut hint: Option<[usize; NV]>,
    start: StartKind,
    mut lps: u32,
    mut pivots: u32,
) -> ExactOutcome {
    let mut best = z;
    let mut ub = p.ratio(&z);
    let mut end = ExactEnd::Stalled;
    if ub - lb.max(0.0) <= GAP_TOL {
        lb = lb.max(0.0);
        end = ExactEnd::Optimal;
    }
    let mut k = 0;
    while end != ExactEnd::Optimal && k < MAX_ITERATIONS {
        k += 1;
        let t = p.ratio(&z);
        let (w, nmax) = weights(p, &z);
        p.dinkelbach_lp(lp, t, &w);
        let mut y = [0.0; NV];
        y[..FREEDOM].copy_from_slice(&z);
        y[FREEDOM] = p.dinkelbach_value(&z, t, &w).max(lp_floor(lp, &y));
        let sol = lp.solve(Some(&y), hint.as_ref());
        lps += 1;
        pivots += sol.pivots;
        if sol.status != LpStatus::Optimal {
            return ExactOutcome::failed(lps, pivots);
        }
        let f = sol.y[FREEDOM];
        lb = lb.max(t + f.min(0.0) * nmax / p.nmin);
        let mut zn: Z = std::array::from_fn(|j| sol.y[j]);
        let mut tn = p.ratio(&zn);
        hint = sol.vertex();
        // Newton on the active set: the parameter where this vertex reaches s = 0.
        if let Some(rows) = hint
            && f < 0.0
            && let Some(zh) = p.active_root(&rows, t, &w, lb, t)
        {
            let th = p.ratio(&zh);
            if th < tn && p.in_x(&zh) {
                zn = zh;
                tn = th;
            }
        }
        if tn < ub && p.in_x(&zn) {
            ub = tn;
            best = zn;
        }
        if ub - lb <= GAP_TOL {
            end = ExactEnd::Optimal;
            break;
        }
        if !(tn < t) {
            // No progress although the gap is open: numerical stall.
            break;
        }
        z = zn;
    }
    let lb = lb.min(ub);
    ExactOutcome {
        end,
        start,
        z: best,
        mu: ub,
        lb,
        lps,
        pivots,
        warm: hint.map(|h| Warm {
            hint: h,
            t: ub,
            normal: std::array::from_fn(|i| p.n(i, &best)),
        }),
    }
}

/// The s that makes the start point satisfy every ratio row after normalisation rounding.
fn lp_floor(lp: &Lp, y: &[f64; NV]) -> f64 {
    let mut s = y[FREEDOM];
    for i in 0..lp.rows() {
        let (g, h) = lp.row(i);
        if g[FREEDOM] < 0.0 {
            let rest: f64 = (0..FREEDOM).map(|k| g[k] * y[k]).sum();
            s = s.max((rest - h) / -g[FREEDOM]);
        }
    }
    s
}

/// Converts an [`Lp`] into a conic problem (all rows in the nonnegative cone).
fn conic_from_lp(lp: &Lp) -> ConicProblem {
    let mut cp = ConicProblem::new(*lp.objective());
    for i in 0..lp.rows() {
        let (g, h) = lp.row(i);
        cp.push(*g, h);
    }
    cp.cone(Cone::Nonneg(lp.rows()));
    cp
}

/// Exact solve with clarabel for every LP (no dense LP involved): the reference path.
pub(crate) fn solve_clarabel(p: &Problem, lp: &mut Lp) -> ExactOutcome {
    let mut lps = 0u32;
    let mut iters = 0u32;
    let (z, start) = match p.equal().filter(|z| p.in_x(z)) {
        Some(z) => (z, StartKind::Equal),
        None => {
            p.phase_one_lp(lp);
            let cp = conic_from_lp(lp);
            lps += 1;
            let Ok(out) = clarabel_lp::solve(&cp) else {
                return ExactOutcome::failed(lps, iters);
            };
            iters += out.iterations;
            let z: Z = std::array::from_fn(|k| out.y[k]);
            let viol = p.violation(&z);
            if out.primal_infeasible || viol > 1e-7 {
                let mu = p.ratio(&z);
                return ExactOutcome {
                    end: ExactEnd::Infeasible,
                    start: StartKind::PhaseOne,
                    z,
                    mu,
                    lb: mu,
                    lps,
                    pivots: iters,
                    warm: None,
                };
            }
            (z, StartKind::PhaseOne)
        }
    };
    let mut z = z;
    let mut best = z;
    let mut ub = p.ratio(&z);
    let mut lb: f64 = 0.0;
    let mut end = ExactEnd::Stalled;
    if ub - lb <= GAP_TOL {
        end = ExactEnd::Optimal;
    }
    for _ in 0..MAX_ITERATIONS {
        if end == ExactEnd::Optimal {
            break;
        }
        let t = p.ratio(&z);
        let (w, nmax) = weights(p, &z);
        p.dinkelbach_lp(lp, t, &w);
        let cp = conic_from_lp(lp);
        lps += 1;
        let Ok(out) = clarabel_lp::solve(&cp) else {
            break;
        };
        iters += out.iterations;
        let f = out.obj_lower;
        lb = lb.max(t + f.min(0.0) * nmax / p.nmin);
        let mut zn: Z = std::array::from_fn(|k| out.y[k]);
        let mut tn = p.ratio(&zn);
        // Newton on the active set guessed from the interior-point solution.
        if f < 0.0
            && let Some(rows) = lp.guess_active(&out.y, 1e-6)
            && rows.iter().any(|&r| r < 2 * WHEELS)
            && let Some(zh) = p.active_root(&rows, t, &w, lb, t)
        {
            let th = p.ratio(&zh);
            if th < tn && p.in_x(&zh) {
                zn = zh;
                tn = th;
            }
        }
        if tn < ub && p.violation(&zn) <= 1e-7 {
            ub = tn;
            best = zn;
        }
        if ub - lb <= GAP_TOL {
            end = ExactEnd::Optimal;
            break;
        }
        if !(tn < t - 1e-13) {
            break;
        }
        z = zn;
    }
    if end == ExactEnd::Stalled && ub - lb <= 1e-7 {
        end = ExactEnd::Optimal;
    }
    ExactOutcome {
        end,
        start,
        z: best,
        mu: ub,
        lb: lb.min(ub),
        lps,
        pivots: iters,
        warm: None,
    }
}

/// `‖(T_i, L_i)‖/N_i` for the front and rear wheels, `|T_i|/N_i` for the bogie wheels.
pub(crate) fn ratio_3d(p: &Problem, z: &Z) -> f64 {
    p.forces(z).mu_3d()
}

/// Rows of the 3D LP before the cuts.
const ROWS_3D: usize = 8 + X_ROWS;
/// Cuts at most.
const MAX_CUTS: usize = crate::lp::MAX_ROWS - ROWS_3D;

/// The 3D exact solve on the dense LP: the cones `‖(T_i, L_i)‖ ≤ t N_i + s/w_i` of the front
/// and rear wheels are outer-approximated by tangent cuts, added at each iterate where a cone is
/// violated. The relaxed LP value is a lower bound of the true one, so the Dinkelbach bound
/// stays certified; the upper bound is the true ratio of the iterate.
pub(crate) fn solve_3d_dense(p: &Problem, lp: &mut Lp, z2: Z, lb2: f64) -> ExactOutcome {
    let mut cuts = [(0usize, 0.0f64, 0.0f64); MAX_CUTS];
    let mut ncuts = 0usize;
    // Start: the cut through the 2D optimum and three more at right angles, per wheel.
    for i in [0usize, WHEELS - 1] {
        let (t, l) = (p.t(i, &z2), p.l(i, &z2));
        let r = t.hypot(l);
        let (c0, s0) = if r > 0.0 { (t / r, l / r) } else { (1.0, 0.0) };
        for (c, s) in [(c0, s0), (-s0, c0), (-c0, -s0), (s0, -c0)] {
            cuts[ncuts] = (i, c, s);
            ncuts += 1;
        }
    }
    let mut z = z2;
    let mut best = z;
    let mut ub = ratio_3d(p, &z);
    let mut lb = lb2.max(0.0);
    let mut lps = 0u32;
    let mut pivots = 0u32;
    let mut hint: Option<[usize; NV]> = None;
    let mut end = ExactEnd::Stalled;
    if ub - lb <= GAP_TOL_3D {
        end = ExactEnd::Optimal;
    }
    let mut t = ub;
    let (mut w, mut nmax) = weights(p, &z);
    while end != ExactEnd::Optimal && lps < 4 * MAX_ITERATIONS {
        p.dinkelbach_lp_3d(lp, t, &w, &cuts[..ncuts]);
        let mut y = [0.0; NV];
        y[..FREEDOM].copy_from_slice(&z);
        y[FREEDOM] = lp_floor(lp, &y);
        let sol = lp.solve(Some(&y), hint.as_ref());
        lps += 1;
        pivots += sol.pivots;
        if sol.status != LpStatus::Optimal {
            return ExactOutcome::failed(lps, pivots);
        }
        hint = sol.vertex();
        let f = sol.y[FREEDOM];
        lb = lb.max(t + f.min(0.0) * nmax / p.nmin);
        let zn: Z = std::array::from_fn(|j| sol.y[j]);
        let tn = ratio_3d(p, &zn);
        if tn < ub && p.in_x(&zn) {
            ub = tn;
            best = zn;
        }
        if ub - lb <= GAP_TOL_3D {
            end = ExactEnd::Optimal;
            break;
        }
        // New cuts, per cone: where it is violated at the LP point, and at the direction of
        // the aggregated multipliers of its active cuts (the dual estimate of the optimal force
        // direction, which makes the approximation converge fast).
        let mut new_cuts = [(0usize, 0.0f64, 0.0f64); 8];
        let mut n_new = 0;
        for i in [0usize, WHEELS - 1] {
            let (ti, li) = (p.t(i, &zn), p.l(i, &zn));
            let norm = ti.hypot(li);
            let violated = w[i] * (norm - t * p.n(i, &zn)) > f + 1e-14 && norm > 0.0;
            if violated {
                new_cuts[n_new] = (i, ti / norm, li / norm);
                n_new += 1;
            }
            let (mut ac, mut as_) = (0.0, 0.0);
            for k in 0..sol.n_active {
                let row = sol.active[k];
                if row >= ROWS_3D && cuts[row - ROWS_3D].0 == i {
                    let lam = sol.lambda[k] / lp.scale(row);
                    ac += lam * cuts[row - ROWS_3D].1;
                    as_ += lam * cuts[row - ROWS_3D].2;
                }
            }
            let an = ac.hypot(as_);
            if an > 0.0 {
                new_cuts[n_new] = (i, ac / an, as_ / an);
                n_new += 1;
                // Pinch: two cuts close on either side of the dual direction, at an eighth of
                // the point's angular distance from it. A lone new cut only halves the corner
                // of the polygon each time (linear convergence); the pinch shrinks it by eight.
                if violated {
                    let ta = as_.atan2(ac);
                    let mut d = li.atan2(ti) - ta;
                    if d > std::f64::consts::PI {
                        d -= std::f64::consts::TAU;
                    } else if d < -std::f64::consts::PI {
                        d += std::f64::consts::TAU;
                    }
                    let d = d / 8.0;
                    if d.abs() > 1e-9 {
                        for a in [ta + d, ta - d] {
                            new_cuts[n_new] = (i, a.cos(), a.sin());
                            n_new += 1;
                        }
                    }
                }
            }
        }
        // Room for them: keep the cuts of the current vertex and the most recent ones.
        if ncuts + n_new > MAX_CUTS {
            let mut keep = [false; MAX_CUTS];
            for &row in &sol.active[..sol.n_active] {
                if row >= ROWS_3D {
                    keep[row - ROWS_3D] = true;
                }
            }
            for k in keep.iter_mut().take(ncuts).skip(ncuts.saturating_sub(8)) {
                *k = true;
            }
            let mut map = [usize::MAX; MAX_CUTS];
            let mut n = 0;
            for j in 0..ncuts {
                if keep[j] {
                    cuts[n] = cuts[j];
                    map[j] = n;
                    n += 1;
                }
            }
            ncuts = n;
            hint = hint.map(|h| {
                h.map(|r| {
                    if r >= ROWS_3D {
                        ROWS_3D + map[r - ROWS_3D]
                    } else {
                        r
                    }
                })
            });
        }
        let mut added = false;
        for &(i, c, sn) in &new_cuts[..n_new] {
            let known = cuts[..ncuts]
                .iter()
                .any(|&(j, cc, ss)| j == i && (cc - c).abs() + (ss - sn).abs() < 1e-7);
            if !known && ncuts < MAX_CUTS {
                cuts[ncuts] = (i, c, sn);
                ncuts += 1;
                added = true;
            }
        }
        if tn < t {
            // Dinkelbach step from the better point.
            t = tn;
            (w, nmax) = weights(p, &zn);
            z = zn;
        } else if !added {
            break;
        } else if !p.in_x(&z) {
            z = zn;
        }
    }
    outcome_3d(end, best, ub, lb, lps, pivots)
}

/// The outcome of a 3D solve that ended with `best` at ratio `ub` and lower bound `lb`; a
/// stalled solve whose gap is within [`GAP_ACCEPT_3D`] counts as optimal.
fn outcome_3d(end: ExactEnd, best: Z, ub: f64, lb: f64, lps: u32, pivots: u32) -> ExactOutcome {
    let end = if end == ExactEnd::Stalled && ub - lb <= GAP_ACCEPT_3D {
        ExactEnd::Optimal
    } else {
        end
    };
    ExactOutcome {
        end,
        start: StartKind::Exact2d,
        z: best,
        mu: ub,
        lb: lb.min(ub),
        lps,
        pivots,
        warm: None,
    }
}

/// The 3D exact solve (second-order cones, clarabel), started from the exact 2D optimum `z2`
/// whose ratio `lb2` is a valid lower bound (‖(T, L)‖ ≥ |T|).
pub(crate) fn solve_3d(p: &Problem, z2: Z, lb2: f64) -> ExactOutcome {
    let mut z = z2;
    let mut best = z;
    let mut ub = ratio_3d(p, &z);
    let mut lb = lb2.max(0.0);
    let mut lps = 0u32;
    let mut iters = 0u32;
    let mut end = ExactEnd::Stalled;
    if ub - lb <= GAP_TOL_3D {
        end = ExactEnd::Optimal;
    }
    let mut k = 0;
    while end != ExactEnd::Optimal && k < MAX_ITERATIONS {
        k += 1;
        let t = ratio_3d(p, &z);
        let (w, nmax) = weights(p, &z);
        let cp = socp(p, t, &w);
        lps += 1;
        let Ok(out) = clarabel_lp::solve(&cp) else {
            break;
        };
        iters += out.iterations;
        let f = out.obj_lower;
        lb = lb.max(t + f.min(0.0) * nmax / p.nmin);
        let zn: Z = std::array::from_fn(|j| out.y[j]);
        let tn = ratio_3d(p, &zn);
        if tn < ub && p.violation(&zn) <= 1e-7 {
            ub = tn;
            best = zn;
        }
        if ub - lb <= GAP_TOL_3D {
            end = ExactEnd::Optimal;
            break;
        }
        if !(tn < t - 1e-13) {
            break;
        }
        z = zn;
    }
    outcome_3d(end, best, ub, lb, lps, iters)
}

/// The 3D Dinkelbach problem: min s s.t. bogie rows `w_i(±T_i − t N_i) ≤ s`, X, and for the front
/// and rear wheels `w_i‖(T_i, L_i)‖ ≤ w_i t N_i + s` (second-order cones).
fn socp(p: &Problem, t: f64, w: &[f64; WHEELS]) -> ConicProblem {
    let mut lp = Lp::default();
    p.dinkelbach_lp(&mut lp, t, w);
    let mut cp = ConicProblem::new(*lp.objective());
    // Ratio rows of the bogie wheels (1..=4) and the X rows, from the LP layout.
    for i in 1..WHEELS - 1 {
        for r in [2 * i, 2 * i + 1] {
            let (g, h) = lp.row(r);
            cp.push(*g, h);
        }
    }
    for r in 2 * WHEELS..2 * WHEELS + X_ROWS {
        let (g, h) = lp.row(r);
        cp.push(*g, h);
    }
    cp.cone(Cone::Nonneg(8 + X_ROWS));
    let red = p.red;
    for (i, lk) in [(0usize, 12usize), (WHEELS - 1, 13)] {
        let wi = w[i];
        // slack = b − A y = (w t N_i + s, w T_i, w L_i) ∈ SOC(3).
        let mut a0 = [0.0; NV];
        let mut a1 = [0.0; NV];
        let mut a2 = [0.0; NV];
        for k in 0..FREEDOM {
            a0[k] = -wi * t * red.z[i][k];
            a1[k] = -wi * red.z[WHEELS + i][k];
            a2[k] = -wi * red.z[lk][k];
        }
        a0[FREEDOM] = -1.0;
        cp.push(a0, wi * t * red.x0[i]);
        cp.push(a1, wi * red.x0[WHEELS + i]);
        cp.push(a2, wi * red.x0[lk]);
        cp.cone(Cone::Soc(3));
    }
    cp
}
