//! A dense primal active-set (vertex-following simplex) solver for small linear programmes
//!
//! `min cᵀy  s.t.  G y ≤ h`,  y ∈ ℝ⁶ free, at most [`MAX_ROWS`] rows,
//!
//! started from a feasible point (every LP of the optimiser has an obvious one) or from a hinted
//! active set (the previous solve's optimal vertex: the warm start). Each iteration refactors the
//! 6×6 active matrix (LU with partial pivoting), so there is no drift and no heap: everything
//! lives in fixed arrays. Rows are normalised when added, so the tolerances are absolute.
//! Dantzig's rule picks the leaving constraint; after a run of degenerate steps it switches to
//! Bland's rule, which cannot cycle.

/// Number of variables.
pub(crate) const NV: usize = 6;
/// Largest number of rows.
pub(crate) const MAX_ROWS: usize = 80;

/// A row counts as satisfied up to this (normalised rows: units of the right-hand side).
pub(crate) const FEAS_TOL: f64 = 1e-9;
/// A hinted vertex must satisfy every row to this (tighter than a start point: a vertex that
/// violates a freshly added cut by a hair must not be accepted).
const HINT_TOL: f64 = 1e-12;
/// Multipliers above −this count as non-negative (optimality).
const DUAL_TOL: f64 = 1e-12;
/// Smallest `g·d` (relative to |d|) of a blocking row.
const PIVOT_TOL: f64 = 1e-11;
/// Iteration cap.
const MAX_ITER: u32 = 200;
/// Degenerate steps before switching to Bland's rule.
const BLAND_AFTER: u32 = 8;

/// Status of an LP solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LpStatus {
    /// Optimal vertex (or optimal face) found.
    Optimal,
    /// The objective decreases without bound.
    Unbounded,
    /// Iteration cap reached (the point is feasible, not optimal).
    IterationLimit,
    /// The start point violates a row.
    InfeasibleStart,
    /// An active matrix became singular.
    Singular,
}

/// An LP in inequality form.
#[derive(Debug, Clone)]
pub(crate) struct Lp {
    rows: usize,
    g: [[f64; NV]; MAX_ROWS],
    h: [f64; MAX_ROWS],
    /// Norm of each row before normalisation.
    scale: [f64; MAX_ROWS],
    c: [f64; NV],
}

/// The result of a solve.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LpSolution {
    pub status: LpStatus,
    pub y: [f64; NV],
    /// Active rows (the first `n_active` entries).
    pub active: [usize; NV],
    pub n_active: usize,
    /// Multipliers of the active rows (≥ 0 at the optimum), for normalised rows.
    pub lambda: [f64; NV],
    /// Number of pivots (steps).
    pub pivots: u32,
}

impl LpSolution {
    /// The active set as a warm-start hint, when it is a full vertex.
    pub(crate) fn vertex(&self) -> Option<[usize; NV]> {
        (self.n_active == NV).then_some(self.active)
    }
}

impl Default for Lp {
    fn default() -> Self {
        Self {
            rows: 0,
            g: [[0.0; NV]; MAX_ROWS],
            h: [0.0; MAX_ROWS],
            scale: [0.0; MAX_ROWS],
            c: [0.0; NV],
        }
    }
}

impl Lp {
    /// Empties the LP and sets the objective.
    pub(crate) fn reset(&mut self, c: [f64; NV]) {
        self.rows = 0;
        self.c = c;
    }

    /// Adds the row `g·y ≤ h` (normalised). Rows beyond [`MAX_ROWS`] are ignored (never happens
    /// for the optimiser's fixed layouts).
    pub(crate) fn push(&mut self, g: [f64; NV], h: f64) {
        if self.rows >= MAX_ROWS {
            return;
        }
        let n = norm(&g);
        let (g, h) = if n > 0.0 {
            (g.map(|v| v / n), h / n)
        } else {
            (g, h)
        };
        self.g[self.rows] = g;
        self.h[self.rows] = h;
        self.scale[self.rows] = if n > 0.0 { n } else { 1.0 };
        self.rows += 1;
    }

    /// Number of rows.
    pub(crate) fn rows(&self) -> usize {
        self.rows
    }

    /// `g_i·y − h_i` (positive: violated).
    pub(crate) fn violation(&self, i: usize, y: &[f64; NV]) -> f64 {
        dot(&self.g[i], y) - self.h[i]
    }

    /// Largest violation over all rows.
    pub(crate) fn max_violation(&self, y: &[f64; NV]) -> f64 {
        (0..self.rows)
            .map(|i| self.violation(i, y))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Row i: `(g_i, h_i)` (normalised).
    pub(crate) fn row(&self, i: usize) -> (&[f64; NV], f64) {
        (&self.g[i], self.h[i])
    }

    /// Norm of row i before normalisation (a multiplier of the normalised row divided by it is
    /// the multiplier of the original row).
    pub(crate) fn scale(&self, i: usize) -> f64 {
        self.scale[i]
    }

    /// The objective.
    pub(crate) fn objective(&self) -> &[f64; NV] {
        &self.c
    }

    /// Solves from the vertex of `hint` if that vertex is feasible, otherwise from the feasible
    /// point `start` (without one: [`LpStatus::InfeasibleStart`]).
    pub(crate) fn solve(
        &self,
        start: Option<&[f64; NV]>,
        hint: Option<&[usize; NV]>,
    ) -> LpSolution {
        let mut sol = LpSolution {
            status: LpStatus::Optimal,
            y: start.copied().unwrap_or([0.0; NV]),
            active: [0; NV],
            n_active: 0,
            lambda: [0.0; NV],
            pivots: 0,
        };
        let mut started = false;
        if let Some(hint) = hint
            && hint.iter().all(|&i| i < self.rows)
            && let Some(lu) = Lu::new(&std::array::from_fn(|k| self.g[hint[k]]))
        {
            let y = lu.solve(&std::array::from_fn(|k| self.h[hint[k]]));
            if y.iter().all(|v| v.is_finite()) && self.max_violation(&y) <= HINT_TOL {
                sol.y = y;
                sol.active = *hint;
                sol.n_active = NV;
                started = true;
            }
        }
        if !started {
            let Some(start) = start else {
                sol.status = LpStatus::InfeasibleStart;
                return sol;
            };
            if !(self.max_violation(start) <= FEAS_TOL) {
                sol.status = LpStatus::InfeasibleStart;
                return sol;
            }
            // Working set: the rows tight at the start (smallest slack first), greedily,
            // keeping them independent. Only (nearly) exactly tight rows qualify: the vertex
            // is recomputed from them, which must not move the point off a nearby row.
            let mut order: [usize; MAX_ROWS] = std::array::from_fn(|i| i);
            let slack = |i: usize| -self.violation(i, start);
            order[..self.rows].sort_by(|&a, &b| slack(a).total_cmp(&slack(b)));
            let mut basis = Ortho::default();
            for &i in &order[..self.rows] {
                if sol.n_active == NV || slack(i) > HINT_TOL {
                    break;
                }
                if basis.add(&self.g[i]) {
                    sol.active[sol.n_active] = i;
                    sol.n_active += 1;
                }
            }
        }
        self.iterate(&mut sol);
        sol
    }

    fn iterate(&self, sol: &mut LpSolution) {
        let mut degenerate_run = 0u32;
        while sol.pivots < MAX_ITER {
            let n = sol.n_active;
            let mut leave: Option<usize> = None; // position in `active` replaced by the new row
            let d: [f64; NV];
            if n < NV {
                let mut basis = Ortho::default();
                for k in 0..n {
                    basis.add(&self.g[sol.active[k]]);
                }
                let mut dd = basis.project(&self.c.map(|v| -v));
                if norm(&dd) <= 1e-12 * norm(&self.c).max(1.0) {
                    // The objective is constant on this face: move along any free direction
                    // until another row becomes active.
                    dd = basis.free_direction();
                    if dot(&self.c, &dd) > 0.0 {
                        dd = dd.map(|v| -v);
                    }
                    if self
                        .blocking(sol, &dd, degenerate_run >= BLAND_AFTER)
                        .is_none()
                    {
                        dd = dd.map(|v| -v);
                    }
                }
                d = dd;
            } else {
                let Some(lu) = Lu::new(&std::array::from_fn(|k| self.g[sol.active[k]])) else {
                    sol.status = LpStatus::Singular;
                    return;
                };
                // Exact vertex (no drift).
                sol.y = lu.solve(&std::array::from_fn(|k| self.h[sol.active[k]]));
                let mu = lu.solve_transposed(&self.c);
                sol.lambda = mu.map(|v| -v);
                let bland = degenerate_run >= BLAND_AFTER;
                let mut best: Option<usize> = None;
                for k in 0..NV {
                    if sol.lambda[k] < -DUAL_TOL {
                        best = match best {
                            None => Some(k),
                            Some(b) if bland => {
                                if sol.active[k] < sol.active[b] {
                                    Some(k)
                                } else {
                                    Some(b)
                                }
                            }
                            Some(b) => {
                                if sol.lambda[k] < sol.lambda[b] {
                                    Some(k)
                                } else {
                                    Some(b)
                                }
                            }
                        };
                    }
                }
                let Some(j) = best else {
                    sol.status = LpStatus::Optimal;
                    return;
                };
                let mut e = [0.0; NV];
                e[j] = -1.0;
                d = lu.solve(&e);
                leave = Some(j);
            }
            let Some((row, alpha)) = self.blocking(sol, &d, degenerate_run >= BLAND_AFTER) else {
                sol.status = LpStatus::Unbounded;
                return;
            };
            for k in 0..NV {
                sol.y[k] += alpha * d[k];
            }
            sol.pivots += 1;
            if alpha * norm(&d) <= 1e-13 {
                degenerate_run += 1;
            } else {
                degenerate_run = 0;
            }
            match leave {
                Some(j) => sol.active[j] = row,
                None => {
                    sol.active[sol.n_active] = row;
                    sol.n_active += 1;
                }
            }
        }
        sol.status = LpStatus::IterationLimit;
        if sol.n_active < NV {
            return;
        }
        if let Some(lu) = Lu::new(&std::array::from_fn(|k| self.g[sol.active[k]])) {
            let y = lu.solve(&std::array::from_fn(|k| self.h[sol.active[k]]));
            if self.max_violation(&y) <= FEAS_TOL {
                sol.y = y;
            }
        }
    }

    /// The `NV` independent rows with the smallest slack at `y` (an active-set guess from an
    /// interior-point solution), if all of them are nearly tight.
    pub(crate) fn guess_active(&self, y: &[f64; NV], tight: f64) -> Option<[usize; NV]> {
        let mut order: [usize; MAX_ROWS] = std::array::from_fn(|i| i);
        let n = self.rows;
        order[..n].sort_by(|&a, &b| (-self.violation(a, y)).total_cmp(&(-self.violation(b, y))));
        let mut basis = Ortho::default();
        let mut out = [0usize; NV];
        let mut k = 0;
        for &i in &order[..n] {
            if k == NV {
                break;
            }
            if -self.violation(i, y) > tight {
                return None;
            }
            if basis.add(&self.g[i]) {
                out[k] = i;
                k += 1;
            }
        }
        (k == NV).then_some(out)
    }

    /// Ratio test: the first row (not active) hit when moving along `d`.
    fn blocking(&self, sol: &LpSolution, d: &[f64; NV], bland: bool) -> Option<(usize, f64)> {
        let dn = norm(d);
        let mut best: Option<(usize, f64, f64)> = None;
        for i in 0..self.rows {
            if sol.active[..sol.n_active].contains(&i) {
                continue;
            }
            let gd = dot(&self.g[i], d);
            if gd <= PIVOT_TOL * dn {
                continue;
            }
            let slack = (self.h[i] - dot(&self.g[i], &sol.y)).max(0.0);
            let alpha = slack / gd;
            best = match best {
                None => Some((i, alpha, gd)),
                Some((bi, ba, bg)) => {
                    let tie = (alpha - ba).abs() <= 1e-12 * (1.0 + ba.abs());
                    let better = if tie {
                        // Bland: lowest index; otherwise the steepest row (more stable).
                        if bland { i < bi } else { gd > bg }
                    } else {
                        alpha < ba
                    };
                    if better {
                        Some((i, alpha, gd))
                    } else {
                        Some((bi, ba, bg))
                    }
                }
            };
        }
        best.map(|(i, a, _)| (i, a))
    }
}

pub(crate) fn dot(a: &[f64; NV], b: &[f64; NV]) -> f64 {
    let mut s = 0.0;
    for k in 0..NV {
        s += a[k] * b[k];
    }
    s
}

fn norm(a: &[f64; NV]) -> f64 {
    dot(a, a).sqrt()
}

/// Orthonormal basis of the span of some rows (modified Gram–Schmidt, twice).
#[derive(Default)]
struct Ortho {
    q: [[f64; NV]; NV],
    n: usize,
}

impl Ortho {
    /// Adds `v` if it is independent of the basis; returns whether it was added.
    fn add(&mut self, v: &[f64; NV]) -> bool {
        if self.n >= NV {
            return false;
        }
        let vn = norm(v);
        if vn == 0.0 {
            return false;
        }
        let mut w = *v;
        for _ in 0..2 {
            for k in 0..self.n {
                let p = dot(&self.q[k], &w);
                for (wi, qi) in w.iter_mut().zip(self.q[k].iter()) {
                    *wi -= p * qi;
                }
            }
        }
        let wn = norm(&w);
        if wn <= 1e-9 * vn {
            return false;
        }
        self.q[self.n] = w.map(|x| x / wn);
        self.n += 1;
        true
    }

    /// `v` with its components along the basis removed.
    fn project(&self, v: &[f64; NV]) -> [f64; NV] {
        let mut w = *v;
        for _ in 0..2 {
            for k in 0..self.n {
                let p = dot(&self.q[k], &w);
                for (wi, qi) in w.iter_mut().zip(self.q[k].iter()) {
                    *wi -= p * qi;
                }
            }
        }
        w
    }

    /// A unit vector orthogonal to the basis (the projected coordinate axis that survives best).
    fn free_direction(&self) -> [f64; NV] {
        let mut best = [0.0; NV];
        let mut best_n = -1.0;
        for k in 0..NV {
            let mut e = [0.0; NV];
            e[k] = 1.0;
            let w = self.project(&e);
            let n = norm(&w);
            if n > best_n {
                best_n = n;
                best = w;
            }
        }
        if best_n > 0.0 {
            best.map(|v| v / best_n)
        } else {
            best
        }
    }
}

/// LU factorisation with partial pivoting of a 6×6 matrix.
pub(crate) struct Lu {
    a: [[f64; NV]; NV],
    perm: [usize; NV],
}

impl Lu {
    /// None if (numerically) singular.
    pub(crate) fn new(m: &[[f64; NV]; NV]) -> Option<Self> {
        let mut a = *m;
        let mut perm: [usize; NV] = std::array::from_fn(|i| i);
        let scale = m
            .iter()
            .flat_map(|r| r.iter())
            .fold(0.0f64, |s, v| s.max(v.abs()));
        if !(scale > 0.0 && scale.is_finite()) {
            return None;
        }
        for k in 0..NV {
            let mut p = k;
            for i in k + 1..NV {
                if a[i][k].abs() > a[p][k].abs() {
                    p = i;
                }
            }
            if a[p][k].abs() <= 1e-13 * scale {
                return None;
            }
            a.swap(k, p);
            perm.swap(k, p);
            for i in k + 1..NV {
                let f = a[i][k] / a[k][k];
                a[i][k] = f;
                for j in k + 1..NV {
                    a[i][j] -= f * a[k][j];
                }
            }
        }
        Some(Self { a, perm })
    }

    /// Solves `M x = b`.
    pub(crate) fn solve(&self, b: &[f64; NV]) -> [f64; NV] {
        let mut x: [f64; NV] = std::array::from_fn(|i| b[self.perm[i]]);
        for i in 0..NV {
            for j in 0..i {
                x[i] -= self.a[i][j] * x[j];
            }
        }
        for i in (0..NV).rev() {
            for j in i + 1..NV {
                x[i] -= self.a[i][j] * x[j];
            }
            x[i] /= self.a[i][i];
        }
        x
    }

    /// Solves `Mᵀ x = b`.
    pub(crate) fn solve_transposed(&self, b: &[f64; NV]) -> [f64; NV] {
        // Mᵀ = Uᵀ Lᵀ P: solve Uᵀ w = b, Lᵀ v = w, x = Pᵀ v.
        let mut w = *b;
        for i in 0..NV {
            for j in 0..i {
                w[i] -= self.a[j][i] * w[j];
            }
            w[i] /= self.a[i][i];
        }
        for i in (0..NV).rev() {
            for j in i + 1..NV {
                w[i] -= self.a[j][i] * w[j];
            }
        }
        let mut x = [0.0; NV];
        for i in 0..NV {
            x[self.perm[i]] = w[i];
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_solves_both_ways() {
        let m: [[f64; NV]; NV] =
            std::array::from_fn(|i| std::array::from_fn(|j| ((i * 7 + j * 3) % 11) as f64 - 4.0));
        let lu = Lu::new(&m).expect("regular");
        let b = [1.0, -2.0, 0.5, 3.0, 0.0, 1.5];
        let x = lu.solve(&b);
        for i in 0..NV {
            assert!((dot(&m[i], &x) - b[i]).abs() < 1e-10);
        }
        let xt = lu.solve_transposed(&b);
        for j in 0..NV {
            let s: f64 = (0..NV).map(|i| m[i][j] * xt[i]).sum();
            assert!((s - b[j]).abs() < 1e-10);
        }
    }

    /// min Σ y subject to y_k ≥ k (and a redundant row): optimum at y_k = k.
    #[test]
    fn box_lp() {
        let mut lp = Lp::default();
        lp.reset([1.0; NV]);
        for k in 0..NV {
            let mut g = [0.0; NV];
            g[k] = -1.0;
            lp.push(g, -(k as f64));
        }
        lp.push([1.0; NV], 100.0);
        let s = lp.solve(Some(&[50.0 / 6.0; NV]), None);
        assert_eq!(s.status, LpStatus::Optimal);
        for k in 0..NV {
            assert!((s.y[k] - k as f64).abs() < 1e-12);
        }
        // Warm start from the optimal vertex: no pivots.
        let w = lp.solve(None, s.vertex().as_ref());
        assert_eq!(w.status, LpStatus::Optimal);
        assert_eq!(w.pivots, 0);
    }

    #[test]
    fn unbounded_is_reported() {
        let mut lp = Lp::default();
        lp.reset([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        lp.push([0.0, 1.0, 0.0, 0.0, 0.0, 0.0], 1.0);
        let s = lp.solve(Some(&[0.0; NV]), None);
        assert_eq!(s.status, LpStatus::Unbounded);
    }
}
