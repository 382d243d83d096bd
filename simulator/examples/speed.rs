//! Times the simulator alone (no IPC) on a terrain kind.
//!
//! `cargo run --release -p simulator --example speed -- [flat|slope|type1|type2] [SECONDS] [SPACING_M] [PHYSICS_HZ] [SUBSTEPS] [PGS] [STAB]`
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut cfg = rover_config::LaunchConfig::default();
    cfg.terrain.kind = match args.get(1).map(String::as_str).unwrap_or("type2") {
        "flat" => rover_config::TerrainKind::Flat,
        "slope" => rover_config::TerrainKind::Slope,
        "type1" => rover_config::TerrainKind::Type1,
        _ => rover_config::TerrainKind::Type2,
    };
    cfg.terrain.slope_deg = 10.0;
    let secs: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    if let Some(sp) = args.get(3).and_then(|s| s.parse().ok()) {
        cfg.terrain.spacing_m = sp;
    }
    if let Some(hz) = args.get(4).and_then(|s| s.parse().ok()) {
        cfg.stack.physics_hz = hz;
    }
    if let Some(n) = args.get(5).and_then(|s| s.parse().ok()) {
        cfg.sim.solver_iterations = n;
    }
    if let Some(n) = args.get(6).and_then(|s| s.parse().ok()) {
        cfg.sim.pgs_iterations = n;
    }
    if let Some(n) = args.get(7).and_then(|s| s.parse().ok()) {
        cfg.sim.stabilization_iterations = n;
    }
    match simulator::perf::measure_speed(&cfg, secs) {
        Ok(r) => println!("{:?}: {r:#?}", cfg.terrain.kind),
        Err(e) => eprintln!("{e}"),
    }
}
