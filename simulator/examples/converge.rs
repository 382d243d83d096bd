//! Convergence of a 2 m type-1 run: total slip S (eq. 9) against physics rate and solver
//! iterations (the launch defaults' constraint and stabilisation passes per iteration).
//!
//! `cargo run --release -p simulator --example converge -- [DISTANCE_M] [SEED]`
use simulator::{Simulator, drive::run_to_end};

fn run(hz: f64, iters: u32, dist: f64, seed: u64) -> (f64, f64, f64) {
    let mut cfg = rover_config::LaunchConfig::default();
    cfg.terrain.kind = rover_config::TerrainKind::Type1;
    cfg.terrain.seed = seed;
    cfg.stack.physics_hz = hz;
    cfg.sim.solver_iterations = iters;
    cfg.stack.distance_m = dist;
    cfg.stack.duration_s = 120.0;
    let mut sim = Simulator::new(&cfg).unwrap();
    let t0 = std::time::Instant::now();
    let t = run_to_end(
        &mut sim,
        0.1,
        cfg.rover.torque_max_nm,
        cfg.stack.control_dt(),
    );
    (
        t.wheel_slip_total_m.iter().sum(),
        t.time_s,
        t0.elapsed().as_secs_f64(),
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dist: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    for (hz, it) in [
        (100.0, 6),
        (200.0, 6),
        (400.0, 6),
        (100.0, 12),
        (300.0, 4),
        (1000.0, 8),
    ] {
        let (s, t, w) = run(hz, it, dist, seed);
        println!("physics {hz:>6} Hz, {it} iterations: S = {s:.4} m over {t:.2} s (wall {w:.2} s)");
    }
}
