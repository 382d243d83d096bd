//! The optimisation problem on the reduced coordinates `z ∈ ℝ⁵` (`x = x0 + Z z`), and the LPs
//! built from it.
//!
//! Row layout of the Dinkelbach LP in `(z, s)` (fixed, so an active set is meaningful from one
//! tick to the next):
//! - rows `2i`, `2i+1`: `w_i(±T_i − t N_i) ≤ s` (ratio rows, wheel i);
//! - rows `12 + i`: `N_i ≥ N_min`;
//! - rows `18 + 2i`, `19 + 2i`: `±T_i ≤ T_max` (motor saturation `|M_i| ≤ M_max`).
//!
//! The phase-one LP in `(z, u)` has the last 18 rows with `−u` added: it minimises the largest
//! constraint violation (in newtons); its optimum is the least-bad answer when `u > 0`.

use crate::lp::{FEAS_TOL, Lp, LpSolution, LpStatus, Lu, NV};
use crate::model::{FORCES, FREEDOM, Forces, Reduced};
use shm_types::WHEELS;

/// Rows of the Dinkelbach LP.
/// Rows of the feasible set X (normal force minimum and saturation).
pub(crate) const X_ROWS: usize = 3 * WHEELS;
/// Tolerance (N) on X membership of a returned point.
pub(crate) const X_TOL: f64 = 1e-9;

/// A state's optimisation problem.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Problem<'a> {
    pub red: &'a Reduced,
    pub tmax: f64,
    pub nmin: f64,
    pub radius: f64,
}

pub(crate) type Z = [f64; FREEDOM];

impl<'a> Problem<'a> {
    pub(crate) fn n(&self, i: usize, z: &Z) -> f64 {
        self.red.force(i, z)
    }
    pub(crate) fn t(&self, i: usize, z: &Z) -> f64 {
        self.red.force(WHEELS + i, z)
    }
    fn zn(&self, i: usize) -> &[f64; FREEDOM] {
        &self.red.z[i]
    }
    fn zt(&self, i: usize) -> &[f64; FREEDOM] {
        &self.red.z[WHEELS + i]
    }
    fn n0(&self, i: usize) -> f64 {
        self.red.x0[i]
    }
    fn t0(&self, i: usize) -> f64 {
        self.red.x0[WHEELS + i]
    }

    pub(crate) fn forces(&self, z: &Z) -> Forces {
        let x: [f64; FORCES] = self.red.forces(z);
        Forces::from_x(&x, self.radius)
    }

    /// `max_i |T_i|/N_i` (+∞ if some N ≤ 0).
    pub(crate) fn ratio(&self, z: &Z) -> f64 {
        let mut m: f64 = 0.0;
        for i in 0..WHEELS {
            let n = self.n(i, z);
            let t = self.t(i, z).abs();
            if n <= 0.0 {
                return f64::INFINITY;
            }
            m = m.max(t / n);
        }
        m
    }

    /// Largest violation (N) of `N ≥ N_min` and `|T| ≤ T_max`; ≤ 0 means inside X.
    pub(crate) fn violation(&self, z: &Z) -> f64 {
        let mut v = f64::NEG_INFINITY;
        for i in 0..WHEELS {
            v = v.max(self.nmin - self.n(i, z));
            v = v.max(self.t(i, z).abs() - self.tmax);
        }
        v
    }

    pub(crate) fn in_x(&self, z: &Z) -> bool {
        self.violation(z) <= X_TOL
    }

    /// Equal traction on every wheel (equal torques): `T(z) = τ·1`. None if singular.
    pub(crate) fn equal(&self) -> Option<Z> {
        // [Zt | −1] (z, τ) = −t0.
        let m: [[f64; NV]; NV] = std::array::from_fn(|i| {
            let mut row = [0.0; NV];
            row[..FREEDOM].copy_from_slice(self.zt(i));
            row[FREEDOM] = -1.0;
            row
        });
        let lu = Lu::new(&m)?;
        let y = lu.solve(&std::array::from_fn(|i| -self.t0(i)));
        let z: Z = std::array::from_fn(|k| y[k]);
        if !z.iter().all(|v| v.is_finite()) {
            return None;
        }
        // Reject near-singular systems whose answer does not reproduce equal tractions.
        let tau = y[FREEDOM];
        let scale = 1.0 + tau.abs();
        (0..WHEELS)
            .all(|i| (self.t(i, &z) - tau).abs() <= 1e-8 * scale)
            .then_some(z)
    }

    /// Fills `lp` with the X rows (`N ≥ N_min`, `±T ≤ T_max`), each with `extra` as the
    /// coefficient of the sixth variable.
    fn push_x_rows(&self, lp: &mut Lp, extra: f64) {
        for i in 0..WHEELS {
            let mut g = [0.0; NV];
            for k in 0..FREEDOM {
                g[k] = -self.zn(i)[k];
            }
            g[FREEDOM] = extra;
            lp.push(g, self.n0(i) - self.nmin);
        }
        for i in 0..WHEELS {
            for sign in [1.0, -1.0] {
                let mut g = [0.0; NV];
                for k in 0..FREEDOM {
                    g[k] = sign * self.zt(i)[k];
                }
                g[FREEDOM] = extra;
                lp.push(g, self.tmax - sign * self.t0(i));
            }
        }
    }

    /// The Dinkelbach LP at parameter `t` with weights `w`: min s s.t.
    /// `w_i(±T_i − t N_i) ≤ s`, z ∈ X.
    pub(crate) fn dinkelbach_lp(&self, lp: &mut Lp, t: f64, w: &[f64; WHEELS]) {
        let mut c = [0.0; NV];
        c[FREEDOM] = 1.0;
        lp.reset(c);
        for i in 0..WHEELS {
            for sign in [1.0, -1.0] {
                let mut g = [0.0; NV];
                for k in 0..FREEDOM {
                    g[k] = w[i] * (sign * self.zt(i)[k] - t * self.zn(i)[k]);
                }
                g[FREEDOM] = -1.0;
                lp.push(g, -w[i] * (sign * self.t0(i) - t * self.n0(i)));
            }
        }
        self.push_x_rows(lp, 0.0);
    }

    /// Lateral force of wheel `i` (front 0 or rear 5; 0 for the bogie wheels).
    pub(crate) fn l(&self, i: usize, z: &Z) -> f64 {
        match i {
            0 => self.red.force(FORCES - 2, z),
            5 => self.red.force(FORCES - 1, z),
            _ => 0.0,
        }
    }

    /// The 3D Dinkelbach LP with the cones of the front and rear wheels replaced by cuts
    /// `(cos θ, sin θ)·(T_i, L_i) ≤ ‖(T_i, L_i)‖` (an outer approximation): rows 0..8 bogie ratio
    /// rows, 8..26 X, then one row per cut `(wheel, cos θ, sin θ)` in order.
    pub(crate) fn dinkelbach_lp_3d(
        &self,
        lp: &mut Lp,
        t: f64,
        w: &[f64; WHEELS],
        cuts: &[(usize, f64, f64)],
    ) {
        let mut c = [0.0; NV];
        c[FREEDOM] = 1.0;
        lp.reset(c);
        for i in 1..WHEELS - 1 {
            for sign in [1.0, -1.0] {
                let mut g = [0.0; NV];
                for k in 0..FREEDOM {
                    g[k] = w[i] * (sign * self.zt(i)[k] - t * self.zn(i)[k]);
                }
                g[FREEDOM] = -1.0;
                lp.push(g, -w[i] * (sign * self.t0(i) - t * self.n0(i)));
            }
        }
        self.push_x_rows(lp, 0.0);
        for &(i, ca, sa) in cuts {
            let lk = if i == 0 { FORCES - 2 } else { FORCES - 1 };
            let zl = &self.red.z[lk];
            let mut g = [0.0; NV];
            for k in 0..FREEDOM {
                g[k] = w[i] * (ca * self.zt(i)[k] + sa * zl[k] - t * self.zn(i)[k]);
            }
            g[FREEDOM] = -1.0;
            let h = -w[i] * (ca * self.t0(i) + sa * self.red.x0[lk] - t * self.n0(i));
            lp.push(g, h);
        }
    }

    /// Value of `max_i w_i(|T_i| − t N_i)` at z (the smallest feasible s).
    pub(crate) fn dinkelbach_value(&self, z: &Z, t: f64, w: &[f64; WHEELS]) -> f64 {
        (0..WHEELS)
            .map(|i| w[i] * (self.t(i, z).abs() - t * self.n(i, z)))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Row `r` of the Dinkelbach LP (unnormalised) at parameter `t` and its derivative in t:
    /// `(g, h, dg/dt, dh/dt)`.
    fn dinkelbach_row(
        &self,
        r: usize,
        t: f64,
        w: &[f64; WHEELS],
    ) -> ([f64; NV], f64, [f64; NV], f64) {
        let mut g = [0.0; NV];
        let mut dg = [0.0; NV];
        if r < 2 * WHEELS {
            let i = r / 2;
            let sign = if r.is_multiple_of(2) { 1.0 } else { -1.0 };
            for k in 0..FREEDOM {
                g[k] = w[i] * (sign * self.zt(i)[k] - t * self.zn(i)[k]);
                dg[k] = -w[i] * self.zn(i)[k];
            }
            g[FREEDOM] = -1.0;
            let h = -w[i] * (sign * self.t0(i) - t * self.n0(i));
            (g, h, dg, w[i] * self.n0(i))
        } else if r < 3 * WHEELS {
            let i = r - 2 * WHEELS;
            for k in 0..FREEDOM {
                g[k] = -self.zn(i)[k];
            }
            (g, self.n0(i) - self.nmin, dg, 0.0)
        } else {
            let i = (r - 3 * WHEELS) / 2;
            let sign = if r.is_multiple_of(2) { 1.0 } else { -1.0 };
            for k in 0..FREEDOM {
                g[k] = sign * self.zt(i)[k];
            }
            (g, self.tmax - sign * self.t0(i), dg, 0.0)
        }
    }

    /// Newton's method on `s(t) = 0` with the active rows of a Dinkelbach vertex held fixed: the
    /// parameter at which that vertex reaches s = 0, and its point. With the optimal active set
    /// this is the exact optimum (the ratio rows at s = 0 do not depend on the weights). Newton
    /// starts at `t_start`; None if it leaves `[t_lo, t_hi]` or does not converge.
    pub(crate) fn active_root(
        &self,
        rows: &[usize; NV],
        t_start: f64,
        w: &[f64; WHEELS],
        t_lo: f64,
        t_hi: f64,
    ) -> Option<Z> {
        let mut t = t_start;
        for _ in 0..12 {
            let mut b = [[0.0; NV]; NV];
            let mut h = [0.0; NV];
            let mut db = [[0.0; NV]; NV];
            let mut dh = [0.0; NV];
            for (k, &r) in rows.iter().enumerate() {
                (b[k], h[k], db[k], dh[k]) = self.dinkelbach_row(r, t, w);
            }
            let lu = Lu::new(&b)?;
            let y = lu.solve(&h);
            // B y' = h' − B' y.
            let rhs: [f64; NV] =
                std::array::from_fn(|k| dh[k] - (0..NV).map(|j| db[k][j] * y[j]).sum::<f64>());
            let dy = lu.solve(&rhs);
            let s = y[FREEDOM];
            if s.abs() <= 1e-16 {
                return Some(std::array::from_fn(|k| y[k]));
            }
            if !(dy[FREEDOM].abs() > 0.0) {
                return None;
            }
            let tn = t - s / dy[FREEDOM];
            if !(tn.is_finite() && tn >= t_lo - 1e-12 && tn <= t_hi + 1e-12) {
                return None;
            }
            let done = (tn - t).abs() <= 1e-15 * t.abs().max(1e-300);
            t = tn;
            if done {
                let mut b = [[0.0; NV]; NV];
                let mut h = [0.0; NV];
                for (k, &r) in rows.iter().enumerate() {
                    (b[k], h[k], _, _) = self.dinkelbach_row(r, t, w);
                }
                let y = Lu::new(&b)?.solve(&h);
                return Some(std::array::from_fn(|k| y[k]));
            }
        }
        None
    }

    /// The phase-one LP: min u s.t. `N_min − N_i ≤ u`, `±T_i − T_max ≤ u`.
    pub(crate) fn phase_one_lp(&self, lp: &mut Lp) {
        let mut c = [0.0; NV];
        c[FREEDOM] = 1.0;
        lp.reset(c);
        self.push_x_rows(lp, -1.0);
    }

    /// Runs the phase-one LP from z (dense). Returns the point, its violation, the solve.
    pub(crate) fn phase_one(&self, lp: &mut Lp, from: &Z) -> (Z, f64, LpSolution) {
        self.phase_one_lp(lp);
        let mut y = [0.0; NV];
        y[..FREEDOM].copy_from_slice(from);
        // Start: u above the largest violation (each row reads `u ≥ violation of that row`).
        y[FREEDOM] = self.violation(from) + 1.0;
        let sol = lp.solve(Some(&y), None);
        let z: Z = std::array::from_fn(|k| sol.y[k]);
        let viol = self.violation(&z);
        (z, viol, sol)
    }
}

/// Outcome of a phase-one search for a point of X.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Start {
    /// Equal torques are feasible.
    Equal(Z),
    /// Phase one found a feasible point.
    PhaseOne(Z, u32),
    /// X is empty: the least-bad point (smallest largest violation).
    Infeasible(Z, u32),
    /// The phase-one LP failed numerically.
    Failed,
}

/// Equal torques if feasible, otherwise phase one.
pub(crate) fn feasible_start(p: &Problem, lp: &mut Lp) -> Start {
    let eq = p.equal();
    if let Some(z) = eq
        && p.in_x(&z)
    {
        return Start::Equal(z);
    }
    let from = eq.unwrap_or([0.0; FREEDOM]);
    let (z, viol, sol) = p.phase_one(lp, &from);
    match sol.status {
        LpStatus::Optimal | LpStatus::IterationLimit => {
            if viol <= FEAS_TOL.max(X_TOL) {
                Start::PhaseOne(z, sol.pivots)
            } else {
                Start::Infeasible(z, sol.pivots)
            }
        }
        _ => Start::Failed,
    }
}
