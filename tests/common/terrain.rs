//! Terrain files made for a test: ground that starts under the rover.

use rover_config::LaunchConfig;
use std::path::Path;

/// A sine profile z = a·sin(2π(x/λ + phase)) from x = −1 to 4 m, in 1 cm steps.
pub fn sine_profile(path: &Path, amplitude: f64, wavelength: f64, phase: f64) {
    let mut s = String::from("x,z\n");
    for i in 0..=500 {
        let x = -1.0 + 0.01 * f64::from(i);
        let z = amplitude * (std::f64::consts::TAU * (x / wavelength + phase)).sin();
        s.push_str(&format!("{x:.4},{z:.6}\n"));
    }
    std::fs::write(path, s).unwrap();
}

/// An egg-box heightmap z = a·sin(2π(x/λx + phase))·cos(2πy/λy) over x, y ∈ [−1, 3] × [−1, 1] m
/// at `terrain.spacing_m` (rows along y, the first at `terrain.origin_m`).
pub fn egg_box(path: &Path, cfg: &LaunchConfig, phase: f64) {
    let d = cfg.terrain.spacing_m;
    let [x0, y0] = cfg.terrain.origin_m;
    let (nx, ny) = (
        (4.0 / d).round() as usize + 1,
        (2.0 / d).round() as usize + 1,
    );
    let tau = std::f64::consts::TAU;
    let mut s = String::new();
    for j in 0..ny {
        let y = y0 + d * j as f64;
        let row: Vec<String> = (0..nx)
            .map(|i| {
                let x = x0 + d * i as f64;
                let z = 0.02 * (tau * (x / 0.6 + phase)).sin() * (tau * y / 0.8).cos();
                format!("{z:.6}")
            })
            .collect();
        s.push_str(&row.join(","));
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}
