//! Synthetic samples of every topic, for tests and write-throughput measurements.
//!
//! Values follow a rover driving at about 0.1 m/s with sensor-like noise, so they serialise to
//! JSON of realistic length and compress like real traces; they are not physically consistent.
//! Each function is deterministic in `tick`.

use shm_types::{
    Actuation, CommandStatus, ContactSource, ControlMode, DriverState, EstimateStatus, Header,
    HwMotors, HwSensors, NotReady, RunEnd, SimTruth, SolveStatus, Solver, State, TACTILE_SENSORS,
    Torques, WHEELS, WheelCmd, sensor_valid,
};

/// Control period of the samples (s): 100 Hz.
pub const PERIOD_S: f64 = 0.01;

/// Deterministic noise in [-1, 1) from a tick and a field number (splitmix64).
fn noise(tick: u64, field: u64) -> f64 {
    let mut z = tick
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(field.wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

fn wheels(tick: u64, field: u64, f: impl Fn(usize, f64) -> f64) -> [f64; WHEELS] {
    std::array::from_fn(|i| f(i, noise(tick, field * 16 + i as u64)))
}

fn time(tick: u64) -> f64 {
    tick as f64 * PERIOD_S
}

/// The header of tick `tick`: stamps 10 ms apart, a fixed incarnation.
pub fn header(tick: u64) -> Header {
    let origin_ns = 1_000_000_000 + tick * 10_000_000;
    Header {
        tick,
        stamp_ns: origin_ns + 40_000 + (noise(tick, 0).abs() * 20_000.0) as u64,
        origin_ns,
        incarnation: (4242 << 32) | 1,
    }
}

/// Raw device readings.
pub fn hw_sensors(tick: u64) -> HwSensors {
    let t = time(tick);
    HwSensors {
        header: header(tick),
        encoder_counts: std::array::from_fn(|i| (t * 1300.0) as i64 + i as i64 * 7),
        bogie_counts: [2048 + (noise(tick, 1) * 30.0) as u32, 2040],
        fork_counts: 2050 + (noise(tick, 2).abs() * 40.0) as u32,
        amplifier_override: 0,
        accel_counts: [(noise(tick, 3) * 200.0) as i32, 12, 16_384],
        gyro_counts: [(noise(tick, 4) * 50.0) as i32, -3, 2],
        tactile_counts: std::array::from_fn(|w| {
            std::array::from_fn(|j| {
                if !(2..TACTILE_SENSORS - 1).contains(&j) {
                    (20_000.0 + 9_000.0 * noise(tick, 100 + (w * 16 + j) as u64)) as u16
                } else {
                    0
                }
            })
        }),
    }
}

/// Validated SI readings.
pub fn sensors(tick: u64) -> shm_types::Sensors {
    let t = time(tick);
    shm_types::Sensors {
        header: header(tick),
        wheel_angle_rad: wheels(tick, 1, |i, n| t * 1.333 + 0.001 * n + i as f64 * 1e-3),
        wheel_rate_rad_s: wheels(tick, 2, |_, n| 1.333 + 0.05 * n),
        bogie_rad: [0.01 * noise(tick, 3), -0.01 * noise(tick, 4)],
        fork_rad: 0.02 * noise(tick, 5),
        accel_mps2: [
            0.1 * noise(tick, 6),
            0.05 * noise(tick, 7),
            9.81 + 0.1 * noise(tick, 8),
        ],
        gyro_rad_s: [
            0.01 * noise(tick, 9),
            0.01 * noise(tick, 10),
            0.002 * noise(tick, 11),
        ],
        tactile: std::array::from_fn(|w| {
            std::array::from_fn(|j| {
                if !(2..TACTILE_SENSORS - 1).contains(&j) {
                    (0.3 + 0.14 * noise(tick, 200 + (w * 16 + j) as u64)) as f32
                } else {
                    0.0
                }
            })
        }),
        dt_s: PERIOD_S,
        valid: sensor_valid::ALL,
        missed_periods: 0,
        amplifier_override: 0,
        reserved: 0,
    }
}

/// State vector.
pub fn state(tick: u64) -> State {
    State {
        header: header(tick),
        contact_angle_rad: wheels(tick, 3, |_, n| 0.05 * n),
        contact_source: std::array::from_fn(|i| match (tick + i as u64) % 17 {
            0 => ContactSource::Held,
            _ if tick == 0 => ContactSource::Nominal,
            _ => ContactSource::Tactile,
        }),
        bogie_rad: [0.01 * noise(tick, 30), -0.01 * noise(tick, 31)],
        fork_rad: 0.02 * noise(tick, 32),
        roll_rad: 0.003 * noise(tick, 33),
        pitch_rad: 0.004 * noise(tick, 34),
        speed_mps: 0.1 + 0.004 * noise(tick, 35),
        valid: sensor_valid::ALL,
        rejected_wheels: u32::from(tick.is_multiple_of(23)),
        status: EstimateStatus::Valid,
        not_ready: NotReady::None,
        not_ready_value: 0.0,
        not_ready_s: 0.0,
        ready_warning: 0,
        reserved: 0,
    }
}

/// Optimiser output.
pub fn torques(tick: u64) -> Torques {
    Torques {
        header: header(tick),
        solver: Solver::Exact,
        status: SolveStatus::Optimal,
        torque_nm: wheels(tick, 4, |_, n| 0.08 + 0.01 * n),
        normal_n: wheels(tick, 5, |i, n| {
            [21.0, 14.0, 14.0, 14.0, 14.0, 18.0][i] + 0.5 * n
        }),
        traction_n: wheels(tick, 6, |_, n| 1.1 + 0.1 * n),
        lateral_n: [0.01 * noise(tick, 40), 0.01 * noise(tick, 41)],
        mu: 0.08 + 0.002 * noise(tick, 42),
        lower_bound: 0.08 + 0.002 * noise(tick, 42) - 1e-7,
        solve_ns: 35_000 + (noise(tick, 43).abs() * 10_000.0) as u64,
        iterations: 7,
        reserved2: 0,
    }
}

/// Controller command.
pub fn wheel_cmd(tick: u64) -> WheelCmd {
    let optimal = torques(tick).torque_nm;
    let correction = wheels(tick, 7, |_, n| 0.002 * n);
    WheelCmd {
        header: header(tick),
        mode: ControlMode::Torque,
        status: CommandStatus::Normal,
        torque_nm: std::array::from_fn(|i| optimal[i] + correction[i]),
        optimal_nm: optimal,
        correction_nm: correction,
        mc_nm: 0.012 * noise(tick, 50),
        speed_error_mps: 0.004 * noise(tick, 51),
        wheel_setpoint_rad_s: [1.3333333333333333; WHEELS],
        sync_flags: 0,
        spin_flags: 0,
        mu_hat: [0.0; WHEELS],
        setpoint_scale: 1.0,
        heading_correction_nm: 0.0,
        speed_estimate_mps: 0.0,
        recovery: 0,
        recovery_phase: 0,
    }
}

/// Motor driver output.
pub fn hw_motors(tick: u64) -> HwMotors {
    HwMotors {
        header: header(tick),
        state: DriverState::Armed,
        reserved: 0,
        torque_nm: wheel_cmd(tick).torque_nm,
        command_tick: tick,
        missed_deadlines: 0,
        safe_entries: 0,
    }
}

/// Simulator ground truth.
pub fn sim_truth(tick: u64) -> SimTruth {
    let t = time(tick);
    let x = 0.1 * t + 1e-4 * noise(tick, 60);
    let slip = wheels(tick, 8, |_, n| 1e-5 * n);
    SimTruth {
        header: header(tick),
        time_s: t,
        position_m: [x, 1e-4 * noise(tick, 61), 0.1 + 1e-4 * noise(tick, 62)],
        orientation: [1.0, 1e-3 * noise(tick, 63), 1e-3 * noise(tick, 64), 1e-4],
        rpy_rad: [
            2e-3 * noise(tick, 65),
            2e-3 * noise(tick, 66),
            2e-4 * noise(tick, 67),
        ],
        velocity_mps: [0.1 + 0.003 * noise(tick, 68), 1e-4, 1e-4 * noise(tick, 69)],
        angular_velocity_rad_s: [1e-3 * noise(tick, 70), 1e-3 * noise(tick, 71), 1e-5],
        speed_mps: 0.1 + 0.003 * noise(tick, 72),
        distance_m: x,
        progress_m: x,
        wheel_center_m: std::array::from_fn(|i| {
            [
                x + 0.3 - 0.12 * i as f64,
                0.15 * noise(tick, 80 + i as u64),
                0.075,
            ]
        }),
        wheel_angle_rad: wheels(tick, 9, |_, n| t * 1.333 + 1e-3 * n),
        wheel_disp_m: wheels(tick, 10, |_, n| 0.001 + 1e-5 * n),
        wheel_slip_m: slip,
        wheel_slip_total_m: wheels(tick, 11, |_, n| tick as f64 * 1e-5 * (1.0 + 0.1 * n)),
        contact_slip_total_m: wheels(tick, 11, |_, n| tick as f64 * 1e-5 * (1.0 + 0.1 * n)),
        normal_n: wheels(tick, 12, |i, n| {
            [21.0, 14.0, 14.0, 14.0, 14.0, 18.0][i] + 0.7 * n
        }),
        traction_n: wheels(tick, 13, |_, n| 1.1 + 0.2 * n),
        lateral_n: wheels(tick, 14, |_, n| 0.02 * n),
        contact_angle_rad: wheels(tick, 15, |_, n| 0.05 * n),
        bogie_rad: [0.01 * noise(tick, 90), -0.01 * noise(tick, 91)],
        fork_rad: 0.02 * noise(tick, 92),
        applied_torque_nm: hw_motors(tick).torque_nm,
        motor_energy_j: tick as f64 * 1.1e-3,
        contact_mask: 0b11_1111,
        end: RunEnd::Running,
        actuation: Actuation::Commanded,
        reserved: 0,
        missed_commands: 0,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn noise_is_in_range_and_deterministic() {
        for t in 0..1000 {
            let n = super::noise(t, 3);
            assert!((-1.0..1.0).contains(&n));
            assert_eq!(n, super::noise(t, 3));
        }
    }
}
