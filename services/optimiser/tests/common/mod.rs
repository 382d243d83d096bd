//! Test helpers: an independent dense tableau simplex (phase one only, Bland's rule) on the
//! full 15×20 model `M U = R`, used by bisection to cross-check the exact optimiser.
#![allow(dead_code)]
// A dense tableau reads best with index loops.
#![allow(clippy::needless_range_loop)]

use optimiser::{ModelMatrices, RoverModel, UNKNOWNS};

/// Phase one of `A x = b, x ≥ 0` (dense tableau, Bland's rule). Returns the minimal sum of
/// artificials and the point.
pub fn phase_one(a: &[Vec<f64>], b: &[f64]) -> (f64, Vec<f64>) {
    let m = a.len();
    let n = a[0].len();
    // Tableau rows: [A | I_art | rhs], with rows flipped so rhs ≥ 0.
    let cols = n + m + 1;
    let mut t = vec![vec![0.0; cols]; m + 1];
    for i in 0..m {
        let sign = if b[i] < 0.0 { -1.0 } else { 1.0 };
        for j in 0..n {
            t[i][j] = sign * a[i][j];
        }
        t[i][n + i] = 1.0;
        t[i][cols - 1] = sign * b[i];
    }
    // Objective row: minimise Σ artificials, expressed in the non-basic variables.
    for j in 0..cols {
        let s: f64 = (0..m).map(|i| t[i][j]).sum();
        t[m][j] = if (n..n + m).contains(&j) { 0.0 } else { -s };
    }
    let mut basis: Vec<usize> = (n..n + m).collect();
    for _ in 0..5000 {
        // Entering: lowest index with negative reduced cost (Bland).
        let Some(e) = (0..n + m).find(|&j| t[m][j] < -1e-11) else {
            break;
        };
        // Leaving: minimum ratio, ties by lowest basis index (Bland).
        let mut leave: Option<(usize, f64)> = None;
        for i in 0..m {
            if t[i][e] > 1e-11 {
                let r = t[i][cols - 1] / t[i][e];
                match leave {
                    None => leave = Some((i, r)),
                    Some((li, lr)) => {
                        if r < lr - 1e-14 || ((r - lr).abs() <= 1e-14 && basis[i] < basis[li]) {
                            leave = Some((i, r));
                        }
                    }
                }
            }
        }
        let Some((l, _)) = leave else { break };
        let piv = t[l][e];
        for v in t[l].iter_mut() {
            *v /= piv;
        }
        for i in 0..=m {
            if i != l {
                let f = t[i][e];
                if f != 0.0 {
                    for j in 0..cols {
                        t[i][j] -= f * t[l][j];
                    }
                }
            }
        }
        basis[l] = e;
    }
    let mut x = vec![0.0; n + m];
    for i in 0..m {
        x[basis[i]] = t[i][cols - 1];
    }
    let art: f64 = x[n..].iter().sum();
    x.truncate(n);
    (art, x)
}

/// Whether some U satisfies `M U = R`, `N_i ≥ N_min`, `|M_i| ≤ M_max`, `|T_i| ≤ t N_i`, by the
/// tableau simplex on the full model (variables N = Nmin + n, T = p − q, L = a − b,
/// M = −Mmax + m with m ≤ 2 Mmax, plus slacks).
/// With `t = None` the ratio rows are left out (saturation and N_min only).
pub fn feasible(mm: &ModelMatrices, model: &RoverModel, t: Option<f64>) -> (bool, Vec<f64>) {
    let nmin = model.normal_min();
    let mmax = model.torque_max();
    // Columns: n(6) p(6) q(6) a(2) b(2) m(6) | slacks: ratio 12 (if any), m-upper 6.
    let nv = 28;
    let ns = if t.is_some() { 18 } else { 6 };
    let cols = nv + ns;
    let mut a = Vec::new();
    let mut b = Vec::new();
    for r in 0..15 {
        let row = &mm.m[r];
        let mut x = vec![0.0; cols];
        let mut rhs = mm.r[r];
        for i in 0..6 {
            x[i] = row[i];
            rhs -= row[i] * nmin;
            x[6 + i] = row[6 + i];
            x[12 + i] = -row[6 + i];
            x[22 + i] = row[14 + i];
            rhs += row[14 + i] * mmax;
        }
        x[18] = row[12];
        x[20] = -row[12];
        x[19] = row[13];
        x[21] = -row[13];
        a.push(x);
        b.push(rhs);
    }
    for i in 0..6 {
        let Some(t) = t else { break };
        for sign in [1.0, -1.0] {
            // sign (p − q) − t n + slack = t Nmin
            let mut x = vec![0.0; cols];
            x[6 + i] = sign;
            x[12 + i] = -sign;
            x[i] = -t;
            let k = a.len() - 15;
            x[nv + k] = 1.0;
            a.push(x);
            b.push(t * nmin);
        }
    }
    for i in 0..6 {
        let mut x = vec![0.0; cols];
        x[22 + i] = 1.0;
        let k = a.len() - 15;
        x[nv + k] = 1.0;
        a.push(x);
        b.push(2.0 * mmax);
    }
    let scale: f64 = b.iter().map(|v| v.abs()).fold(1.0, f64::max);
    let (art, x) = phase_one(&a, &b);
    let mut u = vec![0.0; UNKNOWNS];
    for i in 0..6 {
        u[i] = nmin + x[i];
        u[6 + i] = x[6 + i] - x[12 + i];
        u[14 + i] = -mmax + x[22 + i];
    }
    u[12] = x[18] - x[20];
    u[13] = x[19] - x[21];
    (art <= 1e-10 * scale, u)
}

/// Bisection on t ∈ [0, hi] with the tableau feasibility test: the optimum of max |T|/N to
/// `tol`, or None if infeasible at `hi`.
pub fn bisect(mm: &ModelMatrices, model: &RoverModel, hi: f64, tol: f64) -> Option<f64> {
    if !feasible(mm, model, Some(hi)).0 {
        return None;
    }
    if feasible(mm, model, Some(0.0)).0 {
        return Some(0.0);
    }
    let (mut lo, mut hi) = (0.0, hi);
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if feasible(mm, model, Some(mid)).0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// min u s.t. N_min − N_i ≤ u, |M_i|/R − M_max/R ≤ u over the full model (least violation,
/// N), by the tableau simplex: bisection on u with the same shift trick.
pub fn least_violation(mm: &ModelMatrices, model: &RoverModel) -> f64 {
    let feasible_u = |u: f64| feasible(mm, &model.clone_with_limits(u), None).0;
    let (mut lo, mut hi) = (-model.normal_min(), 1e3);
    while hi - lo > 1e-10 {
        let mid = 0.5 * (lo + hi);
        if feasible_u(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

trait WithLimits {
    fn clone_with_limits(&self, u: f64) -> RoverModel;
}

impl WithLimits for RoverModel {
    /// The same model with N_min − u and traction bound + u.
    fn clone_with_limits(&self, u: f64) -> RoverModel {
        let mut r = self.rover().clone();
        r.normal_min_n = self.normal_min() - u;
        r.torque_max_nm = (self.traction_max() + u) * self.radius();
        let m = rover_config::Model {
            include_link_weights: self.include_link_weights(),
        };
        RoverModel::new(&r, &m)
    }
}
