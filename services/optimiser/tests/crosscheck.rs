//! The exact optimum against an independent method: bisection over the same constraints, each
//! feasibility question answered by a dense tableau simplex (phase one, Bland's rule) on the
//! full 15×20 model as printed (not the reduced form the optimiser uses).

mod common;

use optimiser::sampling::{Ranges, Sampler};
use optimiser::{Optimiser, RoverModel, RoverState, SolverKind};
use rover_config::LaunchConfig;
use shm_types::SolveStatus;

#[test]
fn exact_equals_bisection_with_an_independent_simplex() {
    let cfg = LaunchConfig::default();
    let model = RoverModel::new(&cfg.rover, &cfg.model);
    let mut exact = Optimiser::new(&cfg.rover, &cfg.model, SolverKind::Exact);
    let mut sampler = Sampler::new(2024, Ranges::default());
    let mut max_diff: f64 = 0.0;
    let n = 300;
    for k in 0..n {
        let s = sampler.state();
        let mm = model.build(&s).expect("regular");
        exact.reset();
        let x = exact.solve(&s);
        let hi = if x.mu.is_finite() { x.mu + 0.5 } else { 1e3 };
        let b = common::bisect(&mm, &model, hi, 1e-10);
        match (x.status, b) {
            (SolveStatus::Optimal, Some(b)) => {
                let d = (x.mu - b).abs();
                assert!(d < 1e-7, "state {k}: exact {} bisection {b}", x.mu);
                max_diff = max_diff.max(d);
            }
            (SolveStatus::Infeasible, None) => {}
            other => panic!("state {k}: {other:?}"),
        }
    }
    println!("{n} states: max |exact - bisection| = {max_diff:.2e}");
}

#[test]
fn infeasible_states_agree_and_the_answer_is_least_bad() {
    let cfg = LaunchConfig::default();
    let model = RoverModel::new(&cfg.rover, &cfg.model);
    let mut exact = Optimiser::new(&cfg.rover, &cfg.model, SolverKind::Exact);
    let mut checked = 0;
    // Steep slopes, and random states with a steep pitch.
    let mut sampler = Sampler::new(
        5,
        Ranges {
            pitch_deg: [45.0, 60.0],
            ..Ranges::default()
        },
    );
    let mut states: Vec<RoverState> = (50..=60)
        .map(|d| RoverState::plane(0.0, f64::from(d).to_radians()))
        .collect();
    states.extend((0..40).map(|_| sampler.state()));
    for s in states {
        let mm = model.build(&s).expect("regular");
        let x = exact.solve(&s);
        let feasible = common::feasible(&mm, &model, None).0;
        assert_eq!(x.status == SolveStatus::Infeasible, !feasible, "{s:?}");
        if x.status == SolveStatus::Infeasible {
            // The published answer minimises the largest violation (N).
            let v = common::least_violation(&mm, &model);
            let m = exact.model();
            let mine = (0..6)
                .map(|i| (m.normal_min() - x.normal[i]).max(x.traction[i].abs() - m.traction_max()))
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(v > 0.0);
            assert!((mine - v).abs() < 1e-7, "least violation {mine} vs {v}");
            assert!(mm.residual(&x.unknowns()) < 1e-9);
            checked += 1;
        }
    }
    assert!(checked >= 5, "only {checked} infeasible states");
    println!("{checked} infeasible states checked");
}
