//! Solver benchmark over a fixed seeded state set: one solve per iteration, cycling through the
//! set, so criterion's time is the mean time of one solve (model building included, as in the
//! optimiser process).
//!
//! - `cold/<solver>`: the warm start is cleared before every solve;
//! - `warm/<solver>`: a trajectory (each angle moves by up to 0.5° per tick) solved in order with
//!   the previous solution as the start;
//! - `model/build`: building and reducing the model alone;
//! - `cold/exact-clarabel`: the exact solver with clarabel for every LP (the reference).
//!
//! `cargo bench -p optimiser --bench solvers`

use criterion::{Criterion, criterion_group, criterion_main};
use optimiser::sampling::{Ranges, Sampler};
use optimiser::{Backend, Optimiser, RoverModel, RoverState, Settings, SolverKind};
use std::hint::black_box;
use std::time::Duration;

const SEED: u64 = 2026;
const STATES: usize = 256;

fn cold_states() -> Vec<RoverState> {
    let mut s = Sampler::new(SEED, Ranges::default());
    (0..STATES).map(|_| s.state()).collect()
}

fn trajectory() -> Vec<RoverState> {
    let mut s = Sampler::new(SEED, Ranges::default());
    let mut tick = Sampler::new(SEED + 1, Ranges::default());
    let mut state = s.state();
    (0..STATES)
        .map(|_| {
            state = tick.next_tick(&state, 0.5);
            state
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let cfg = rover_config::LaunchConfig::default();
    let cold = cold_states();
    let traj = trajectory();

    let model = RoverModel::new(&cfg.rover, &cfg.model);
    let mut i = 0;
    c.bench_function("model/build", |b| {
        b.iter(|| {
            i = (i + 1) % STATES;
            black_box(model.build(black_box(&cold[i])).is_ok())
        })
    });

    for kind in [
        SolverKind::Equal,
        SolverKind::Paper,
        SolverKind::Exact,
        SolverKind::Exact3d,
    ] {
        let mut opt = Optimiser::new(&cfg.rover, &cfg.model, kind);
        let mut i = 0;
        c.bench_function(&format!("cold/{}", kind.as_str()), |b| {
            b.iter(|| {
                i = (i + 1) % STATES;
                opt.reset();
                black_box(opt.solve(black_box(&cold[i])).mu)
            })
        });
    }
    for kind in [SolverKind::Exact, SolverKind::Exact3d] {
        let mut opt = Optimiser::new(&cfg.rover, &cfg.model, kind);
        let mut i = 0;
        c.bench_function(&format!("warm/{}", kind.as_str()), |b| {
            b.iter(|| {
                i = (i + 1) % STATES;
                black_box(opt.solve(black_box(&traj[i])).mu)
            })
        });
    }

    let mut group = c.benchmark_group("reference");
    group.sample_size(10);
    let mut opt = Optimiser::with_settings(
        &cfg.rover,
        &cfg.model,
        SolverKind::Exact,
        Settings {
            backend: Backend::Clarabel,
            warm_start: false,
        },
    );
    let mut i = 0;
    group.bench_function("cold/exact-clarabel", |b| {
        b.iter(|| {
            i = (i + 1) % STATES;
            black_box(opt.solve(black_box(&cold[i])).mu)
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
