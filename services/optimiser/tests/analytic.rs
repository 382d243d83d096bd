//! Analytic cases: flat ground, uniform slopes (exact = tan θ up to the slope where the equal-ratio
//! solution leaves the constraints), equal torques worse where the normal forces differ, and a
//! hand-derived side slope for the 3D variant.

use optimiser::geometry::{GRAVITY, rot_up};
use optimiser::{Optimiser, RoverModel, RoverState, SolverKind};
use rover_config::{LaunchConfig, Model, Rover};
use shm_types::{SolveStatus, WHEELS, Wheel};

const ALL: [SolverKind; 4] = [
    SolverKind::Equal,
    SolverKind::Paper,
    SolverKind::Exact,
    SolverKind::Exact3d,
];

fn cfg() -> LaunchConfig {
    LaunchConfig::default()
}

#[test]
fn flat_ground_carries_the_weight_and_needs_no_friction() {
    for links in [false, true] {
        let c = cfg();
        let model = Model {
            include_link_weights: links,
        };
        for kind in ALL {
            let mut opt = Optimiser::new(&c.rover, &model, kind);
            let s = opt.solve(&RoverState::default());
            let weight = opt.model().weight();
            let sum: f64 = s.normal.iter().sum();
            assert!(
                ((sum - weight) / weight).abs() < 1e-9,
                "{kind:?} links {links}: ΣN = {sum}, weight {weight}"
            );
            assert!(s.mu.abs() < 1e-12, "{kind:?}: mu {}", s.mu);
            assert!(s.traction.iter().all(|t| t.abs() < 1e-9));
            assert!(s.lateral.iter().all(|l| l.abs() < 1e-9));
            assert!(s.is_feasible(), "{kind:?}: {:?}", s.status);
            if kind == SolverKind::Exact {
                assert_eq!(s.status, SolveStatus::Optimal);
                assert!(s.lower_bound.abs() < 1e-12);
            }
        }
    }
    // The link masses are exactly the difference.
    let r = Rover::default();
    let with = RoverModel::new(
        &r,
        &Model {
            include_link_weights: true,
        },
    );
    let without = RoverModel::new(
        &r,
        &Model {
            include_link_weights: false,
        },
    );
    let links = r.fork_link_mass_kg + 2.0 * r.bogie_link_mass_kg;
    assert!((with.mass() - without.mass() - links).abs() < 1e-12);
    assert!((with.mass() - r.total_mass()).abs() < 1e-12);
}

/// The slope range (degrees) where the equal-ratio solution T = tan θ · N satisfies the
/// constraints, found by bisection on "exact optimum = tan θ", with the constraint that binds.
fn slope_limit(opt: &mut Optimiser, uphill: bool) -> (f64, String) {
    let sign = if uphill { 1.0 } else { -1.0 };
    let ok = |opt: &mut Optimiser, deg: f64| {
        let th = (sign * deg).to_radians();
        let s = opt.solve(&RoverState::plane(0.0, th));
        s.status == SolveStatus::Optimal && (s.mu - th.tan().abs()).abs() <= 1e-9
    };
    let (mut lo, mut hi) = (0.0, 60.0);
    assert!(ok(opt, lo) && !ok(opt, hi));
    while hi - lo > 1e-6 {
        let mid = 0.5 * (lo + hi);
        if ok(opt, mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // What binds at the limit (forces of the last slope with equal ratios).
    let s = opt.solve(&RoverState::plane(0.0, (sign * lo).to_radians()));
    let m = opt.model();
    let mut what = String::new();
    for w in Wheel::ALL {
        let i = w.index();
        if s.normal[i] - m.normal_min() < 1e-3 {
            what += &format!("{} unloads (N = N_min); ", w.name());
        }
        if m.traction_max() - s.traction[i].abs() < 1e-3 {
            what += &format!("{} motor saturates (|M| = M_max); ", w.name());
        }
    }
    (sign * lo, what)
}

#[test]
fn uniform_slope_needs_exactly_tan_theta() {
    let c = cfg();
    let mut exact = Optimiser::new(&c.rover, &c.model, SolverKind::Exact);
    let (up, up_what) = slope_limit(&mut exact, true);
    let (down, down_what) = slope_limit(&mut exact, false);
    println!("equal ratios (exact = tan θ) hold for pitch in [{down:.4}°, {up:.4}°]");
    println!("  uphill limit {up:.4}°: {up_what}");
    println!("  downhill limit {down:.4}°: {down_what}");
    assert!(up > 40.0 && up < 45.0, "uphill limit {up}");
    assert!(down < -20.0 && down > -30.0, "downhill limit {down}");
    assert!(!up_what.is_empty() && !down_what.is_empty());

    let mut equal = Optimiser::new(&c.rover, &c.model, SolverKind::Equal);
    let mut deg = down;
    while deg <= up {
        let th: f64 = deg.to_radians();
        let s = exact.solve(&RoverState::plane(0.0, th));
        assert_eq!(s.status, SolveStatus::Optimal, "{deg}°");
        assert!(
            (s.mu - th.tan().abs()).abs() <= 1e-9,
            "{deg}°: {} vs tan {}",
            s.mu,
            th.tan()
        );
        assert!(s.gap() < 1e-9);
        // All ratios equal: T_i = tan θ N_i.
        for i in 0..WHEELS {
            assert!((s.traction[i] - th.tan() * s.normal[i]).abs() <= 1e-8 * s.normal[i]);
        }
        // ΣT / ΣN = tan θ: the lower bound every solver respects.
        let e = equal.solve(&RoverState::plane(0.0, th));
        let spread = e.normal.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - e.normal.iter().cloned().fold(f64::INFINITY, f64::min);
        if deg.abs() >= 1.0 {
            assert!(spread > 1.0, "normal forces differ on a slope");
            assert!(
                e.mu > th.tan().abs() * (1.0 + 1e-3),
                "{deg}°: equal torques {} should need more than tan θ = {}",
                e.mu,
                th.tan()
            );
        }
        assert!(e.mu >= s.mu - 1e-9);
        deg += 0.5;
    }
    // Beyond the limits the optimum needs more than tan θ.
    for deg in [up + 1.0, down - 1.0] {
        let th: f64 = deg.to_radians();
        let s = exact.solve(&RoverState::plane(0.0, th));
        assert!(s.mu > th.tan().abs() + 1e-6, "{deg}°: {}", s.mu);
    }
}

#[test]
fn slope_forces_match_the_tilted_gravity_picture() {
    // On a uniform slope every contact force is parallel to gravity: F_i = N_i (tan θ, 0, 1).
    let c = cfg();
    let mut exact = Optimiser::new(&c.rover, &c.model, SolverKind::Exact);
    let th: f64 = 20f64.to_radians();
    let s = exact.solve(&RoverState::plane(0.0, th));
    let w = exact.model().weight();
    let sum_n: f64 = s.normal.iter().sum();
    let sum_t: f64 = s.traction.iter().sum();
    assert!((sum_n - w * th.cos()).abs() < 1e-9 * w);
    assert!((sum_t - w * th.sin()).abs() < 1e-9 * w);
    // Torques are R·T.
    let r = c.rover.wheel_radius();
    for i in 0..WHEELS {
        assert!((s.torques[i] - r * s.traction[i]).abs() < 1e-12);
    }
}

/// A rover whose fork and bogie pivots sit at contact height, so that (on a plane, γ = 0) the
/// normal forces do not depend on the tractions and the side-slope optimum has a closed form.
fn pivots_at_contact_height() -> Rover {
    let mut r = Rover::default();
    let radius = r.wheel_radius();
    r.fork_pivot_m[2] = -radius;
    r.bogie_pivot_m[2] = -radius;
    r
}

#[test]
fn side_slope_3d_matches_the_hand_derived_optimum() {
    let r = pivots_at_contact_height();
    // The paper's model (no link weights), which the hand derivation below uses.
    let model = Model {
        include_link_weights: false,
    };
    let roll: f64 = 10f64.to_radians();
    // Hand derivation (all γ, β, φ = 0, pitch 0, roll r; g_B = −g(0, sin r, cos r)):
    // fork: −(x_f − x_pf) N_f + (x_f − x_pf) g cos r (m_wheel + m_steer) + spring = 0;
    // My with ΣT = 0 and Σ m_k x_k = 0 (front/rear symmetric): Σ x_i N_i = 0, so N_rear = N_front;
    // L_front + L_rear = W sin r (Fy), and only the front and rear wheels carry L, so
    // max ‖(T, L)‖/N ≥ W sin r / (N_front + N_rear), reached with T = 0, L_front = L_rear.
    let arm = r.front_axle_m[0] - r.fork_pivot_m[0];
    let n_front = GRAVITY * roll.cos() * (r.wheel_mass_kg + r.steering_mass_kg)
        + r.fork_spring_moment(0.0) / arm;
    let mass = r.body_mass_kg + 6.0 * r.wheel_mass_kg + 2.0 * r.steering_mass_kg;
    let w = mass * GRAVITY;
    let expected = w * roll.sin() / (2.0 * n_front);

    let state = RoverState::plane(roll, 0.0);
    let mut x3 = Optimiser::new(&r, &model, SolverKind::Exact3d);
    let s = x3.solve(&state);
    assert_eq!(s.status, SolveStatus::Optimal);
    println!("side slope 10°: exact3d {} (hand-derived {expected})", s.mu);
    assert!((s.mu - expected).abs() < 1e-8, "{} vs {expected}", s.mu);
    assert!(s.gap() < 1e-7);
    assert!((s.normal[0] - n_front).abs() < 1e-9 * n_front);
    assert!((s.normal[5] - n_front).abs() < 1e-9 * n_front);
    assert!((s.lateral[0] + s.lateral[1] - w * roll.sin()).abs() < 1e-9 * w);

    // clarabel's second-order cones agree.
    let mut reference = Optimiser::with_settings(
        &r,
        &model,
        SolverKind::Exact3d,
        optimiser::Settings {
            backend: optimiser::Backend::Clarabel,
            warm_start: false,
        },
    );
    let c = reference.solve(&state);
    assert!((c.mu - expected).abs() < 1e-8, "clarabel {c:?}");

    // The 2D objective ignores the lateral forces: no traction is needed at all.
    let mut x2 = Optimiser::new(&r, &model, SolverKind::Exact);
    let s2 = x2.solve(&state);
    assert!(s2.mu.abs() < 1e-12);
}

#[test]
fn conventions_of_the_geometry() {
    let r = Rover::default();
    let m = RoverModel::new(&r, &Model::default());
    // rot_up raises the front.
    assert!(rot_up(0.1, [1.0, 0.0, 0.0])[2] > 0.0);
    // Fork angle positive: front wheel up. Bogie angle positive: its front wheel up, rear down.
    let mut s = RoverState {
        fork: 0.2,
        ..RoverState::default()
    };
    s.bogie = [0.1, -0.1];
    let a = m.axles(&s);
    let a0 = m.axles(&RoverState::default());
    assert!(a[Wheel::Front.index()][2] > a0[Wheel::Front.index()][2]);
    assert!(a[Wheel::LeftFront.index()][2] > 0.0 && a[Wheel::LeftRear.index()][2] < 0.0);
    assert!(a[Wheel::RightFront.index()][2] < 0.0 && a[Wheel::RightRear.index()][2] > 0.0);
    // Nominal axles at z = 0, bogie axles at pivot.x ± spacing/2, right side mirrored.
    for p in a0 {
        assert!(p[2].abs() < 1e-15);
    }
    assert!((a0[1][0] - a0[2][0] - r.bogie_wheel_spacing_m).abs() < 1e-15);
    assert!((a0[1][1] + a0[3][1]).abs() < 1e-15);
    // A positive contact angle puts the contact ahead of the axle (meeting an obstacle).
    let mut s = RoverState::default();
    s.contact_angle[0] = 30f64.to_radians();
    let mm = m.build(&s).expect("regular");
    assert!(mm.contact_point[0][0] > mm.axle[0][0]);
    assert!(mm.normal[0][0] < 0.0, "the obstacle pushes the wheel back");
    // A positive spring moment pushes the front wheel down: more preload, more front load.
    let mut stiff = r.clone();
    stiff.fork_spring_precompression_m *= 2.0;
    let mut o1 = Optimiser::new(&r, &Model::default(), SolverKind::Equal);
    let mut o2 = Optimiser::new(&stiff, &Model::default(), SolverKind::Equal);
    let n1 = o1.solve(&RoverState::default()).normal[0];
    let n2 = o2.solve(&RoverState::default()).normal[0];
    assert!(n2 > n1);
    // Roll left side up: the right wheels carry more.
    let mut e = Optimiser::new(&r, &Model::default(), SolverKind::Equal);
    let s = e.solve(&RoverState::plane(10f64.to_radians(), 0.0));
    assert!(s.normal[Wheel::RightRear.index()] > s.normal[Wheel::LeftRear.index()]);
    // Pitch nose up: positive torques (driving forward holds the rover on the slope).
    let s = e.solve(&RoverState::plane(0.0, 10f64.to_radians()));
    assert!(s.torques.iter().all(|&t| t > 0.0));
}

#[test]
fn steep_slopes_are_infeasible_with_a_least_bad_answer() {
    let c = cfg();
    for kind in ALL {
        let mut opt = Optimiser::new(&c.rover, &c.model, kind);
        let s = opt.solve(&RoverState::plane(0.0, 58f64.to_radians()));
        assert_eq!(s.status, SolveStatus::Infeasible, "{kind:?}");
        // The answer is published and satisfies the model equations.
        let mm = opt.last_model().expect("model");
        assert!(mm.residual(&s.unknowns()) < 1e-9);
        assert!(s.torques.iter().all(|t| t.is_finite()));
    }
}
