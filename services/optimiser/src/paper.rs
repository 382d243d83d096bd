//! The paper's numerical scheme (Fig. 4) as a baseline: equal torques → (B) a phase-one LP when
//! they violate a constraint → (A) a fixed-point iteration → (C) gradient descent when (A)
//! fails. The paper gives no details of (A) and (C); this is a faithful-in-spirit
//! reconstruction:
//!
//! - (A) Lawson's iteratively reweighted least squares for the minimax ratio: with the normal
//!   forces frozen at the current iterate, minimise `Σ ω_i (T_i/N_i)²` over the solution set,
//!   step towards that point as far as the constraints allow (`z + α(Φ(z) − z)`, α = 2^−k, a
//!   damped fixed-point iteration), then `ω_i ← ω_i r_i / Σ ω_j r_j` with the new ratios
//!   `r_i = |T_i|/N_i`. It *finishes* when the largest ratio changes by less than 1e-9
//!   (relative) within [`FP_MAX`] steps; it *fails* when it does not converge or the damping
//!   would need α < 1e-6.
//! - (C) steepest descent on a log-sum-exp smoothing of `max_i r_i` with a sharpening schedule,
//!   backtracking on the true maximum and staying inside the constraints.
//!
//! Every accepted point improves the best so far, so the chain never ends worse than equal
//! torques; it is not certified (status `Feasible`).

use crate::lp::{Lp, Lu, NV};
use crate::model::FREEDOM;
use crate::problem::{Problem, Start, Z, feasible_start};
use shm_types::WHEELS;

/// Fixed-point steps at most.
pub const FP_MAX: u32 = 200;
/// Gradient steps at most.
pub const GD_MAX: u32 = 300;

/// How the chain started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaperStart {
    /// Equal torques satisfied the constraints.
    Equal,
    /// (B) the phase-one LP found a valid start.
    PhaseOne,
}

/// Which branch produced the answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaperFinish {
    /// (A) the fixed point converged.
    FixedPoint,
    /// (C) gradient descent, after (A) failed.
    Gradient,
}

/// What the chain did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PaperTrace {
    /// Start branch.
    pub start: PaperStart,
    /// Finishing branch.
    pub finish: PaperFinish,
    /// Fixed-point steps taken.
    pub fixed_point_steps: u32,
    /// Gradient steps taken.
    pub gradient_steps: u32,
}

/// Result in reduced coordinates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PaperOutcome {
    pub z: Z,
    pub mu: f64,
    pub trace: PaperTrace,
    pub infeasible: bool,
    pub failed: bool,
    pub lps: u32,
}

pub(crate) fn solve(p: &Problem, lp: &mut Lp) -> PaperOutcome {
    let (z0, start, lps) = match feasible_start(p, lp) {
        Start::Equal(z) => (z, PaperStart::Equal, 0),
        Start::PhaseOne(z, _) => (z, PaperStart::PhaseOne, 1),
        Start::Infeasible(z, _) => {
            return PaperOutcome {
                z,
                mu: p.ratio(&z),
                trace: PaperTrace {
                    start: PaperStart::PhaseOne,
                    finish: PaperFinish::FixedPoint,
                    fixed_point_steps: 0,
                    gradient_steps: 0,
                },
                infeasible: true,
                failed: false,
                lps: 1,
            };
        }
        Start::Failed => {
            return PaperOutcome {
                z: [0.0; FREEDOM],
                mu: f64::INFINITY,
                trace: PaperTrace {
                    start: PaperStart::PhaseOne,
                    finish: PaperFinish::FixedPoint,
                    fixed_point_steps: 0,
                    gradient_steps: 0,
                },
                infeasible: false,
                failed: true,
                lps: 1,
            };
        }
    };
    let (mut best, mut best_mu, fp_steps, converged) = fixed_point(p, z0);
    let mut trace = PaperTrace {
        start,
        finish: PaperFinish::FixedPoint,
        fixed_point_steps: fp_steps,
        gradient_steps: 0,
    };
    if !converged {
        let (z, mu, steps) = gradient(p, best, best_mu);
        trace.finish = PaperFinish::Gradient;
        trace.gradient_steps = steps;
        if mu < best_mu {
            best = z;
            best_mu = mu;
        }
    }
    PaperOutcome {
        z: best,
        mu: best_mu,
        trace,
        infeasible: false,
        failed: false,
        lps,
    }
}

/// (A): returns (best point, its ratio, steps, converged).
fn fixed_point(p: &Problem, z0: Z) -> (Z, f64, u32, bool) {
    let mut omega = [1.0 / WHEELS as f64; WHEELS];
    let mut z = z0;
    let mut best = z0;
    let mut best_mu = p.ratio(&z0);
    if best_mu <= 0.0 {
        return (best, 0.0, 0, true);
    }
    let mut prev = best_mu;
    for step in 1..=FP_MAX {
        // Weighted least squares with frozen normal forces, a tiny proximal term for the
        // directions the weights no longer see.
        let mut h = [[0.0; NV]; NV];
        let mut rhs = [0.0; NV];
        for i in 0..WHEELS {
            let n = p.n(i, &z);
            let zt = &p.red.z[WHEELS + i];
            let bi = p.red.x0[WHEELS + i] / n;
            for a in 0..FREEDOM {
                let aa = zt[a] / n;
                rhs[a] -= omega[i] * aa * bi;
                for b in 0..FREEDOM {
                    h[a][b] += omega[i] * aa * zt[b] / n;
                }
            }
        }
        let trace: f64 = (0..FREEDOM).map(|a| h[a][a]).sum();
        let eps = 1e-10 * trace.max(1e-300);
        for a in 0..FREEDOM {
            h[a][a] += eps;
            rhs[a] += eps * z[a];
        }
        h[FREEDOM][FREEDOM] = 1.0;
        let Some(lu) = Lu::new(&h) else {
            return (best, best_mu, step, false);
        };
        let y = lu.solve(&rhs);
        // Damped step z + α(Φ(z) − z): the largest α = 2^−k that stays inside the constraints.
        let mut alpha = 1.0;
        let mut zn: Z = std::array::from_fn(|k| y[k]);
        while !p.in_x(&zn) {
            alpha *= 0.5;
            if alpha < 1e-6 {
                return (best, best_mu, step, false);
            }
            zn = std::array::from_fn(|k| z[k] + alpha * (y[k] - z[k]));
        }
        let mu = p.ratio(&zn);
        if mu < best_mu {
            best = zn;
            best_mu = mu;
        }
        let mut sum = 0.0;
        let r: [f64; WHEELS] = std::array::from_fn(|i| p.t(i, &zn).abs() / p.n(i, &zn));
        for i in 0..WHEELS {
            sum += omega[i] * r[i];
        }
        if !(sum > 0.0) {
            return (best, best_mu, step, true);
        }
        for i in 0..WHEELS {
            omega[i] *= r[i] / sum;
        }
        if (mu - prev).abs() <= 1e-9 * mu.max(1e-9) {
            return (best, best_mu, step, true);
        }
        prev = mu;
        z = zn;
    }
    (best, best_mu, FP_MAX, false)
}

/// (C): returns (best point, ratio, steps).
fn gradient(p: &Problem, z0: Z, mu0: f64) -> (Z, f64, u32) {
    let mut z = z0;
    let mut f = mu0;
    if f <= 0.0 {
        return (z, f, 0);
    }
    let mut beta = 30.0 / f;
    let beta_max = 1e7 / f;
    let mut alpha = 1.0;
    let mut steps = 0;
    let mut stall = 0;
    while steps < GD_MAX {
        steps += 1;
        let mut r = [0.0; WHEELS];
        let mut grads = [[0.0; FREEDOM]; WHEELS];
        for i in 0..WHEELS {
            let n = p.n(i, &z);
            let t = p.t(i, &z);
            r[i] = t.abs() / n;
            let sg = t.signum() * f64::from(t != 0.0);
            for k in 0..FREEDOM {
                grads[i][k] = (sg * p.red.z[WHEELS + i][k] * n - t.abs() * p.red.z[i][k]) / (n * n);
            }
        }
        let rmax = r.iter().fold(0.0f64, |a, &b| a.max(b));
        let mut wsum = 0.0;
        let mut g = [0.0; FREEDOM];
        for i in 0..WHEELS {
            let e = (beta * (r[i] - rmax)).exp();
            wsum += e;
            for k in 0..FREEDOM {
                g[k] += e * grads[i][k];
            }
        }
        let gn = g.iter().map(|v| v * v).sum::<f64>().sqrt() / wsum;
        if !(gn > 1e-14) {
            break;
        }
        let d: Z = std::array::from_fn(|k| -g[k] / wsum / gn);
        let mut a = alpha * 2.0;
        let mut accepted = false;
        while a > 1e-12 {
            let zn: Z = std::array::from_fn(|k| z[k] + a * d[k]);
            if p.in_x(&zn) {
                let fnew = p.ratio(&zn);
                if fnew < f - 1e-15 {
                    if f - fnew <= 1e-12 * f {
                        stall += 1;
                    } else {
                        stall = 0;
                    }
                    z = zn;
                    f = fnew;
                    alpha = a;
                    accepted = true;
                    break;
                }
            }
            a *= 0.5;
        }
        if !accepted {
            beta *= 4.0;
            alpha = 1.0;
            if beta > beta_max {
                break;
            }
        }
        if stall >= 10 {
            break;
        }
    }
    (z, f, steps)
}
