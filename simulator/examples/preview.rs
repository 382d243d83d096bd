//! Writes a PNG preview of the terrain a launch file configures.
//!
//! `cargo run --release -p simulator --example preview -- [KIND] [OUT.png] [SEED]`
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut cfg = rover_config::LaunchConfig::default();
    let kind = args.get(1).map(String::as_str).unwrap_or("type1");
    cfg.terrain.kind = match kind {
        "flat" => rover_config::TerrainKind::Flat,
        "slope" => rover_config::TerrainKind::Slope,
        "type2" => rover_config::TerrainKind::Type2,
        _ => rover_config::TerrainKind::Type1,
    };
    cfg.terrain.slope_deg = 10.0;
    if let Some(s) = args.get(3) {
        cfg.terrain.seed = s.parse().unwrap_or(1);
    }
    let out = args
        .get(2)
        .cloned()
        .unwrap_or_else(|| format!("/tmp/{kind}.png"));
    match simulator::preview(&cfg, std::path::Path::new(&out)) {
        Ok(info) => println!("{out}: {info:?}"),
        Err(e) => eprintln!("{e}"),
    }
}
