//! The four control libraries in a loop around a toy plant: raw samples → sensor → estimator →
//! controller → motor driver → a rigid rover rolling on flat ground (no slip, rolling resistance
//! proportional to load). Checks the chain holds the desired speed in every controller mode and
//! stops safely when commands stop.

use rover_config::{ControllerMode, LaunchConfig};
use shm_types::{
    CommandStatus, DriverState, Header, HwMotors, HwSensors, SolveStatus, Solver, TACTILE_SENSORS,
    Torques, WHEELS,
};
use std::f64::consts::TAU;

use shm_types::GRAVITY as G;

struct Plant {
    v: f64,
    wheel_angle: f64,
    mass: f64,
    resistance_n: f64,
}

impl Plant {
    fn new(cfg: &LaunchConfig) -> Self {
        let mass = cfg.rover.total_mass();
        Self {
            v: 0.0,
            wheel_angle: 0.0,
            mass,
            resistance_n: cfg.terrain.rolling_resistance * mass * G,
        }
    }

    fn raw(&self, cfg: &LaunchConfig, tick: u64, accel_x: f64) -> HwSensors {
        let s = &cfg.sensors;
        let cpr = f64::from(s.encoder_cpr);
        let count = (self.wheel_angle / TAU * cpr).floor() as i64;
        let tactile_full = f64::from((1u32 << s.tactile_bits) - 1);
        let mut tactile = [[0u16; TACTILE_SENSORS]; WHEELS];
        for t in &mut tactile {
            t[0] = (0.3 * tactile_full) as u16;
        }
        HwSensors {
            header: Header {
                tick,
                stamp_ns: tick * 10_000_000,
                origin_ns: tick * 10_000_000,
                incarnation: 0,
            },
            encoder_counts: [count; WHEELS],
            bogie_counts: [0; 2],
            fork_counts: 0,
            amplifier_override: 0,
            accel_counts: [(accel_x / s.accel_lsb) as i32, 0, (G / s.accel_lsb) as i32],
            gyro_counts: [0; 3],
            tactile_counts: tactile,
        }
    }

    /// Steps by dt as the amplifiers drive the wheels: the torques of an armed driver, or the
    /// safe state (the brake stops the wheels within the motor limit and holds them; zero
    /// torque coasts); returns the acceleration.
    fn step(&mut self, hw: &HwMotors, torque_max: f64, radius: f64, dt: f64) -> f64 {
        let resist = self.resistance_n * (self.v / 1e-3).tanh();
        let a = match hw.state {
            DriverState::Armed => (hw.torque_nm.iter().sum::<f64>() / radius - resist) / self.mass,
            DriverState::SafeZeroTorque => -resist / self.mass,
            DriverState::SafeBrake => {
                let most = (WHEELS as f64 * torque_max / radius + self.resistance_n) / self.mass;
                -(self.v / dt).clamp(-most, most)
            }
        };
        self.v += a * dt;
        self.wheel_angle += self.v / radius * dt;
        a
    }
}

fn optimiser_sample(tick: u64, cfg: &LaunchConfig) -> Torques {
    let n = cfg.rover.total_mass() * G / WHEELS as f64;
    Torques {
        header: Header {
            tick,
            ..Header::default()
        },
        solver: Solver::Equal,
        status: SolveStatus::EqualTorques,
        torque_nm: [0.0; WHEELS],
        normal_n: [n; WHEELS],
        traction_n: [0.0; WHEELS],
        lateral_n: [0.0; 2],
        mu: 0.0,
        lower_bound: 0.0,
        solve_ns: 0,
        iterations: 0,
        reserved2: 0,
    }
}

/// Runs `ticks` ticks; commands stop after `stop_after` if given. Returns the speed trace and
/// the last driver output.
fn run(
    mode: ControllerMode,
    with_optimiser: bool,
    ticks: u64,
    stop_after: Option<u64>,
) -> (Vec<f64>, shm_types::HwMotors, Vec<CommandStatus>) {
    let mut cfg = LaunchConfig::default();
    cfg.controller.mode = mode;
    let dt = cfg.stack.control_dt();
    let radius = cfg.rover.wheel_radius();
    let mut plant = Plant::new(&cfg);
    let mut conv = sensor::SensorConverter::new(&cfg);
    let mut est = estimator::Estimator::new(&cfg);
    let mut ctl = controller::Controller::new(&cfg);
    let mut drv = motor_driver::MotorDriver::new(&cfg);
    let (mut s, mut st, mut cmd, mut hw) = (
        shm_types::Sensors::default(),
        shm_types::State::default(),
        shm_types::WheelCmd::default(),
        shm_types::HwMotors::default(),
    );
    let mut speeds = Vec::new();
    let mut statuses = Vec::new();
    let mut accel = 0.0;
    for tick in 0..ticks {
        let raw = plant.raw(&cfg, tick, accel);
        conv.convert(&raw, dt, &mut s);
        est.update(&s, &mut st);
        let live = stop_after.is_none_or(|k| tick <= k);
        if live {
            ctl.observe_sensors(&s);
            let t = optimiser_sample(tick, &cfg);
            ctl.update(&st, with_optimiser.then_some(&t), tick, dt, &mut cmd);
            statuses.push(cmd.status);
        }
        drv.update(Some(&cmd), tick, dt, &mut hw);
        accel = plant.step(&hw, cfg.rover.torque_max_nm, radius, dt);
        speeds.push(plant.v);
    }
    (speeds, hw, statuses)
}

fn steady_mean(speeds: &[f64]) -> f64 {
    let tail = &speeds[speeds.len() / 2..];
    tail.iter().sum::<f64>() / tail.len() as f64
}

#[test]
fn every_mode_holds_the_desired_speed() {
    for (mode, opt) in [
        (ControllerMode::Torque, true),
        (ControllerMode::Torque, false),
        (ControllerMode::Speed, false),
        (ControllerMode::SpeedSync, false),
        (ControllerMode::Traction, true),
    ] {
        let (speeds, hw, statuses) = run(mode, opt, 1000, None);
        // Without the optimiser the torque mode is degraded: it drives at its scale of Vd.
        let want = if opt || mode != ControllerMode::Torque {
            0.1
        } else {
            0.1 * LaunchConfig::default().controller.degraded_speed_scale
        };
        let mean = steady_mean(&speeds);
        assert!(
            (mean - want).abs() < 0.005,
            "{mode:?} opt={opt}: mean {mean} against {want}"
        );
        let tail = &speeds[speeds.len() / 2..];
        let worst = tail.iter().map(|v| (v - want).abs()).fold(0.0, f64::max);
        assert!(worst < 0.01, "{mode:?} opt={opt}: worst {worst}");
        assert_eq!(hw.state, DriverState::Armed);
        let expect = if opt || !matches!(mode, ControllerMode::Torque | ControllerMode::Traction) {
            CommandStatus::Normal
        } else {
            CommandStatus::Degraded
        };
        assert_eq!(*statuses.last().unwrap(), expect, "{mode:?}");
    }
}

#[test]
fn the_rover_stops_when_commands_stop() {
    let (speeds, hw, _) = run(ControllerMode::Torque, true, 1500, Some(800));
    assert_eq!(hw.state, DriverState::SafeBrake);
    assert!(speeds[799] > 0.09);
    // Braked to a stop within a few ticks of the deadline, and it stays stopped.
    let tail = &speeds[810..];
    let worst = tail.iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(worst < 1e-3, "{worst}");
    assert!(hw.missed_deadlines > 600);
}
