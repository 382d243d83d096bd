//! Physics of the simulated rover: statics, holding on a slope, driving, the watchdog,
//! determinism. Every number the tests compare against is derived from the launch config.

mod scratch;
use scratch::Scratch;

use rover_config::{FrictionPatch, LaunchConfig, SafeState, TerrainKind};
use shm_types::{Actuation, DriverState, HwMotors, HwSensors, RunEnd, SimTruth, WHEELS};
use simulator::drive::SpeedHold;
use simulator::{GRAVITY, Simulator};

fn sense(sim: &mut Simulator) -> (HwSensors, SimTruth) {
    let (mut hw, mut t) = (HwSensors::default(), SimTruth::default());
    sim.sense(&mut hw, &mut t);
    (hw, t)
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn rapier_mass_is_the_configured_mass() {
    let cfg = LaunchConfig::default();
    let sim = Simulator::new(&cfg).unwrap();
    let m = cfg.rover.total_mass();
    assert!(
        (sim.total_mass() - m).abs() < 1e-4 * m,
        "{} vs {m}",
        sim.total_mass()
    );
}

#[test]
fn at_rest_on_flat_ground_the_normal_forces_carry_the_weight() {
    let cfg = LaunchConfig::default();
    let mut sim = Simulator::new(&cfg).unwrap();
    let weight = cfg.rover.total_mass() * GRAVITY;
    for _ in 0..50 {
        sim.step_torques(&[0.0; WHEELS]);
        let (_, t) = sense(&mut sim);
        let sum: f64 = t.normal_n.iter().sum();
        assert!(
            (sum - weight).abs() < 0.01 * weight,
            "Σ N = {sum:.2} N, weight {weight:.2} N"
        );
        assert_eq!(t.contact_mask, 0b111111, "every wheel touches the ground");
        for i in 0..WHEELS {
            assert!(t.normal_n[i] > 5.0, "wheel {i} carries {} N", t.normal_n[i]);
            assert!(t.contact_angle_rad[i].abs() < 0.2f64.to_radians());
        }
        assert!(!sim.body_touches_ground());
    }
}

fn slope_cfg(deg: f64) -> LaunchConfig {
    let mut cfg = LaunchConfig::default();
    cfg.terrain.kind = TerrainKind::Slope;
    cfg.terrain.slope_deg = deg;
    cfg.terrain.friction = 0.7;
    cfg
}

/// Equal torques that balance the downhill pull: Σ T = W sin α, T = M / R.
fn holding_torque(cfg: &LaunchConfig) -> f64 {
    cfg.rover.total_mass()
        * GRAVITY
        * cfg.terrain.slope_deg.to_radians().sin()
        * cfg.rover.wheel_radius()
        / WHEELS as f64
}

#[test]
fn equal_holding_torques_hold_the_rover_on_a_10_degree_slope() {
    let cfg = slope_cfg(10.0);
    let mut sim = Simulator::new(&cfg).unwrap();
    let m = holding_torque(&cfg);
    let (_, t0) = sense(&mut sim);
    let mut worst = 0.0f64;
    for _ in 0..500 {
        sim.step_torques(&[m; WHEELS]);
        let (_, t) = sense(&mut sim);
        worst = worst.max(dist(t.position_m, t0.position_m));
    }
    let (_, t) = sense(&mut sim);
    assert!(worst < 0.002, "moved {worst:.5} m in 5 s");
    // The contact forces balance gravity: traction W sin α, normal W cos α.
    let w = cfg.rover.total_mass() * GRAVITY;
    let a = cfg.terrain.slope_deg.to_radians();
    let st: f64 = t.traction_n.iter().sum();
    let sn: f64 = t.normal_n.iter().sum();
    assert!((st - w * a.sin()).abs() < 0.01 * w, "Σ T = {st}");
    assert!((sn - w * a.cos()).abs() < 0.01 * w, "Σ N = {sn}");
    assert!(
        (t.rpy_rad[1] - a).abs() < 0.5f64.to_radians(),
        "pitch {}",
        t.rpy_rad[1]
    );
    assert!(t.wheel_slip_total_m.iter().sum::<f64>() < 0.002);
}

#[test]
fn the_watchdog_brake_holds_the_rover_parked_on_a_15_degree_slope() {
    // Settled braked from the drop; a viscous brake alone would let it roll at the speed where
    // the brake torque balances the downhill pull (~0.4 N·m per wheel: ~4 cm/s here).
    let cfg = slope_cfg(15.0);
    let mut sim = Simulator::new(&cfg).unwrap();
    let (_, t0) = sense(&mut sim);
    for _ in 0..200 {
        sim.step(None);
    }
    let (_, t) = sense(&mut sim);
    let moved = dist(t.position_m, t0.position_m);
    assert!(moved < 2e-4, "moved {moved:.6} m in 2 s");
    // Facing uphill, the brakes carry the downhill pull forward: Σ M = W sin α · R.
    let sm: f64 = t.applied_torque_nm.iter().sum();
    let want = holding_torque(&cfg) * WHEELS as f64;
    assert!((sm - want).abs() < 0.02 * want, "Σ M = {sm}, want {want}");
}

#[test]
fn the_brake_stops_a_rover_driving_up_a_15_degree_slope_and_holds_it_there() {
    // Braked while it climbs: it must stop and stay, not settle into rolling back at the speed
    // where a viscous brake balances the downhill pull.
    let cfg = slope_cfg(15.0);
    let mut sim = Simulator::new(&cfg).unwrap();
    let mut hold = SpeedHold::new(0.1, cfg.rover.torque_max_nm);
    let (mut hw, mut t) = (HwSensors::default(), SimTruth::default());
    for _ in 0..300 {
        sim.sense(&mut hw, &mut t);
        let m = hold.torques(&t, cfg.stack.control_dt());
        sim.step_torques(&m);
    }
    let (_, moving) = sense(&mut sim);
    assert!(
        moving.speed_mps > 0.08,
        "climbing at {} m/s",
        moving.speed_mps
    );
    let mut furthest = moving.position_m[0];
    let mut worst: f64 = 0.0;
    for _ in 0..300 {
        sim.step(None);
        let (_, t) = sense(&mut sim);
        furthest = furthest.max(t.position_m[0]);
        worst = worst.max(furthest - t.position_m[0]);
    }
    let (_, t) = sense(&mut sim);
    assert!(t.speed_mps.abs() < 1e-3, "still at {} m/s", t.speed_mps);
    // The viscous brake stops it, the hold's spring gives a little under this slope's pull;
    // the stack's fault invariant allows 5 mm.
    assert!(worst < 0.005, "rolled back {worst} m");
}

#[test]
fn a_driver_cycling_between_holding_torque_and_the_brake_does_not_ratchet_the_rover_back() {
    // A driver that re-arms and drops to its brake again and again (commands late on a busy
    // machine) while the rover stands on a 17° climb: the brake catches each wheel at the torque
    // the motor held it with, so no switch moves the rover, however many there are.
    let cfg = slope_cfg(17.0);
    let mut sim = Simulator::new(&cfg).unwrap();
    for _ in 0..100 {
        sim.step(None);
    }
    let (_, t) = sense(&mut sim);
    let held = t.applied_torque_nm;
    let x0 = t.position_m[0];
    let mut worst: f64 = 0.0;
    for _ in 0..40 {
        for _ in 0..3 {
            sim.step_torques(&held);
        }
        for _ in 0..3 {
            sim.step(None);
        }
        let (_, t) = sense(&mut sim);
        worst = worst.max(x0 - t.position_m[0]);
    }
    assert!(worst < 0.001, "rolled back {worst} m over 40 switches");
}

#[test]
fn constant_equal_torques_drive_forward_and_slip_is_reported_per_wheel() {
    let cfg = LaunchConfig::default();
    let mut sim = Simulator::new(&cfg).unwrap();
    let (_, t0) = sense(&mut sim);
    let mut slip_sum = [0.0; WHEELS];
    let mut disp_sum = [0.0; WHEELS];
    for _ in 0..300 {
        sim.step_torques(&[0.08; WHEELS]);
        let (_, t) = sense(&mut sim);
        for i in 0..WHEELS {
            slip_sum[i] += t.wheel_slip_m[i].abs();
            disp_sum[i] += t.wheel_disp_m[i];
        }
    }
    let (hw, t) = sense(&mut sim);
    let dx = t.position_m[0] - t0.position_m[0];
    assert!(dx > 0.2, "moved {dx} m forward");
    assert!(
        t.position_m[1].abs() < 0.01 * dx,
        "drifted sideways {}",
        t.position_m[1]
    );
    assert!((t.distance_m - dx).abs() < 0.01 * dx);
    assert!(t.speed_mps > 0.0);
    for i in 0..WHEELS {
        assert!((slip_sum[i] - t.wheel_slip_total_m[i]).abs() < 1e-12);
        assert!(
            t.wheel_slip_total_m[i] < 0.02 * dx,
            "wheel {i} slipped {}",
            t.wheel_slip_total_m[i]
        );
        assert!(
            (disp_sum[i] - dx).abs() < 0.02 * dx,
            "wheel {i} displacement {}",
            disp_sum[i]
        );
        // Rolling without slip: the wheel turned by its displacement over R, and the encoder
        // counts agree with the true wheel angle.
        let turns = t.wheel_angle_rad[i] * cfg.rover.wheel_radius();
        assert!((turns - disp_sum[i]).abs() < 0.02 * dx);
        let counts = (t.wheel_angle_rad[i] / std::f64::consts::TAU * cfg.sensors.encoder_cpr as f64)
            .floor() as i64;
        assert_eq!(hw.encoder_counts[i], counts);
        assert!((t.applied_torque_nm[i] - 0.08).abs() < 1e-12);
    }
    assert!(t.motor_energy_j > 0.0);
}

#[test]
fn torques_are_saturated_and_non_finite_ones_ignored() {
    // Saturation alone: the DC motor curve (tested with the simulator's unit tests) would lower
    // the torque of a wheel that speeds up within the tick.
    let mut cfg = LaunchConfig::default();
    cfg.rover.motor_no_load_speed_rad_s = 0.0;
    let mut sim = Simulator::new(&cfg).unwrap();
    sim.step_torques(&[100.0, -100.0, f64::NAN, f64::INFINITY, 0.1, 0.0]);
    let (_, t) = sense(&mut sim);
    let m = cfg.rover.torque_max_nm;
    let want = [m, -m, 0.0, 0.0, 0.1, 0.0];
    for (got, want) in t.applied_torque_nm.iter().zip(want) {
        assert!((got - want).abs() < 1e-9, "{:?}", t.applied_torque_nm);
    }
}

#[test]
fn a_driver_in_its_safe_state_is_braked_by_the_amplifiers_whatever_torque_it_sends() {
    // A motor driver that has just (re)started is in its safe state: the amplifiers brake and
    // hold the wheels, as their watchdog would, without counting a missed command.
    let cfg = LaunchConfig::default();
    let mut sim = Simulator::new(&cfg).unwrap();
    for _ in 0..100 {
        sim.step_torques(&[0.3; WHEELS]);
    }
    let (_, fast) = sense(&mut sim);
    assert!(fast.speed_mps > 0.05, "{}", fast.speed_mps);
    let safe = HwMotors {
        state: DriverState::SafeBrake,
        torque_nm: [2.0; WHEELS],
        ..HwMotors::default()
    };
    for _ in 0..50 {
        sim.step(Some(&safe));
    }
    let (_, t) = sense(&mut sim);
    assert_eq!(t.missed_commands, 0);
    assert_eq!(t.actuation, Actuation::DriverSafe);
    assert!(t.speed_mps.abs() < 0.02, "still at {} m/s", t.speed_mps);
    for _ in 0..50 {
        sim.step(Some(&safe));
    }
    let (_, later) = sense(&mut sim);
    let moved = dist(later.position_m, t.position_m);
    assert!(moved < 1e-4, "moved {moved:.6} m while held");
    // Armed again, its torques drive the wheels.
    let armed = HwMotors {
        state: DriverState::Armed,
        torque_nm: [0.3; WHEELS],
        ..HwMotors::default()
    };
    for _ in 0..50 {
        sim.step(Some(&armed));
    }
    let (_, t) = sense(&mut sim);
    assert_eq!(t.actuation, Actuation::Commanded);
    assert!(t.speed_mps > 0.05, "{}", t.speed_mps);
}

#[test]
fn watchdog_brakes_or_frees_the_wheels_and_counts_missed_commands() {
    for state in [SafeState::Brake, SafeState::ZeroTorque] {
        let mut cfg = LaunchConfig::default();
        cfg.motor_driver.safe_state = state;
        let mut sim = Simulator::new(&cfg).unwrap();
        for _ in 0..100 {
            sim.step_torques(&[0.3; WHEELS]);
        }
        let (_, fast) = sense(&mut sim);
        for _ in 0..50 {
            sim.step(None);
        }
        let (_, t) = sense(&mut sim);
        assert_eq!(t.missed_commands, 50);
        assert_eq!(t.actuation, Actuation::Watchdog);
        match state {
            // The brake stops the rover within half a second (µ·g is the limit: ~0.1 s here).
            SafeState::Brake => {
                assert!(t.speed_mps.abs() < 0.02, "still at {} m/s", t.speed_mps);
                for i in 0..WHEELS {
                    assert!(t.applied_torque_nm[i].abs() <= cfg.rover.torque_max_nm + 1e-9);
                }
                // Stopped, it stays where it stopped: no creep, no spring back.
                for _ in 0..50 {
                    sim.step(None);
                }
                let (_, later) = sense(&mut sim);
                let moved = dist(later.position_m, t.position_m);
                assert!(moved < 1e-4, "moved {moved:.6} m after stopping");
            }
            // Zero torque: it coasts, slowed only by rolling resistance.
            SafeState::ZeroTorque => {
                assert!(
                    t.speed_mps > 0.8 * fast.speed_mps,
                    "{} vs {}",
                    t.speed_mps,
                    fast.speed_mps
                );
                assert_eq!(t.applied_torque_nm, [0.0; WHEELS]);
            }
        }
    }
}

#[test]
fn a_run_finishes_by_distance_or_duration() {
    let mut cfg = LaunchConfig::default();
    cfg.stack.distance_m = 0.05;
    cfg.stack.duration_s = 3.0;
    let mut sim = Simulator::new(&cfg).unwrap();
    let mut hold = SpeedHold::new(0.1, cfg.rover.torque_max_nm);
    let (mut hw, mut t) = (HwSensors::default(), SimTruth::default());
    while !sim.ended() {
        sim.sense(&mut hw, &mut t);
        let m = hold.torques(&t, cfg.stack.control_dt());
        sim.step_torques(&m);
        assert!(sim.tick() < 300, "never finished");
    }
    sim.sense(&mut hw, &mut t);
    assert_eq!(t.end, RunEnd::Finished);
    assert!(t.distance_m >= 0.05 && t.time_s < 3.0);

    // A duration alone is the run's end condition: reaching it is finishing.
    cfg.stack.distance_m = 0.0;
    cfg.stack.duration_s = 0.5;
    let mut sim = Simulator::new(&cfg).unwrap();
    let mut n = 0;
    while !sim.ended() {
        sim.step_torques(&[0.0; WHEELS]);
        n += 1;
    }
    assert_eq!(n, 50);
    assert_eq!(sim.end(), RunEnd::Finished);

    // A duration that runs out before the distance is a time limit, not a finish.
    cfg.stack.distance_m = 5.0;
    let mut sim = Simulator::new(&cfg).unwrap();
    while !sim.ended() {
        sim.step_torques(&[0.0; WHEELS]);
    }
    assert_eq!(sim.end(), RunEnd::TimeLimit);
    assert_eq!(sim.tick(), 50);
}

#[test]
fn a_rover_driven_off_the_end_of_a_profile_has_fallen_off() {
    // A 1 m profile and a 3 m run: the front wheel goes over the end of the terrain.
    let scratch = Scratch::new("falloff");
    let dir = scratch.path().to_path_buf();
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("short.csv");
    std::fs::write(&file, "x,z\n-0.6,0\n1.0,0\n").unwrap();
    let mut cfg = LaunchConfig::default();
    cfg.terrain.kind = rover_config::TerrainKind::Profile;
    cfg.terrain.file = file.display().to_string();
    cfg.stack.distance_m = 3.0;
    cfg.stack.duration_s = 60.0;
    let mut sim = Simulator::new(&cfg).unwrap();
    let t = simulator::drive::run_to_end(&mut sim, 0.3, cfg.rover.torque_max_nm, 0.01);
    assert_eq!(t.end, RunEnd::FellOff, "at x = {}", t.position_m[0]);
    assert!(
        t.position_m[0] < 1.0,
        "it ended when a wheel left the terrain, at x = {}",
        t.position_m[0]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_terrain_that_does_not_cover_the_start_footprint_is_refused_by_name_and_range() {
    // The profile starts at x = 0: the rover's rear wheel, at x = −0.3, would hang over nothing.
    let scratch = Scratch::new("footprint");
    let dir = scratch.path().to_path_buf();
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("starts_at_zero.csv");
    std::fs::write(&file, "x,z\n0,0\n2.0,0\n").unwrap();
    let mut cfg = LaunchConfig::default();
    cfg.terrain.kind = rover_config::TerrainKind::Profile;
    cfg.terrain.file = file.display().to_string();
    let Err(err) = Simulator::new(&cfg) else {
        panic!("a start footprint over nothing was accepted");
    };
    let err = err.to_string();
    for part in [
        "starts_at_zero.csv",
        "x [0.000, 2.000]",
        "x [-0.375",
        "sim.start_xy_m",
    ] {
        assert!(err.contains(part), "{part:?} missing from: {err}");
    }
    // Moving the start onto the terrain is the documented way out.
    cfg.sim.start_xy_m = [1.0, 0.0];
    assert!(Simulator::new(&cfg).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

fn trace(cfg: &LaunchConfig, ticks: usize) -> Vec<(HwSensors, SimTruth)> {
    let mut sim = Simulator::new(cfg).unwrap();
    let mut hold = SpeedHold::new(0.1, cfg.rover.torque_max_nm);
    let mut out = Vec::new();
    for k in 0..ticks {
        let (hw, t) = sense(&mut sim);
        let m = hold.torques(&t, cfg.stack.control_dt());
        if k % 37 == 5 {
            sim.step(None);
        } else {
            sim.step_torques(&m);
        }
        out.push((hw, t));
    }
    out
}

#[test]
fn two_simulators_from_the_same_config_are_bit_identical() {
    let mut cfg = LaunchConfig::default();
    cfg.terrain.kind = TerrainKind::Type1;
    let a = trace(&cfg, 150);
    let b = trace(&cfg, 150);
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(x == y, "tick {k} differs");
    }
    // Another noise seed changes the sensors but not the physics.
    cfg.stack.seed = 99;
    let c = trace(&cfg, 150);
    assert!(
        a.iter().zip(&c).all(|(x, y)| x.1 == y.1),
        "truth depends on the noise seed"
    );
    assert!(
        a.iter().zip(&c).any(|(x, y)| x.0 != y.0),
        "noise ignores the seed"
    );
}

#[test]
fn a_slippery_patch_under_the_rover_lets_it_slide_and_one_elsewhere_does_not() {
    // Equal holding torques on 10° need µ ≈ 0.18 at every wheel: a µ = 0.05 patch under the
    // rover cannot hold it, the same patch 3 m away changes nothing.
    for (x_m, slides) in [([-5.0, 5.0], true), ([3.0, 5.0], false)] {
        let mut cfg = slope_cfg(10.0);
        cfg.terrain.friction_patches = vec![FrictionPatch {
            x_m,
            y_m: [-5.0, 5.0],
            friction: 0.05,
        }];
        let mut sim = Simulator::new(&cfg).unwrap();
        let m = holding_torque(&cfg);
        let (_, t0) = sense(&mut sim);
        for _ in 0..200 {
            sim.step_torques(&[m; WHEELS]);
        }
        let (_, t) = sense(&mut sim);
        let moved = dist(t.position_m, t0.position_m);
        if slides {
            assert!(
                moved > 0.05,
                "patch under the rover: moved only {moved} m in 2 s"
            );
        } else {
            assert!(moved < 0.002, "patch elsewhere: moved {moved} m in 2 s");
        }
    }
}

#[test]
fn a_driver_cycling_between_pushing_and_the_brake_on_a_climb_never_rolls_the_rover_back() {
    // Re-armed for three periods at a little more than the holding torques (the rover creeps up
    // the 17° climb), then braked for six, twenty times: the brake stops the creeping wheels and
    // holds them; the hold's spring may not give back what the creep gained, switch after switch.
    let cfg = slope_cfg(17.0);
    let mut sim = Simulator::new(&cfg).unwrap();
    for _ in 0..100 {
        sim.step(None);
    }
    let (_, t) = sense(&mut sim);
    let push = t.applied_torque_nm.map(|x| 1.15 * x);
    let x0 = t.position_m[0];
    let (mut furthest, mut worst) = (x0, 0.0f64);
    for _ in 0..20 {
        for k in 0..9 {
            if k < 3 {
                sim.step_torques(&push);
            } else {
                sim.step(None);
            }
            let (_, t) = sense(&mut sim);
            furthest = furthest.max(t.position_m[0]);
            worst = worst.max(furthest - t.position_m[0]);
        }
    }
    let (_, t) = sense(&mut sim);
    assert!(worst < 0.001, "rolled back {worst} m from its furthest");
    assert!(t.position_m[0] >= x0, "lost {} m", x0 - t.position_m[0]);
}
