//! The traction mode through the controller's public interface: its parts switched one by one
//! against torque mode's command.

use controller::Controller;
use rover_config::{ControllerMode, LaunchConfig};
use shm_types::{
    CommandStatus, ContactSource, ControlMode, EstimateStatus, Header, Sensors, SolveStatus,
    Solver, State, Torques, WHEELS, WheelCmd, sensor_valid,
};

fn cfg(mode: ControllerMode, parts: bool) -> LaunchConfig {
    let mut c = LaunchConfig::default();
    let t = &mut c.controller;
    t.mode = mode;
    t.accel_mps2 = 0.0;
    t.slew_nm_per_s = 1e5;
    t.traction_speed_estimate = parts;
    t.traction_spin_limit = parts;
    t.traction_mu_estimate = parts;
    t.traction_slowdown = parts;
    t.traction_heading_hold = parts;
    t.traction_recovery = parts;
    t.traction_rate_retry = parts;
    t.traction_slip_damping = parts;
    c
}

fn state(tick: u64, speed: f64) -> State {
    State {
        header: Header {
            tick,
            ..Header::default()
        },
        contact_source: [ContactSource::Tactile; WHEELS],
        speed_mps: speed,
        valid: sensor_valid::ALL,
        status: EstimateStatus::Valid,
        ..State::default()
    }
}

fn torques(tick: u64, mo: f64, normal: f64, traction: f64) -> Torques {
    Torques {
        header: Header {
            tick,
            ..Header::default()
        },
        solver: Solver::Exact,
        status: SolveStatus::Optimal,
        torque_nm: [mo; WHEELS],
        normal_n: [normal; WHEELS],
        traction_n: [traction; WHEELS],
        mu: traction / normal,
        lower_bound: traction / normal,
        ..Torques::default()
    }
}

fn sensors(tick: u64, rates: [f64; WHEELS], yaw_rate: f64) -> Sensors {
    Sensors {
        header: Header {
            tick,
            ..Header::default()
        },
        wheel_rate_rad_s: rates,
        gyro_rad_s: [0.0, 0.0, yaw_rate],
        accel_mps2: [0.0, 0.0, shm_types::GRAVITY],
        dt_s: 0.01,
        valid: sensor_valid::ALL,
        ..Sensors::default()
    }
}

/// One tick of `ctl` with the state's speed `v`, wheel rates `rates`, yaw rate `yaw` and the
/// optimiser's Mo, N and T.
fn tick(
    ctl: &mut Controller,
    k: u64,
    v: f64,
    rates: [f64; WHEELS],
    yaw: f64,
    t: (f64, f64, f64),
) -> WheelCmd {
    let mut out = WheelCmd::default();
    ctl.observe_sensors(&sensors(k, rates, yaw));
    ctl.update(
        &state(k, v),
        Some(&torques(k, t.0, t.1, t.2)),
        k,
        0.01,
        &mut out,
    );
    out
}

const R: f64 = 0.075;

#[test]
fn with_every_part_off_traction_commands_what_torque_mode_does() {
    let mut traction = Controller::new(&cfg(ControllerMode::Traction, false));
    let mut torque = Controller::new(&cfg(ControllerMode::Torque, false));
    for k in 0..600 {
        let x = k as f64 * 0.01;
        let v = 0.05 + 0.04 * (3.0 * x).sin();
        // Two wheels spinning and a turn: none of it may matter with the parts off.
        let mut rates = [v / R; WHEELS];
        rates[1] *= 3.0;
        rates[4] *= 2.0;
        let t = (0.2 + 0.1 * x.cos(), 12.0 + 3.0 * x.sin(), 5.0);
        let a = tick(&mut traction, k, v, rates, 0.2, t);
        let b = tick(&mut torque, k, v, rates, 0.2, t);
        assert_eq!(a.torque_nm, b.torque_nm, "tick {k}");
        assert_eq!(a.mc_nm, b.mc_nm, "tick {k}");
        assert_eq!(a.status, b.status);
        assert_eq!(a.mode, ControlMode::Traction);
        assert_eq!(a.setpoint_scale, 1.0);
        assert_eq!(a.heading_correction_nm, 0.0);
    }
}

#[test]
fn a_wheel_spinning_at_three_times_its_rolling_rate_gets_its_torque_capped() {
    let mut c = cfg(ControllerMode::Traction, false);
    c.controller.traction_spin_limit = true;
    let mut ctl = Controller::new(&c);
    let mut free = Controller::new(&cfg(ControllerMode::Traction, false));
    let v = 0.1;
    let mut rates = [v / R; WHEELS];
    // Settle at speed, every wheel rolling.
    let t = (1.5, 12.0, 4.0);
    for k in 0..100 {
        tick(&mut ctl, k, v, rates, 0.0, t);
        tick(&mut free, k, v, rates, 0.0, t);
    }
    rates[2] = 3.0 * v / R;
    let (mut a, mut b) = (WheelCmd::default(), WheelCmd::default());
    for k in 100..150 {
        a = tick(&mut ctl, k, v, rates, 0.0, t);
        b = tick(&mut free, k, v, rates, 0.0, t);
    }
    assert_eq!(a.spin_flags & 0b11_1111, 1 << 2, "{:#x}", a.spin_flags);
    assert_ne!(a.spin_flags & (1 << (16 + 2)), 0, "wheel 2 capped");
    // Onset cut 10 % and 0.49 s of decay at 1 s: wheel 2 carries at most 0.9·e^-0.49 of its
    // torque.
    let bound = b.torque_nm[2] * 0.9 * (-0.49f64).exp() + 1e-9;
    assert!(bound > 0.1 * c.rover.torque_max_nm, "above the cap's floor");
    assert!(a.torque_nm[2] <= bound, "{} vs {}", a.torque_nm[2], bound);
    // Its cut goes to the gripping wheels: the total stays.
    let sum = |c: &WheelCmd| c.torque_nm.iter().sum::<f64>();
    assert!(
        (sum(&a) - sum(&b)).abs() < 1e-6,
        "{} vs {}",
        sum(&a),
        sum(&b)
    );
    assert!(a.torque_nm[1] > b.torque_nm[1] + 0.01);
    // Once it rolls again its cap climbs back.
    rates[2] = v / R;
    for k in 150..600 {
        a = tick(&mut ctl, k, v, rates, 0.0, t);
        b = tick(&mut free, k, v, rates, 0.0, t);
    }
    assert_eq!(a.spin_flags, 0);
    assert!((a.torque_nm[2] - b.torque_nm[2]).abs() < 1e-9);
}

#[test]
fn the_velocity_loop_does_not_wind_up_against_a_capped_wheel() {
    let mut c = cfg(ControllerMode::Traction, false);
    c.controller.traction_spin_limit = true;
    let mut ctl = Controller::new(&c);
    // Stuck at half the speed with every wheel spinning: the integral stays where it was. (With
    // one wheel spinning the others take its cut, and the loop integrates on.)
    let rates = [3.0 * 0.05 / R; WHEELS];
    let t = (0.3, 12.0, 4.0);
    tick(&mut ctl, 0, 0.05, [0.05 / R; WHEELS], 0.0, t);
    // The tick the spin starts caps every wheel; from the next on nothing takes the cut.
    tick(&mut ctl, 1, 0.05, rates, 0.0, t);
    let before = ctl.traction().velocity_pid().integral();
    for k in 2..300 {
        tick(&mut ctl, k, 0.05, rates, 0.0, t);
    }
    let after = ctl.traction().velocity_pid().integral();
    assert!((after - before).abs() < 1e-12, "{before} → {after}");
}

#[test]
fn the_set_point_drops_while_the_optimiser_needs_more_than_mu_hat_and_recovers() {
    let mut c = cfg(ControllerMode::Traction, false);
    c.controller.traction_slowdown = true;
    c.controller.traction_mu_init = 0.4;
    let min = c.controller.traction_min_scale;
    let mut ctl = Controller::new(&c);
    let rates = [0.1 / R; WHEELS];
    // The optimiser needs 0.5 > µ̂ = 0.4: down to the minimum scale within 2 s.
    let mut out = WheelCmd::default();
    for k in 0..200 {
        out = tick(&mut ctl, k, 0.1, rates, 0.0, (0.3, 10.0, 5.0));
    }
    assert!(
        (out.setpoint_scale - min).abs() < 1e-9,
        "{}",
        out.setpoint_scale
    );
    assert!(
        out.speed_error_mps < -0.05,
        "the set-point is below the speed"
    );
    // Feasible again (0.2): back to full speed within 4 s.
    for k in 200..600 {
        out = tick(&mut ctl, k, 0.1, rates, 0.0, (0.3, 10.0, 2.0));
    }
    assert_eq!(out.setpoint_scale, 1.0);
    assert!(out.speed_error_mps.abs() < 1e-12);
    assert!(
        out.mu_hat.iter().all(|m| (m - 0.4).abs() < 1e-12),
        "µ̂ stays without its key"
    );
}

#[test]
fn a_heading_error_puts_more_torque_on_the_side_that_turns_it_back() {
    let mut c = cfg(ControllerMode::Traction, false);
    c.controller.traction_heading_hold = true;
    let mut ctl = Controller::new(&c);
    let rates = [0.1 / R; WHEELS];
    let t = (0.3, 12.0, 4.0);
    let mut out = WheelCmd::default();
    // Turning right (clockwise from above) for 0.2 s, then steady.
    for k in 0..20 {
        out = tick(&mut ctl, k, 0.1, rates, -0.25, t);
    }
    for k in 20..25 {
        out = tick(&mut ctl, k, 0.1, rates, 0.0, t);
    }
    let [front, lf, lr, rf, rr, rear] = out.torque_nm;
    assert!(
        out.heading_correction_nm > 0.09,
        "{}",
        out.heading_correction_nm
    );
    assert!(rf > lf + 0.18 && rr > lr + 0.18, "{:?}", out.torque_nm);
    assert!(
        (front - rear).abs() < 1e-12,
        "the centre wheels do not steer"
    );
}

#[test]
fn stuck_backs_off_then_retries_slower_and_an_invalid_state_holds() {
    let mut c = cfg(ControllerMode::Traction, false);
    c.controller.traction_recovery = true;
    let stuck_s = c.controller.stuck_s;
    let mut ctl = Controller::new(&c);
    let t = (0.3, 12.0, 4.0);
    let mut out = WheelCmd::default();
    let n = (stuck_s / 0.01) as u64 + 2;
    for k in 0..n {
        out = tick(&mut ctl, k, 0.0, [0.0; WHEELS], 0.0, t);
    }
    assert_eq!(out.recovery, 1);
    assert_eq!(out.recovery_phase, 1, "backing off");
    assert!(out.setpoint_scale < 0.0);
    assert!(out.speed_error_mps < 0.0);
    // Backing 0.1 m at 0.05 m/s: after 2 s it retries at 0.6 of the speed.
    let mut v = 0.0;
    for k in n..n + 250 {
        out = tick(&mut ctl, k, v, [v / R; WHEELS], 0.0, t);
        v = 0.1 * out.setpoint_scale.min(0.0);
    }
    assert_eq!(out.recovery_phase, 2, "retrying");
    assert!(
        (out.setpoint_scale - 0.6).abs() < 1e-9,
        "{}",
        out.setpoint_scale
    );
    // The controller's rule stands: an initialising state holds.
    let mut held = state(n + 250, 0.0);
    held.status = EstimateStatus::Initialising;
    ctl.update(&held, None, n + 250, 0.01, &mut out);
    assert_eq!(out.status, CommandStatus::Hold);
    assert_eq!(out.torque_nm, [0.0; WHEELS]);
}

#[test]
fn a_rover_stuck_twice_at_one_point_retries_on_the_wheel_rate_loops() {
    let mut c = cfg(ControllerMode::Traction, false);
    c.controller.traction_recovery = true;
    c.controller.traction_rate_retry = true;
    let mut off = c.clone();
    off.controller.traction_rate_retry = false;
    let t = (0.3, 12.0, 4.0);
    let run = |c: &rover_config::LaunchConfig| {
        let mut ctl = Controller::new(c);
        let mut out = WheelCmd::default();
        let mut phases = Vec::new();
        let mut last = [0.0; WHEELS];
        let mut entry_step: f64 = 0.0;
        // Never moving, whatever it commands: stuck, back-off (the rover does not move back
        // either), retry, stuck again, and so on.
        for k in 0..3000 {
            out = tick(&mut ctl, k, 0.0, [0.0; WHEELS], 0.0, t);
            if phases.last() != Some(&out.recovery_phase) {
                if out.recovery_phase == 3 {
                    for (a, b) in out.torque_nm.iter().zip(last) {
                        entry_step = entry_step.max((a - b).abs());
                    }
                }
                phases.push(out.recovery_phase);
            }
            last = out.torque_nm;
        }
        (phases, out, entry_step)
    };
    let (phases, out, step) = run(&c);
    assert_eq!(phases[..4], [0, 1, 2, 1], "{phases:?}");
    assert!(
        phases.contains(&3),
        "the second retry runs on rates: {phases:?}"
    );
    assert!(out.recovery >= 2);
    // On rates every wheel stands below its rolling rate: each loop pushes up to the limit.
    if out.recovery_phase == 3 {
        assert!(
            out.torque_nm.iter().all(|m| *m > 0.0),
            "{:?}",
            out.torque_nm
        );
    }
    // The switch to the rate loops starts from the torques the wheels had: one tick of the
    // integral (ki · 0.1 m/s / R · 0.01 s ≈ 0.18 N·m), no proportional kick (kp · 1.3 rad/s).
    let ki_step = c.controller.kinematic_ki * 0.1 / R * 0.01;
    assert!(step <= ki_step + 1e-6, "step {step} against {ki_step}");
    let (phases, _, _) = run(&off);
    assert!(!phases.contains(&3), "{phases:?}");
}

#[test]
fn a_wheel_spinning_in_the_air_is_braked_to_its_rolling_rate() {
    let mut c = cfg(ControllerMode::Traction, false);
    let mut off = Controller::new(&c);
    c.controller.traction_spin_limit = true;
    let mut ctl = Controller::new(&c);
    let t = (0.3, 12.0, 4.0);
    let mut rates = [0.1 / R; WHEELS];
    rates[0] = 5.0 * 0.1 / R;
    let mut air = state(0, 0.1);
    air.contact_source[0] = ContactSource::Held;
    let (mut a, mut b) = (WheelCmd::default(), WheelCmd::default());
    for k in 0..50 {
        air.header.tick = k;
        for (ctl, out) in [(&mut ctl, &mut a), (&mut off, &mut b)] {
            ctl.observe_sensors(&sensors(k, rates, 0.0));
            ctl.update(&air, Some(&torques(k, t.0, t.1, t.2)), k, 0.01, out);
        }
    }
    // Torque mode's rule: no torque in the air. With the spin limit: a brake of at most the
    // cap floor (0.1 of the motor's limit), against the spin.
    assert_eq!(b.torque_nm[0], 0.0);
    let most = 0.1 * c.rover.torque_max_nm;
    assert!(
        a.torque_nm[0] < -0.5 * most && a.torque_nm[0] >= -most - 1e-12,
        "{}",
        a.torque_nm[0]
    );
    // The slip damping alone brakes it too: the spin limit's ablation keeps the air brake.
    c.controller.traction_spin_limit = false;
    c.controller.traction_slip_damping = true;
    let mut damped = Controller::new(&c);
    for k in 0..50 {
        air.header.tick = k;
        damped.observe_sensors(&sensors(k, rates, 0.0));
        damped.update(&air, Some(&torques(k, t.0, t.1, t.2)), k, 0.01, &mut a);
    }
    assert!(
        a.torque_nm[0] < -0.5 * most && a.torque_nm[0] >= -most - 1e-12,
        "{}",
        a.torque_nm[0]
    );
}

#[test]
fn slip_damping_takes_torque_from_a_wheel_turning_ahead_and_none_from_rolling_ones() {
    let mut c = cfg(ControllerMode::Traction, false);
    c.controller.traction_slip_damping = true;
    let kp = c.controller.traction_damping_kp;
    let mut damped = Controller::new(&c);
    let mut free = Controller::new(&cfg(ControllerMode::Traction, false));
    let v = 0.1;
    let t = (0.6, 12.0, 4.0);
    let mut rates = [v / R; WHEELS];
    // Every wheel rolling: the same command as without the part.
    for k in 0..100 {
        let a = tick(&mut damped, k, v, rates, 0.0, t);
        let b = tick(&mut free, k, v, rates, 0.0, t);
        assert_eq!(a.torque_nm, b.torque_nm, "tick {k}");
    }
    // One wheel 1 rad/s ahead of its rolling rate, one 0.5 rad/s behind: kp per rad/s each.
    rates[2] += 1.0;
    rates[4] -= 0.5;
    let a = tick(&mut damped, 100, v, rates, 0.0, t);
    let b = tick(&mut free, 100, v, rates, 0.0, t);
    let d: Vec<f64> = (0..WHEELS)
        .map(|w| a.correction_nm[w] - b.correction_nm[w])
        .collect();
    assert!((d[2] + kp).abs() < 1e-9, "{d:?}");
    assert!((d[4] - 0.5 * kp).abs() < 1e-9, "{d:?}");
    assert!(d[0].abs() < 1e-12 && d[5].abs() < 1e-12, "{d:?}");
}

#[test]
fn a_digging_rover_whose_odometry_reads_moving_is_found_stuck() {
    let mut c = cfg(ControllerMode::Traction, false);
    c.controller.traction_recovery = true;
    let n = (c.controller.stuck_s / 0.01) as u64 + 2;
    let t = (0.3, 12.0, 4.0);
    // The state's odometry reads 0.07 m/s where the rover stands: the front wheel is blocked,
    // the rear creeps and the bogie wheels slip at the state's speed (none spins by the
    // detector's threshold, so the rover does not count as digging).
    let v = 0.07;
    let mut rates = [v / R; WHEELS];
    rates[0] = 0.0;
    rates[5] = 0.01 / R;
    let mut ctl = Controller::new(&c);
    let mut out = WheelCmd::default();
    for k in 0..n {
        out = tick(&mut ctl, k, v, rates, 0.0, t);
    }
    assert_eq!(out.recovery, 1, "stuck by the slowest wheels");
    assert_eq!(out.recovery_phase, 1, "backing off");
    // The same odometry with every wheel rolling at it: moving.
    let mut ctl = Controller::new(&c);
    for k in 0..n {
        out = tick(&mut ctl, k, v, [v / R; WHEELS], 0.0, t);
    }
    assert_eq!(out.recovery, 0);
}

#[test]
fn the_velocity_integral_holds_while_the_set_point_ramps() {
    let mut c = cfg(ControllerMode::Traction, false);
    c.controller.traction_slip_damping = true;
    c.controller.accel_mps2 = 0.05;
    let ramp_ticks = (c.controller.speed_mps / 0.05 / 0.01) as u64;
    let mut ctl = Controller::new(&c);
    let t = (0.3, 12.0, 4.0);
    // The rover lags the ramp (it stands): the proportional term drives alone.
    for k in 0..ramp_ticks - 1 {
        let out = tick(&mut ctl, k, 0.0, [0.0; WHEELS], 0.0, t);
        assert!(out.speed_error_mps > 0.0, "tick {k}");
        assert_eq!(ctl.traction().velocity_pid().integral(), 0.0, "tick {k}");
    }
    for k in ramp_ticks..ramp_ticks + 10 {
        tick(&mut ctl, k, 0.0, [0.0; WHEELS], 0.0, t);
    }
    assert!(
        ctl.traction().velocity_pid().integral() > 0.0,
        "integrates once ramped"
    );
}

#[test]
fn the_heading_hold_steers_a_retry_on_the_rates_by_the_sides_rates() {
    let mut c = cfg(ControllerMode::Traction, false);
    c.controller.traction_recovery = true;
    c.controller.traction_rate_retry = true;
    c.controller.traction_heading_hold = true;
    let kp = c.controller.kinematic_kp;
    let mut ctl = Controller::new(&c);
    let t = (0.3, 12.0, 4.0);
    let mut on_rates = 0;
    // Never moving and turning: the heading error grows while the recovery reaches the rates.
    for k in 0..3000 {
        let out = tick(&mut ctl, k, 0.0, [0.0; WHEELS], 0.02, t);
        if out.recovery_phase != 3 {
            continue;
        }
        on_rates += 1;
        let h = out.heading_correction_nm;
        assert!(h != 0.0, "tick {k}");
        let sp = out.wheel_setpoint_rad_s;
        // Left (1, 2) slower and right (3, 4) faster by h/kp each, front and rear as rolling.
        for (l, r) in [(1, 3), (2, 4)] {
            assert!(
                (sp[r] - sp[l] - 2.0 * h / kp).abs() < 1e-9,
                "tick {k}: {sp:?}"
            );
        }
        assert!(
            (sp[0] - 0.5 * (sp[1] + sp[3])).abs() < 1e-9,
            "tick {k}: {sp:?}"
        );
    }
    assert!(
        on_rates > 100,
        "the retry ran on the rates for {on_rates} ticks"
    );
}
