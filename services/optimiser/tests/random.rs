//! Seeded random states: exact ≤ paper ≤ equal where all are feasible, certified gaps, model
//! residuals, dense vs clarabel, warm vs cold, and the 3D variant against its reference.

use optimiser::sampling::{Ranges, Sampler};
use optimiser::{Backend, Optimiser, Settings, SolverKind};
use rover_config::LaunchConfig;
use shm_types::SolveStatus;

const STATES: usize = 2000;

fn solvers(cfg: &LaunchConfig) -> [Optimiser; 3] {
    [SolverKind::Equal, SolverKind::Paper, SolverKind::Exact]
        .map(|k| Optimiser::new(&cfg.rover, &cfg.model, k))
}

#[test]
fn exact_is_never_worse_and_every_answer_satisfies_the_model() {
    let cfg = LaunchConfig::default();
    let [mut equal, mut paper, mut exact] = solvers(&cfg);
    let mut reference = Optimiser::with_settings(
        &cfg.rover,
        &cfg.model,
        SolverKind::Exact,
        Settings {
            backend: Backend::Clarabel,
            warm_start: false,
        },
    );
    let mut sampler = Sampler::new(42, Ranges::default());
    let (mut comparable, mut max_gap, mut max_res, mut max_diff) = (0, 0.0f64, 0.0f64, 0.0f64);
    for k in 0..STATES {
        let s = sampler.state();
        exact.reset();
        let x = exact.solve(&s);
        let e = equal.solve(&s);
        let p = paper.solve(&s);
        for (name, sol, opt) in [
            ("exact", &x, &exact),
            ("equal", &e, &equal),
            ("paper", &p, &paper),
        ] {
            let mm = opt.last_model().expect("regular state");
            let res = mm.residual(&sol.unknowns());
            assert!(res < 1e-9, "state {k} {name}: residual {res}");
            max_res = max_res.max(res);
        }
        assert!(
            matches!(x.status, SolveStatus::Optimal | SolveStatus::Infeasible),
            "{k}: {:?}",
            x.status
        );
        if x.status == SolveStatus::Optimal {
            assert!(x.gap() < 1e-7, "state {k}: gap {}", x.gap());
            assert!(x.gap() >= 0.0);
            max_gap = max_gap.max(x.gap());
            // The answer meets the constraints.
            let m = exact.model();
            for i in 0..6 {
                assert!(x.normal[i] >= m.normal_min() - 1e-9);
                assert!(x.torques[i].abs() <= m.torque_max() + 1e-9);
            }
        }
        if x.is_feasible() && p.is_feasible() && e.is_feasible() {
            comparable += 1;
            assert!(
                x.mu <= p.mu + 1e-9,
                "state {k}: exact {} > paper {}",
                x.mu,
                p.mu
            );
            assert!(
                p.mu <= e.mu + 1e-9,
                "state {k}: paper {} > equal {}",
                p.mu,
                e.mu
            );
        }
        // Paper never reports a worse answer than equal torques when those are feasible.
        if e.is_feasible() {
            assert!(p.is_feasible());
        }
        // clarabel on a subset (it is slow).
        if k % 4 == 0 {
            let c = reference.solve(&s);
            assert_eq!(c.status, x.status, "state {k}");
            if c.status == SolveStatus::Optimal {
                let d = (c.mu - x.mu).abs();
                assert!(d < 1e-7, "state {k}: dense {} clarabel {}", x.mu, c.mu);
                max_diff = max_diff.max(d);
            }
        }
    }
    println!(
        "{STATES} states: {comparable} comparable, max gap {max_gap:.2e}, max residual {max_res:.2e}, \
         max |dense - clarabel| {max_diff:.2e}"
    );
    assert!(comparable > STATES / 2);
}

#[test]
fn warm_start_gives_the_cold_answer() {
    let cfg = LaunchConfig::default();
    let mut warm = Optimiser::new(&cfg.rover, &cfg.model, SolverKind::Exact);
    let mut cold = Optimiser::with_settings(
        &cfg.rover,
        &cfg.model,
        SolverKind::Exact,
        Settings {
            backend: Backend::Dense,
            warm_start: false,
        },
    );
    let mut sampler = Sampler::new(7, Ranges::default());
    let mut ticker = Sampler::new(8, Ranges::default());
    let mut state = sampler.state();
    let mut warm_lps = 0;
    let mut cold_lps = 0;
    for k in 0..STATES {
        // A trajectory: mostly small steps, sometimes a jump.
        state = if k % 50 == 0 {
            sampler.state()
        } else {
            ticker.next_tick(&state, 0.5)
        };
        let w = warm.solve(&state);
        let c = cold.solve(&state);
        assert_eq!(w.status, c.status, "tick {k}");
        if c.status == SolveStatus::Optimal {
            assert!((w.mu - c.mu).abs() < 1e-9, "tick {k}: {} vs {}", w.mu, c.mu);
            assert!(w.gap() < 1e-7);
        }
        warm_lps += w.iterations;
        cold_lps += c.iterations;
    }
    println!(
        "LPs per tick: warm {:.2}, cold {:.2}",
        warm_lps as f64 / STATES as f64,
        cold_lps as f64 / STATES as f64
    );
}

#[test]
fn exact3d_dense_agrees_with_second_order_cones() {
    let cfg = LaunchConfig::default();
    let mut dense = Optimiser::new(&cfg.rover, &cfg.model, SolverKind::Exact3d);
    let mut cones = Optimiser::with_settings(
        &cfg.rover,
        &cfg.model,
        SolverKind::Exact3d,
        Settings {
            backend: Backend::Clarabel,
            warm_start: false,
        },
    );
    let mut exact = Optimiser::new(&cfg.rover, &cfg.model, SolverKind::Exact);
    let mut sampler = Sampler::new(3, Ranges::default());
    for k in 0..200 {
        let s = sampler.state();
        let d = dense.solve(&s);
        let c = cones.solve(&s);
        let x = exact.solve(&s);
        assert_eq!(d.status, c.status, "state {k}");
        if d.status == SolveStatus::Optimal {
            assert!(d.gap() < 1e-7, "state {k}: gap {}", d.gap());
            assert!(
                (d.mu - c.mu).abs() < 1e-7,
                "state {k}: {} vs {}",
                d.mu,
                c.mu
            );
            // The lateral forces only add demand.
            assert!(d.mu >= x.mu - 1e-9);
            assert!((d.forces().mu_3d() - d.mu).abs() < 1e-12);
            let mm = dense.last_model().expect("model");
            assert!(mm.residual(&d.unknowns()) < 1e-9);
        }
    }
}
