//! A braked rover at rest is at rest, in the physics and in its own sensors, on ground that
//! starts under it: sine profiles of several phases and wavelengths, a heightmap and a slope.
//!
//! Over 2 s after settling, the body's true lateral speed stays below 1 mm/s RMS, the lateral
//! specific force (noise off) does not alternate from tick to tick, and where the quasi-static
//! model applies (six wheels on the ground, the fork inside its limits) the wheels' normal
//! forces are the model's for the torques the brakes hold, as `rover validate-model` checks
//! them.

mod common;

use common::TempDir;
use common::terrain::{egg_box, sine_profile};
use optimiser::{RoverModel, RoverState};
use rover_config::{LaunchConfig, TerrainKind};
use shm_types::{HwMotors, HwSensors, SimTruth, WHEELS};
use simulator::{GRAVITY, Simulator};

/// Largest RMS of the body's true lateral speed at rest (m/s).
const LATERAL_RMS_MPS: f64 = 0.001;
/// A tick-to-tick change of the lateral specific force smaller than this is no alternation
/// (m/s²): 2.5 σ of the accelerometer's default noise. The solver leaves a residual of up to
/// ~0.035 m/s² on some poses; the chatter of a rover that is not at rest has steps of 0.3–4 m/s².
const ALTERNATION_STEP_MPS2: f64 = 0.05;
/// Largest share of ticks whose lateral specific force turns back against the last change.
const ALTERNATION_SHARE: f64 = 0.05;
/// Largest difference between a wheel's normal force and the model's, as a fraction of the
/// rover's weight (`rover validate-model`'s bound).
const NORMAL_FRAC: f64 = 0.05;

/// What a braked rover did over its window at rest.
struct Rest {
    lateral_rms: f64,
    alternations: usize,
    ticks: usize,
    /// Largest |N_i − N_model,i| / weight, where the model applies.
    normal_error: Option<f64>,
}

fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let u = [x, y, z];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    std::array::from_fn(|k| v[k] + w * t[k] + ut[k])
}

/// Settles the rover (the launch file's `sim.settle_s`, braked), holds it braked for 1 s more,
/// then measures 2 s.
fn braked_rest(cfg: &LaunchConfig) -> Rest {
    let mut sim = Simulator::new(cfg).expect("terrain builds");
    let braked = HwMotors::default();
    let (mut hw, mut t) = (HwSensors::default(), SimTruth::default());
    let ticks_per_s = cfg.stack.control_hz.round() as usize;
    for _ in 0..ticks_per_s {
        sim.step(Some(&braked));
    }
    let (mut lateral_sq, mut accel) = (0.0, Vec::new());
    let (mut normal, mut torque) = ([0.0; WHEELS], [0.0; WHEELS]);
    let mut model_applies = true;
    let (fork_lo, fork_hi) = (
        cfg.rover.fork_limits_deg[0].to_radians(),
        cfg.rover.fork_limits_deg[1].to_radians(),
    );
    let n = 2 * ticks_per_s;
    let mut truths = Vec::with_capacity(n);
    for _ in 0..n {
        sim.step(Some(&braked));
        sim.sense(&mut hw, &mut t);
        let body_y = rotate(t.orientation, [0.0, 1.0, 0.0]);
        let vy: f64 = (0..3).map(|k| t.velocity_mps[k] * body_y[k]).sum();
        lateral_sq += vy * vy;
        accel.push(f64::from(hw.accel_counts[1]) * cfg.sensors.accel_lsb);
        for i in 0..WHEELS {
            normal[i] += t.normal_n[i] / n as f64;
            torque[i] += t.applied_torque_nm[i] / n as f64;
        }
        model_applies &= t.normal_n.iter().all(|&x| x > 0.0)
            && t.fork_rad > fork_lo + 0.01
            && t.fork_rad < fork_hi - 0.01;
        truths.push(t);
    }
    let alternations = accel
        .windows(3)
        .filter(|w| {
            let (d1, d2) = (w[1] - w[0], w[2] - w[1]);
            d1 * d2 < 0.0 && d1.abs() > ALTERNATION_STEP_MPS2 && d2.abs() > ALTERNATION_STEP_MPS2
        })
        .count();
    let last = truths.last().expect("ticks measured");
    let state = RoverState {
        contact_angle: last.contact_angle_rad,
        bogie: last.bogie_rad,
        fork: last.fork_rad,
        roll: last.rpy_rad[0],
        pitch: last.rpy_rad[1],
    };
    let weight = cfg.rover.total_mass() * GRAVITY;
    let normal_error = model_applies
        .then(|| {
            let model = RoverModel::new(&cfg.rover, &cfg.model);
            model.normals_for_torques(&state, &torque).ok()
        })
        .flatten()
        .map(|m| {
            (0..WHEELS)
                .map(|i| (normal[i] - m[i]).abs() / weight)
                .fold(0.0, f64::max)
        });
    Rest {
        lateral_rms: (lateral_sq / n as f64).sqrt(),
        alternations,
        ticks: n,
        normal_error,
    }
}

fn quiet() -> LaunchConfig {
    let mut cfg = LaunchConfig::default();
    cfg.sensors.accel_noise = 0.0;
    cfg
}

fn check(name: &str, cfg: &LaunchConfig) -> Rest {
    let r = braked_rest(cfg);
    eprintln!(
        "{name}: lateral {:.3} mm/s RMS, {} alternations in {} ticks, normal error {}",
        r.lateral_rms * 1e3,
        r.alternations,
        r.ticks,
        r.normal_error
            .map_or("(model does not apply)".into(), |e| format!(
                "{:.1}% of weight",
                100.0 * e
            ))
    );
    assert!(
        r.lateral_rms < LATERAL_RMS_MPS,
        "{name}: lateral speed {:.3} mm/s RMS at rest",
        r.lateral_rms * 1e3
    );
    assert!(
        (r.alternations as f64) < ALTERNATION_SHARE * r.ticks as f64,
        "{name}: the lateral specific force alternates on {} of {} ticks",
        r.alternations,
        r.ticks
    );
    if let Some(e) = r.normal_error {
        assert!(
            e < NORMAL_FRAC,
            "{name}: normal forces {:.1}% of the weight from the model's",
            100.0 * e
        );
    }
    r
}

#[test]
fn a_braked_rover_on_sine_profiles_of_any_phase_is_at_rest() {
    let dir = TempDir::new("rest-sine");
    let mut modelled = 0;
    let mut cases = 0;
    for (amplitude, wavelength) in [(0.025, 0.6), (0.02, 0.9)] {
        for phase in [0.0, 0.25, 0.5, 0.75] {
            let file = dir.join(format!("sine_{wavelength}_{phase}.csv"));
            sine_profile(&file, amplitude, wavelength, phase);
            let mut cfg = quiet();
            cfg.terrain.kind = TerrainKind::Profile;
            cfg.terrain.file = file.display().to_string();
            let r = check(&format!("sine λ {wavelength} m phase {phase}"), &cfg);
            modelled += usize::from(r.normal_error.is_some());
            cases += 1;
        }
    }
    // Most poses have six wheels down; the model check must not be vacuous.
    assert!(
        modelled * 2 > cases,
        "the model applied to {modelled} of {cases} poses"
    );
}

#[test]
fn a_braked_rover_on_a_heightmap_and_a_slope_is_at_rest() {
    let dir = TempDir::new("rest-heightmap");
    for phase in [0.25, 0.5] {
        let mut cfg = quiet();
        let file = dir.join(format!("egg_box_{phase}.csv"));
        egg_box(&file, &cfg, phase);
        cfg.terrain.kind = TerrainKind::Heightmap;
        cfg.terrain.file = file.display().to_string();
        check(&format!("egg-box heightmap phase {phase}"), &cfg);
    }
    let mut cfg = quiet();
    cfg.terrain.kind = TerrainKind::Slope;
    cfg.terrain.slope_deg = 10.0;
    let r = check("10° slope", &cfg);
    assert!(r.normal_error.is_some(), "six wheels on a plane slope");
}
