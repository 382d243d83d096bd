//! `rover sweep`: many seeded random states through every solver, timed in the same run.
//!
//! For each state (see [`crate::sampling`] for the ranges) every selected solver runs cold
//! (warm start cleared; the time includes building the model, as in the optimiser process).
//! With `exact` (`exact3d`) selected, clarabel re-solves every state with LPs (second-order
//! cones) as the reference for the dense path, and a *warm* solve is timed on the state one tick later (each angle moved by at most
//! `warm_step_deg`), with the previous solution as the start, then checked against a cold
//! solve of that state. The report gives, per solver: status counts, the distribution of the
//! required friction coefficient, solve-time median / p99 / max, iterations; the share of states
//! each solver wins; the paper chain's branch counts; the certified gap; ordering checks
//! (exact ≤ paper ≤ equal); and the largest model residual of any returned solution.

use crate::model::RoverState;
use crate::optimiser::{Backend, Optimiser, Settings, Solution, status_name};
use crate::paper::{PaperFinish, PaperStart};
use crate::sampling::{Ranges, Sampler};
use rover_config::{LaunchConfig, SolverKind};
use shm_types::SolveStatus;
use std::fmt::Write as _;
use std::time::Instant;

/// Tolerance of the ordering check exact ≤ paper ≤ equal.
pub const ORDER_TOL: f64 = 1e-9;
/// Largest accepted |dense − clarabel| of the exact optimum.
pub const CHECK_TOL: f64 = 1e-7;

/// What to sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOptions {
    /// Number of states.
    pub states: usize,
    /// Seed of the state generator.
    pub seed: u64,
    /// Solvers to run (in this order).
    pub solvers: Vec<SolverKind>,
    /// Sampling ranges.
    pub ranges: Ranges,
    /// Re-solve every state with clarabel when `exact` runs.
    pub check_clarabel: bool,
    /// Largest per-angle step (degrees) of the warm-start tick; 0 disables the warm timing.
    pub warm_step_deg: f64,
}

impl Default for SweepOptions {
    fn default() -> Self {
        Self {
            states: 20_000,
            seed: 1,
            solvers: vec![
                SolverKind::Equal,
                SolverKind::Paper,
                SolverKind::Exact,
                SolverKind::Exact3d,
            ],
            ranges: Ranges::default(),
            check_clarabel: true,
            warm_step_deg: 0.5,
        }
    }
}

/// One solve and its wall-clock time.
#[derive(Debug, Clone, Copy)]
pub struct Timed {
    /// The solution.
    pub solution: Solution,
    /// Wall-clock time (ns).
    pub ns: u64,
    /// Relative residual of the model equations at the solution (NaN if no model).
    pub residual: f64,
}

/// Everything computed for one state.
#[derive(Debug, Clone)]
pub struct Record {
    /// Index in the sweep.
    pub index: usize,
    /// The state.
    pub state: RoverState,
    /// Per selected solver, in option order.
    pub results: Vec<(SolverKind, Timed)>,
    /// The clarabel reference of `exact`.
    pub clarabel: Option<Timed>,
    /// The clarabel (second-order cone) reference of `exact3d`.
    pub clarabel_3d: Option<Timed>,
    /// The warm solve one tick later: that state, the warm solve, and its cold solution.
    pub warm: Option<(RoverState, Timed, Solution)>,
}

/// Accumulated statistics of one solver.
#[derive(Debug, Clone)]
pub struct SolverStats {
    /// Solver.
    pub kind: SolverKind,
    /// Label in the report.
    pub label: String,
    /// Required friction coefficient of the feasible states.
    pub mu: Vec<f64>,
    /// Solve times (ns), all states.
    pub ns: Vec<u64>,
    /// Iterations (LPs or steps), all states.
    pub iterations: Vec<u32>,
    /// Count per status, indexed by `SolveStatus as usize`.
    pub status: [usize; 6],
    /// Largest certified gap (feasible states).
    pub max_gap: f64,
    /// Largest model residual.
    pub max_residual: f64,
}

impl SolverStats {
    fn new(kind: SolverKind, label: impl Into<String>) -> Self {
        Self {
            kind,
            label: label.into(),
            mu: Vec::new(),
            ns: Vec::new(),
            iterations: Vec::new(),
            status: [0; 6],
            max_gap: 0.0,
            max_residual: 0.0,
        }
    }

    fn add(&mut self, t: &Timed) {
        let s = &t.solution;
        self.status[s.status as usize] += 1;
        self.ns.push(t.ns);
        self.iterations.push(s.iterations);
        if s.is_feasible() {
            self.mu.push(s.mu);
            if s.status == SolveStatus::Optimal {
                self.max_gap = self.max_gap.max(s.gap());
            }
        }
        if t.residual.is_finite() {
            self.max_residual = self.max_residual.max(t.residual);
        }
    }

    /// States with a feasible answer.
    pub fn feasible(&self) -> usize {
        self.mu.len()
    }

    /// Time quantile (µs), q in [0, 1].
    pub fn time_us(&self, q: f64) -> f64 {
        let mut v: Vec<f64> = self.ns.iter().map(|&n| n as f64 / 1e3).collect();
        quantile(&mut v, q)
    }

    /// Quantile of the required friction coefficient.
    pub fn mu_q(&self, q: f64) -> f64 {
        let mut v = self.mu.clone();
        quantile(&mut v, q)
    }

    /// Share of feasible states with µ below `x`.
    pub fn share_below(&self, x: f64) -> f64 {
        if self.mu.is_empty() {
            return f64::NAN;
        }
        self.mu.iter().filter(|&&m| m < x).count() as f64 / self.mu.len() as f64
    }
}

/// Nearest-rank quantile (sorts `v`); NaN if empty.
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    v[k]
}

/// The sweep's results.
#[derive(Debug, Clone)]
pub struct SweepReport {
    /// Options used.
    pub options: SweepOptions,
    /// Per solver, in option order.
    pub solvers: Vec<SolverStats>,
    /// The clarabel reference of `exact`.
    pub clarabel: Option<SolverStats>,
    /// The clarabel reference of `exact3d`.
    pub clarabel_3d: Option<SolverStats>,
    /// Largest |dense − clarabel| of the 3D optimum, states compared, disagreements.
    pub check_3d: (f64, usize, usize),
    /// Warm solves of `exact`.
    pub warm: Option<SolverStats>,
    /// Largest |dense − clarabel| of the exact optimum (states where both are optimal).
    pub check_max_diff: f64,
    /// States compared with clarabel.
    pub check_states: usize,
    /// States where dense and clarabel disagree by more than [`CHECK_TOL`] (or in status).
    pub check_disagree: usize,
    /// Largest |warm − cold| of the exact optimum.
    pub warm_max_diff: f64,
    /// States where every selected 2D solver (equal, paper, exact) is feasible.
    pub comparable: usize,
    /// Wins (strictly lowest max|T|/N) per solver among equal/paper/exact, option order.
    pub wins: Vec<(SolverKind, usize)>,
    /// States where the best solvers tie (within [`ORDER_TOL`]).
    pub ties: usize,
    /// States where exact > paper + tol or paper > equal + tol.
    pub order_violations: usize,
    /// Paper chain: started from equal torques / phase one; finished in A / C.
    pub paper_branches: [usize; 4],
    /// Mean saving of exact3d over the exact 2D solution evaluated with lateral forces.
    pub lateral_saving: Option<(f64, usize)>,
}

/// Runs the sweep. `progress(done)` is called after each state, `on_record` with each record
/// (for CSV output).
pub fn run(
    cfg: &LaunchConfig,
    opts: &SweepOptions,
    progress: &mut dyn FnMut(usize),
    on_record: &mut dyn FnMut(&Record),
) -> SweepReport {
    let mut sampler = Sampler::new(opts.seed, opts.ranges);
    let mut ticker = Sampler::new(opts.seed ^ 0x9e37_79b9_7f4a_7c15, opts.ranges);
    let mut opts_run: Vec<(SolverKind, Optimiser)> = opts
        .solvers
        .iter()
        .map(|&k| (k, Optimiser::new(&cfg.rover, &cfg.model, k)))
        .collect();
    let has_exact = opts.solvers.contains(&SolverKind::Exact);
    let mut reference = (has_exact && opts.check_clarabel).then(|| {
        Optimiser::with_settings(
            &cfg.rover,
            &cfg.model,
            SolverKind::Exact,
            Settings {
                backend: Backend::Clarabel,
                warm_start: false,
            },
        )
    });
    let has_3d = opts.solvers.contains(&SolverKind::Exact3d);
    let mut reference_3d = (has_3d && opts.check_clarabel).then(|| {
        Optimiser::with_settings(
            &cfg.rover,
            &cfg.model,
            SolverKind::Exact3d,
            Settings {
                backend: Backend::Clarabel,
                warm_start: false,
            },
        )
    });
    let mut warm_opt = (has_exact && opts.warm_step_deg > 0.0)
        .then(|| Optimiser::new(&cfg.rover, &cfg.model, SolverKind::Exact));
    let mut cold_check = Optimiser::new(&cfg.rover, &cfg.model, SolverKind::Exact);

    let mut report = SweepReport {
        options: opts.clone(),
        solvers: opts
            .solvers
            .iter()
            .map(|&k| SolverStats::new(k, k.as_str()))
            .collect(),
        clarabel: reference
            .as_ref()
            .map(|_| SolverStats::new(SolverKind::Exact, "exact (clarabel)")),
        clarabel_3d: reference_3d
            .as_ref()
            .map(|_| SolverStats::new(SolverKind::Exact3d, "exact3d (clarabel)")),
        check_3d: (0.0, 0, 0),
        warm: warm_opt
            .as_ref()
            .map(|_| SolverStats::new(SolverKind::Exact, "exact (warm)")),
        check_max_diff: 0.0,
        check_states: 0,
        check_disagree: 0,
        warm_max_diff: 0.0,
        comparable: 0,
        wins: opts
            .solvers
            .iter()
            .filter(|k| **k != SolverKind::Exact3d)
            .map(|&k| (k, 0))
            .collect(),
        ties: 0,
        order_violations: 0,
        paper_branches: [0; 4],
        lateral_saving: None,
    };
    let mut saving_sum = 0.0;
    let mut saving_n = 0usize;

    for index in 0..opts.states {
        let state = sampler.state();
        let mut results = Vec::with_capacity(opts_run.len());
        for (k, opt) in opts_run.iter_mut() {
            opt.reset();
            let t = timed(opt, &state);
            results.push((*k, t));
        }
        let clarabel = reference.as_mut().map(|o| timed(o, &state));
        let clarabel_3d = reference_3d.as_mut().map(|o| timed(o, &state));
        let warm = warm_opt.as_mut().map(|o| {
            o.reset();
            let _ = o.solve(&state);
            let next = ticker.next_tick(&state, opts.warm_step_deg);
            let t = timed(o, &next);
            cold_check.reset();
            (next, t, cold_check.solve(&next))
        });

        // Statistics.
        for ((_, t), stats) in results.iter().zip(report.solvers.iter_mut()) {
            stats.add(t);
            if let Some(tr) = t.solution.paper
                && t.solution.is_feasible()
            {
                let b = &mut report.paper_branches;
                b[usize::from(tr.start == PaperStart::PhaseOne)] += 1;
                b[2 + usize::from(tr.finish == PaperFinish::Gradient)] += 1;
            }
        }
        let get = |k: SolverKind| {
            results
                .iter()
                .find(|(kk, _)| *kk == k)
                .map(|(_, t)| t.solution)
        };
        if let (Some(c), Some(stats)) = (&clarabel, report.clarabel.as_mut()) {
            stats.add(c);
            if let Some(d) = get(SolverKind::Exact) {
                report.check_states += 1;
                let both = d.status == SolveStatus::Optimal && c.solution.status == d.status;
                if both {
                    let diff = (d.mu - c.solution.mu).abs();
                    report.check_max_diff = report.check_max_diff.max(diff);
                    if diff > CHECK_TOL {
                        report.check_disagree += 1;
                    }
                } else if c.solution.is_feasible() != d.is_feasible() {
                    report.check_disagree += 1;
                }
            }
        }
        if let (Some(c), Some(stats)) = (&clarabel_3d, report.clarabel_3d.as_mut()) {
            stats.add(c);
            if let Some(d) = get(SolverKind::Exact3d) {
                let chk = &mut report.check_3d;
                chk.1 += 1;
                if d.status == SolveStatus::Optimal && c.solution.status == d.status {
                    let diff = (d.mu - c.solution.mu).abs();
                    chk.0 = chk.0.max(diff);
                    if diff > CHECK_TOL {
                        chk.2 += 1;
                    }
                } else if c.solution.is_feasible() != d.is_feasible() {
                    chk.2 += 1;
                }
            }
        }
        if let (Some((_, w, cold)), Some(stats)) = (&warm, report.warm.as_mut()) {
            stats.add(w);
            if w.solution.status == SolveStatus::Optimal && cold.status == SolveStatus::Optimal {
                report.warm_max_diff = report.warm_max_diff.max((w.solution.mu - cold.mu).abs());
            }
        }
        let two_d: Vec<(SolverKind, Solution)> = results
            .iter()
            .filter(|(k, _)| *k != SolverKind::Exact3d)
            .map(|(k, t)| (*k, t.solution))
            .collect();
        if !two_d.is_empty() && two_d.iter().all(|(_, s)| s.is_feasible()) {
            report.comparable += 1;
            let best = two_d
                .iter()
                .map(|(_, s)| s.mu)
                .fold(f64::INFINITY, f64::min);
            let at_best: Vec<usize> = (0..two_d.len())
                .filter(|&i| two_d[i].1.mu <= best + ORDER_TOL)
                .collect();
            if at_best.len() == 1 {
                report.wins[at_best[0]].1 += 1;
            } else {
                report.ties += 1;
            }
            let mu = |k| two_d.iter().find(|(kk, _)| *kk == k).map(|(_, s)| s.mu);
            let (e, p, x) = (
                mu(SolverKind::Equal),
                mu(SolverKind::Paper),
                mu(SolverKind::Exact),
            );
            let bad = matches!((x, p), (Some(x), Some(p)) if x > p + ORDER_TOL)
                || matches!((p, e), (Some(p), Some(e)) if p > e + ORDER_TOL)
                || matches!((x, e), (Some(x), Some(e)) if x > e + ORDER_TOL);
            if bad {
                report.order_violations += 1;
            }
        }
        if let (Some(x), Some(x3)) = (get(SolverKind::Exact), get(SolverKind::Exact3d))
            && x.status == SolveStatus::Optimal
            && x3.status == SolveStatus::Optimal
        {
            saving_sum += x.forces().mu_3d() - x3.mu;
            saving_n += 1;
        }

        let record = Record {
            index,
            state,
            results,
            clarabel,
            clarabel_3d,
            warm,
        };
        on_record(&record);
        progress(index + 1);
    }
    if saving_n > 0 {
        report.lateral_saving = Some((saving_sum / saving_n as f64, saving_n));
    }
    report
}

fn timed(opt: &mut Optimiser, state: &RoverState) -> Timed {
    let t0 = Instant::now();
    let solution = opt.solve(state);
    let ns = t0.elapsed().as_nanos() as u64;
    let residual = opt
        .last_model()
        .map_or(f64::NAN, |mm| mm.residual(&solution.unknowns()));
    Timed {
        solution,
        ns,
        residual,
    }
}

/// The CSV header of [`csv_rows`].
pub fn csv_header() -> String {
    let mut h = String::from(
        "state,contact_front_deg,contact_left_front_deg,contact_left_rear_deg,\
         contact_right_front_deg,contact_right_rear_deg,contact_rear_deg,bogie_left_deg,\
         bogie_right_deg,fork_deg,roll_deg,pitch_deg,solver,status,mu,mu_3d,lower_bound,\
         solve_us,iterations,pivots",
    );
    for w in shm_types::WHEEL_NAMES {
        let _ = write!(h, ",torque_{w}_nm");
    }
    for w in shm_types::WHEEL_NAMES {
        let _ = write!(h, ",normal_{w}_n");
    }
    h
}

/// One CSV line per solver of a record (the clarabel reference as `exact_clarabel`, the warm
/// solve as `exact_warm` with the next tick's state in its angle columns).
pub fn csv_rows(r: &Record) -> Vec<String> {
    let mut out = Vec::new();
    let mut line = |state: &RoverState, name: &str, t: &Timed| {
        let s = &t.solution;
        let mut l = format!("{}", r.index);
        for v in state.contact_angle {
            let _ = write!(l, ",{:.6}", v.to_degrees());
        }
        for v in [
            state.bogie[0],
            state.bogie[1],
            state.fork,
            state.roll,
            state.pitch,
        ] {
            let _ = write!(l, ",{:.6}", v.to_degrees());
        }
        let num = |v: f64| {
            if v.is_finite() {
                format!("{v:.12}")
            } else {
                String::new()
            }
        };
        let _ = write!(
            l,
            ",{name},{},{},{},{},{:.3},{},{}",
            status_name(s.status),
            num(s.mu),
            num(s.forces().mu_3d()),
            num(s.lower_bound),
            t.ns as f64 / 1e3,
            s.iterations,
            s.pivots
        );
        for v in s.torques {
            let _ = write!(l, ",{}", num(v));
        }
        for v in s.normal {
            let _ = write!(l, ",{}", num(v));
        }
        out.push(l);
    };
    for (k, t) in &r.results {
        line(&r.state, k.as_str(), t);
    }
    if let Some(c) = &r.clarabel {
        line(&r.state, "exact_clarabel", c);
    }
    if let Some(c) = &r.clarabel_3d {
        line(&r.state, "exact3d_clarabel", c);
    }
    if let Some((next, w, _)) = &r.warm {
        line(next, "exact_warm", w);
    }
    out
}

impl SweepReport {
    /// The stats of a solver.
    pub fn stats(&self, k: SolverKind) -> Option<&SolverStats> {
        self.solvers.iter().find(|s| s.kind == k)
    }

    /// Median time of paper over median time of exact (cold), if both ran.
    pub fn paper_exact_ratio(&self) -> Option<f64> {
        let p = self.stats(SolverKind::Paper)?.time_us(0.5);
        let e = self.stats(SolverKind::Exact)?.time_us(0.5);
        Some(p / e)
    }

    /// The printed summary.
    pub fn render(&self) -> String {
        let o = &self.options;
        let r = &o.ranges;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "sweep: {} states, seed {}; uniform ranges (deg): contact [{}, {}], bogie [{}, {}], \
             fork [{}, {}], roll [{}, {}], pitch [{}, {}]",
            o.states,
            o.seed,
            r.contact_deg[0],
            r.contact_deg[1],
            r.bogie_deg[0],
            r.bogie_deg[1],
            r.fork_deg[0],
            r.fork_deg[1],
            r.roll_deg[0],
            r.roll_deg[1],
            r.pitch_deg[0],
            r.pitch_deg[1]
        );
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "{:<18} {:>8} {:>8} {:>8} {:>6} | {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} | {:>8} {:>8} {:>8} | {:>5} {:>4}",
            "solver",
            "feasible",
            "infeas.",
            "degen.",
            "bad",
            "mu p50",
            "p80",
            "p90",
            "p99",
            "max",
            "<0.6",
            "t p50 µs",
            "p99",
            "max",
            "iter",
            "max"
        );
        let rows: Vec<&SolverStats> = self
            .solvers
            .iter()
            .chain(self.clarabel.iter())
            .chain(self.clarabel_3d.iter())
            .chain(self.warm.iter())
            .collect();
        for st in rows {
            let it: Vec<f64> = st.iterations.iter().map(|&i| f64::from(i)).collect();
            let mean_it = if it.is_empty() {
                f64::NAN
            } else {
                it.iter().sum::<f64>() / it.len() as f64
            };
            let max_it = st.iterations.iter().max().copied().unwrap_or(0);
            let _ = writeln!(
                s,
                "{:<18} {:>8} {:>8} {:>8} {:>6} | {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>5.1}% | {:>8.1} {:>8.1} {:>8.1} | {:>5.2} {:>4}",
                st.label,
                st.feasible(),
                st.status[SolveStatus::Infeasible as usize],
                st.status[SolveStatus::Degenerate as usize],
                st.status[SolveStatus::BadInput as usize],
                st.mu_q(0.5),
                st.mu_q(0.8),
                st.mu_q(0.9),
                st.mu_q(0.99),
                st.mu_q(1.0),
                100.0 * st.share_below(0.6),
                st.time_us(0.5),
                st.time_us(0.99),
                st.time_us(1.0),
                mean_it,
                max_it
            );
        }
        let _ = writeln!(
            s,
            "(iter: LPs per solve for exact, phase one included; fixed-point + gradient steps for paper; \
             exact3d: LPs + SOCPs)"
        );
        let _ = writeln!(s);
        let _ = write!(s, "share of feasible states needing mu below:");
        for x in [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0] {
            let _ = write!(s, " {x:>6}");
        }
        let _ = writeln!(s);
        for st in &self.solvers {
            let _ = write!(s, "  {:<40}", st.label);
            for x in [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0] {
                let _ = write!(s, " {:>5.1}%", 100.0 * st.share_below(x));
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s, "  (paper, section IV: 80% of ~20,000 states below 0.6)");
        let _ = writeln!(s);
        if !self.wins.is_empty() {
            let _ = write!(
                s,
                "wins (strictly lowest max|T|/N, {} states where all of them are feasible):",
                self.comparable
            );
            for (k, n) in &self.wins {
                let _ = write!(
                    s,
                    " {} {} ({:.1}%),",
                    k.as_str(),
                    n,
                    pct(*n, self.comparable)
                );
            }
            let _ = writeln!(
                s,
                " tied {} ({:.1}%)",
                self.ties,
                pct(self.ties, self.comparable)
            );
            let _ = writeln!(
                s,
                "ordering exact <= paper <= equal (tol {ORDER_TOL:e}) violated on {} states",
                self.order_violations
            );
        }
        if self.stats(SolverKind::Paper).is_some() {
            let b = self.paper_branches;
            let n = b[0] + b[1];
            let _ = writeln!(
                s,
                "paper chain: started from equal torques {:.1}% / phase-one LP {:.1}% (paper: 91% / 9%); \
                 finished in the fixed point {:.1}% / gradient {:.1}% (paper: 78% / 22%)",
                pct(b[0], n),
                pct(b[1], n),
                pct(b[2], n),
                pct(b[3], n)
            );
        }
        if let Some(x) = self.stats(SolverKind::Exact) {
            let _ = writeln!(
                s,
                "exact: largest certified gap {:.2e} (optimal states {}); largest model residual {:.2e}",
                x.max_gap,
                x.status[SolveStatus::Optimal as usize],
                x.max_residual
            );
        }
        if self.clarabel.is_some() {
            let _ = writeln!(
                s,
                "exact dense vs clarabel on {} states: largest |difference| {:.2e}, disagreements (> {CHECK_TOL:e} or status) {}",
                self.check_states, self.check_max_diff, self.check_disagree
            );
        }
        if let Some(w) = &self.warm {
            let _ = writeln!(
                s,
                "exact warm (next tick, each angle moved by up to {}°): median {:.1} µs, p99 {:.1} µs, max {:.1} µs; |warm - cold| max {:.2e}",
                o.warm_step_deg,
                w.time_us(0.5),
                w.time_us(0.99),
                w.time_us(1.0),
                self.warm_max_diff
            );
        }
        if let Some(x3) = self.stats(SolverKind::Exact3d) {
            let _ = writeln!(
                s,
                "exact3d: largest certified gap {:.2e}; largest model residual {:.2e}",
                x3.max_gap, x3.max_residual
            );
            if self.clarabel_3d.is_some() {
                let (d, n, bad) = self.check_3d;
                let _ = writeln!(
                    s,
                    "exact3d dense cuts vs clarabel second-order cones on {n} states: largest |difference| {d:.2e}, disagreements (> {CHECK_TOL:e} or status) {bad}"
                );
            }
            if let Some((m, n)) = self.lateral_saving {
                let _ = writeln!(
                    s,
                    "exact3d vs the exact 2D answer evaluated with lateral forces: mean saving {m:.4} in max ‖(T,L)‖/N over {n} states"
                );
            }
        }
        if let Some(r) = self.paper_exact_ratio() {
            let _ = writeln!(
                s,
                "median solve time paper / exact = {r:.1} (same run, cold, model building included)"
            );
        }
        let worst = self
            .solvers
            .iter()
            .map(|x| x.max_residual)
            .fold(0.0f64, f64::max);
        let _ = writeln!(
            s,
            "largest relative residual of M U = R over all returned solutions: {worst:.2e}"
        );
        s
    }
}

fn pct(n: usize, d: usize) -> f64 {
    if d == 0 {
        f64::NAN
    } else {
        100.0 * n as f64 / d as f64
    }
}
