//! What `rover validate-model` found: per pose and for the whole set, the failed bounds, and
//! the text table.

use super::{DRIFT_BOUND_M, Hold, NORMAL_BOUND_FRAC, WINDOW_S};
use serde::Serialize;
use shm_types::{WHEELS, Wheel};
use std::collections::BTreeMap;

/// One validated pose.
#[derive(Debug, Clone, Serialize)]
pub struct PoseResult {
    /// Pose number (0-based).
    pub pose: usize,
    /// Terrain kind.
    pub terrain: String,
    /// Terrain seed.
    pub terrain_seed: u64,
    /// Reference point x (m).
    pub x_m: f64,
    /// Reference point y (m).
    pub y_m: f64,
    /// Heading (degrees).
    pub yaw_deg: f64,
    /// Samples drawn for this pose (1 = the first fitted).
    pub attempts: usize,
    /// Optimiser status for the estimated state.
    pub status: String,
    /// Friction the optimal torques need.
    pub mu: f64,
    /// Optimal torques Mo for the estimated state (N·m, wheel order).
    pub optimal_nm: [f64; WHEELS],
    /// Torques applied at the end of the window (N·m): Mo plus the velocity loop's Mw.
    pub applied_nm: [f64; WHEELS],
    /// Σ|Mw_i|/R over the weight: the holding force the model's torques missed.
    pub hold_correction_frac_weight: f64,
    /// Normal forces rapier measured (N).
    pub measured_n: [f64; WHEELS],
    /// Normal forces the optimiser predicted for the estimated state (N).
    pub predicted_n: [f64; WHEELS],
    /// Normal forces of the model for the true state and the applied torques (N).
    pub predicted_true_n: [f64; WHEELS],
    /// |predicted − measured| / weight per wheel (estimated state).
    pub error_frac_weight: [f64; WHEELS],
    /// Largest of `error_frac_weight`.
    pub worst_error_frac_weight: f64,
    /// Wheel of `worst_error_frac_weight`.
    #[serde(serialize_with = "wheel_name")]
    pub worst_wheel: Wheel,
    /// Largest |predicted_true − measured| / weight.
    pub worst_true_error_frac_weight: f64,
    /// Largest |estimated − true| over the state vector (degrees)…
    pub state_error_deg: f64,
    /// …and the field where it occurs.
    pub state_error_field: String,
    /// Largest displacement of the body reference point or a wheel centre in the window (m).
    pub drift_m: f64,
    /// Σ|s| of equation (8) over the six wheels in the window (m): sliding, not rolling.
    pub window_slip_m: f64,
}

/// The whole run.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Poses validated.
    pub poses: usize,
    /// Largest per-wheel normal force error over all poses (fraction of the weight).
    pub worst_normal_error_frac_weight: f64,
    /// Largest drift over all poses (m).
    pub worst_drift_m: f64,
    /// As `worst_normal_error_frac_weight`, for the true state.
    pub worst_true_state_normal_error_frac_weight: f64,
    /// Largest velocity-loop correction (fraction of the weight).
    pub worst_hold_correction_frac_weight: f64,
    /// Median velocity-loop correction (fraction of the weight).
    pub median_hold_correction_frac_weight: f64,
    /// Bound on the normal force error (fraction of the weight).
    pub normal_bound_frac_weight: f64,
    /// Bound on the drift (m).
    pub drift_bound_m: f64,
    /// The rover's weight as simulated (N).
    pub weight_n: f64,
    /// Solver.
    pub solver: String,
    /// Whether the model includes the fork and bogie link weights.
    pub include_link_weights: bool,
    /// How the rover was held.
    pub hold: Hold,
    /// Resampled candidate poses, by reason.
    pub resampled: BTreeMap<String, usize>,
    /// Whether every bound held.
    pub passed: bool,
    /// One line per violated bound.
    pub failures: Vec<String>,
    /// Per pose.
    pub per_pose: Vec<PoseResult>,
}

/// One line per violated bound, naming the pose and the wheel.
pub(super) fn failures(per_pose: &[PoseResult]) -> Vec<String> {
    let mut out = Vec::new();
    for p in per_pose {
        let at = format!(
            "pose {} ({} seed {}, x {:.3} m, y {:.3} m, yaw {:.1}°)",
            p.pose, p.terrain, p.terrain_seed, p.x_m, p.y_m, p.yaw_deg
        );
        if exceeds(p.worst_error_frac_weight, NORMAL_BOUND_FRAC) {
            let i = p.worst_wheel.index();
            out.push(format!(
                "{at}, {} wheel: normal force error {:.2}% of the weight (model {:.2} N, rapier \
                 {:.2} N) exceeds {:.0}%",
                p.worst_wheel.name(),
                100.0 * p.worst_error_frac_weight,
                p.predicted_n[i],
                p.measured_n[i],
                100.0 * NORMAL_BOUND_FRAC
            ));
        }
        if exceeds(p.drift_m, DRIFT_BOUND_M) {
            out.push(format!(
                "{at}: the rover moved {:.2} mm in {WINDOW_S} s (bound {:.1} mm)",
                p.drift_m * 1e3,
                DRIFT_BOUND_M * 1e3
            ));
        }
    }
    out
}

/// `x > bound`, or not a number.
pub(super) fn exceeds(x: f64, bound: f64) -> bool {
    x.is_nan() || x > bound
}

fn wheel_name<S: serde::Serializer>(w: &Wheel, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(w.name())
}

/// The text report.
pub fn render(r: &Report) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "quasi-static model vs rapier: {} poses, solver {}, link weights {}, weight {:.1} N, held \
         by {}",
        r.poses,
        r.solver,
        if r.include_link_weights {
            "modelled"
        } else {
            "neglected"
        },
        r.weight_n,
        match r.hold {
            Hold::VelocityLoop => "the torque controller (Mo + velocity loop at Vd = 0)",
            Hold::Torques => "the optimal torques, frozen",
        }
    );
    let _ = writeln!(
        s,
        "{:>4} {:>5} {:>4} {:>6} {:>6} {:>6} {:>5} {:>7} {:>11} {:>8} {:>7} {:>7} {:>8}",
        "pose",
        "kind",
        "seed",
        "x m",
        "y m",
        "yaw°",
        "mu",
        "N err%W",
        "worst wheel",
        "true %W",
        "hold %W",
        "state°",
        "drift mm"
    );
    let _ = writeln!(
        s,
        "  (mu: the friction the optimal torques need; N err %W: the largest difference of a \
         wheel's normal force, model for the estimated state against the physics, in % of the \
         weight, at the worst wheel; true %W: the same for the true state; hold %W: the force \
         the velocity loop added to hold the rover; state°: the largest error of the estimated \
         angles; drift mm: the most the body or a wheel moved)"
    );
    for p in &r.per_pose {
        let _ = writeln!(
            s,
            "{:>4} {:>5} {:>4} {:>6.2} {:>6.2} {:>6.0} {:>5.3} {:>7.2} {:>11} {:>8.2} {:>7.2} \
             {:>7.2} {:>8.3}",
            p.pose,
            p.terrain,
            p.terrain_seed,
            p.x_m,
            p.y_m,
            p.yaw_deg,
            p.mu,
            100.0 * p.worst_error_frac_weight,
            p.worst_wheel.name(),
            100.0 * p.worst_true_error_frac_weight,
            100.0 * p.hold_correction_frac_weight,
            p.state_error_deg,
            p.drift_m * 1e3
        );
    }
    let _ = writeln!(
        s,
        "worst normal force error: {:.2}% of the weight for the estimated state (bound {:.0}%), \
         {:.2}% for the true state",
        100.0 * r.worst_normal_error_frac_weight,
        100.0 * r.normal_bound_frac_weight,
        100.0 * r.worst_true_state_normal_error_frac_weight,
    );
    let _ = writeln!(
        s,
        "worst drift: {:.3} mm in {WINDOW_S} s (bound {:.1} mm)",
        r.worst_drift_m * 1e3,
        r.drift_bound_m * 1e3
    );
    if r.hold == Hold::VelocityLoop {
        let _ = writeln!(
            s,
            "velocity-loop correction to the optimal torques: median {:.2}%, worst {:.2}% of the \
             weight",
            100.0 * r.median_hold_correction_frac_weight,
            100.0 * r.worst_hold_correction_frac_weight
        );
    }
    if r.resampled.is_empty() {
        let _ = writeln!(s, "resampled: none");
    } else {
        let list: Vec<String> = r
            .resampled
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        let _ = writeln!(s, "resampled: {}", list.join(", "));
    }
    let _ = writeln!(s, "{}", if r.passed { "PASS" } else { "FAIL" });
    s
}
