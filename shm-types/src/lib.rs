//! The shared contract: every sample exchanged between processes, the topic names and the wheel
//! order. Defined once, here, because iceoryx2 ties a service to its payload's type name: a type
//! defined twice (or changed without bumping its version) fails to connect instead of reading
//! garbage.
//!
//! Every payload is `#[repr(C)]`, heap-free and [`ZeroCopySend`], named `rover.<Topic>.v<N>`, and
//! starts with the same [`Header`]. Units are SI (m, s, N, N·m, rad). Arrays of six are in
//! [`Wheel`] order: front, left-front, left-rear, right-front, right-rear, rear. A payload's
//! `Default` is "nothing yet": zero readings with no valid bit, an estimate still initialising
//! with nominal contact angles, a command that holds, a driver in its safe state.

use iceoryx2::prelude::ZeroCopySend;
use schemars::JsonSchema;
use serde::Serialize;

mod num;
mod process;
mod topics;
mod wheel;

pub use num::{GRAVITY, finite_or, wrap_pi};
pub use process::Process;
pub use topics::*;
pub use wheel::*;

/// Number of tactile sensors around each wheel rim.
pub const TACTILE_SENSORS: usize = 16;

/// Common header of every sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.Header.v1")]
pub struct Header {
    /// Control tick this sample belongs to.
    pub tick: u64,
    /// Monotonic time (ns) at which this sample was produced.
    pub stamp_ns: u64,
    /// Monotonic time (ns) of the sensor sample that started this tick (end-to-end latency).
    pub origin_ns: u64,
    /// Producer incarnation: process id in the high 32 bits, restart count in the low 32.
    pub incarnation: u64,
}

/// Raw device readings from the rover hardware (or the simulator playing it): `rover/hw/sensors`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.HwSensors.v2")]
pub struct HwSensors {
    /// Common header.
    pub header: Header,
    /// Wheel encoder counts (cumulative, [`Wheel`] order, forward positive).
    pub encoder_counts: [i64; WHEELS],
    /// Absolute angle sensors of the left and right bogie (counts of one turn).
    pub bogie_counts: [u32; 2],
    /// Absolute angle sensor of the fork (counts of one turn).
    pub fork_counts: u32,
    /// 1 when the amplifiers' own watchdog held the wheels over the period before this sample
    /// (no motor command in time), 0 when the commands drove them: what a drive's status word
    /// reports, so that the controller does not integrate against a brake it did not command.
    pub amplifier_override: u32,
    /// Accelerometer (counts, body frame x forward, y left, z up; specific force).
    pub accel_counts: [i32; 3],
    /// Gyro (counts, body frame).
    pub gyro_counts: [i32; 3],
    /// Tactile sensors per wheel (counts); sensor j sits at angle 2πj/16 around the rim,
    /// measured from straight down in the wheel carrier frame, positive towards the front.
    pub tactile_counts: [[u16; TACTILE_SENSORS]; WHEELS],
}

/// Sensor readings in SI units, validated: `rover/sensors`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.Sensors.v2")]
pub struct Sensors {
    /// Common header.
    pub header: Header,
    /// Wheel angles (rad, cumulative).
    pub wheel_angle_rad: [f64; WHEELS],
    /// Wheel angular rates over the last tick (rad/s).
    pub wheel_rate_rad_s: [f64; WHEELS],
    /// Left and right bogie angles (rad, front wheel up positive).
    pub bogie_rad: [f64; 2],
    /// Fork angle (rad, front wheel up positive).
    pub fork_rad: f64,
    /// Specific force (m/s², body frame).
    pub accel_mps2: [f64; 3],
    /// Angular rate (rad/s, body frame).
    pub gyro_rad_s: [f64; 3],
    /// Tactile readings as a fraction of full scale (0..1).
    pub tactile: [[f32; TACTILE_SENSORS]; WHEELS],
    /// Time since the previous sample (s).
    pub dt_s: f64,
    /// Validity bits, see [`sensor_valid`]; a set bit means the channel is good.
    pub valid: u32,
    /// Periods the metronome skipped because it woke late (real-time mode, cumulative).
    pub missed_periods: u32,
    /// The hardware sample's [`HwSensors::amplifier_override`].
    pub amplifier_override: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

/// Validity bits of [`Sensors::valid`] and [`State::valid`].
pub mod sensor_valid {
    /// Bit of wheel i's encoder (bits 0..6).
    pub const fn encoder(i: usize) -> u32 {
        1 << i
    }
    /// Bit of wheel i's tactile array (bits 6..12).
    pub const fn tactile(i: usize) -> u32 {
        1 << (6 + i)
    }
    /// Bogie angle sensors.
    pub const BOGIE: u32 = 1 << 12;
    /// Fork angle sensor.
    pub const FORK: u32 = 1 << 13;
    /// Accelerometer.
    pub const ACCEL: u32 = 1 << 14;
    /// Gyro.
    pub const GYRO: u32 = 1 << 15;
    /// Every channel good.
    pub const ALL: u32 = (1 << 16) - 1;
}

/// Where a contact angle came from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.ContactSource.v1")]
pub enum ContactSource {
    /// Weighted circular mean of this tick's tactile readings.
    Tactile = 0,
    /// The wheel touched nothing this tick: the previous angle is held.
    Held = 1,
    /// No reading yet: the nominal angle (0) is used.
    #[default]
    Nominal = 2,
}

/// Whether a [`State`] may be acted on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.EstimateStatus.v1")]
pub enum EstimateStatus {
    /// The filters have not converged since the estimator (or its input) started or resumed:
    /// nothing may drive on this state.
    #[default]
    Initialising = 0,
    /// Converged: gravity, attitude and speed agree with the sensors.
    Valid = 1,
}

/// Why an estimate is not valid yet: the first readiness criterion its window fails. The value
/// beside it in [`State`] is in the criterion's unit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.NotReady.v1")]
pub enum NotReady {
    /// Ready: the estimate is valid.
    #[default]
    None = 0,
    /// The window is still filling (value: samples in it).
    Filling = 1,
    /// No valid accelerometer or gyro sample (the window starts again).
    NoImu = 2,
    /// The wheels agree on no speed (the window starts again).
    NoOdometry = 3,
    /// The mean specific force is not gravity-sized (value: |‖f̄‖ − g| / g).
    Gravity = 4,
    /// The body rotates (value: mean body rate, rad/s).
    Rotation = 5,
    /// The specific force spreads beyond the accelerometer's noise (value: RMS spread, m/s²).
    Spread = 6,
    /// The wheels' speed spreads (value: max − min, m/s).
    SpeedSpread = 7,
    /// The wheels' speed trends: the rover speeds up or brakes (value: |trend|, m/s²).
    Acceleration = 8,
}

impl NotReady {
    /// Every criterion, in the order the gate checks them after the window's fill.
    pub const ALL: [NotReady; 9] = [
        Self::None,
        Self::Filling,
        Self::NoImu,
        Self::NoOdometry,
        Self::Gravity,
        Self::Rotation,
        Self::Spread,
        Self::SpeedSpread,
        Self::Acceleration,
    ];

    /// The criterion as a person reads it, with the unit of its value.
    pub fn describe(self) -> (&'static str, &'static str) {
        match self {
            Self::None => ("ready", ""),
            Self::Filling => ("window filling", "samples"),
            Self::NoImu => ("no valid IMU sample", ""),
            Self::NoOdometry => ("wheels agree on no speed", ""),
            Self::Gravity => ("specific force not gravity-sized", "of g"),
            Self::Rotation => ("body rotating", "rad/s"),
            Self::Spread => (
                "specific force spread beyond the accelerometer noise",
                "m/s²",
            ),
            Self::SpeedSpread => ("wheel speeds spread", "m/s"),
            Self::Acceleration => ("speed trending (accelerating or braking)", "m/s²"),
        }
    }
}

/// The rover state vector s of the paper plus the speed estimate: `rover/state`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.State.v3")]
pub struct State {
    /// Common header.
    pub header: Header,
    /// Wheel–ground contact angles (rad, relative to the body, from straight down, positive
    /// towards the front).
    pub contact_angle_rad: [f64; WHEELS],
    /// Source of each contact angle.
    pub contact_source: [ContactSource; WHEELS],
    /// Left and right bogie angles (rad).
    pub bogie_rad: [f64; 2],
    /// Fork angle (rad).
    pub fork_rad: f64,
    /// Roll (rad, left side up positive).
    pub roll_rad: f64,
    /// Pitch (rad, nose up positive).
    pub pitch_rad: f64,
    /// Estimated rover speed Vr along the body x axis (m/s).
    pub speed_mps: f64,
    /// Validity bits ([`sensor_valid`] bits of the inputs that were good).
    pub valid: u32,
    /// Number of wheels whose odometry was rejected as slipping this tick.
    pub rejected_wheels: u32,
    /// Whether the estimate has converged ([`EstimateStatus::Initialising`] until it has).
    pub status: EstimateStatus,
    /// Why it has not, yet ([`NotReady::None`] when valid).
    pub not_ready: NotReady,
    /// The failing criterion's value, in its unit ([`NotReady`]; 0 when valid).
    pub not_ready_value: f64,
    /// How long the estimate has not been valid (s; 0 while it is).
    pub not_ready_s: f64,
    /// 1 once the estimate has not been valid for longer than `estimator.ready_warn_s`.
    pub ready_warning: u32,
    /// Padding, always 0.
    pub reserved: u32,
}

impl State {
    /// Why the estimate is not valid, for people: `tick T: state not valid for S s: criterion
    /// (value unit)`; the same words in the estimator's log, the trace's log and the live view.
    pub fn not_ready_text(&self) -> String {
        let (what, unit) = self.not_ready.describe();
        format!(
            "tick {}: state not valid for {:.2} s: {what} ({:.4} {unit})",
            self.header.tick, self.not_ready_s, self.not_ready_value
        )
    }
}

/// Which method produced the torques.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.Solver.v1")]
pub enum Solver {
    /// Equal torques on every wheel.
    #[default]
    Equal = 0,
    /// The paper's heuristic chain.
    Paper = 1,
    /// Exact quasi-convex optimum (linear programmes).
    Exact = 2,
    /// Exact with second-order cones for the lateral forces.
    Exact3d = 3,
}

/// Outcome of an optimisation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.SolveStatus.v1")]
pub enum SolveStatus {
    /// Equal torques, satisfying the constraints (no optimisation performed).
    #[default]
    EqualTorques = 0,
    /// Optimal within tolerance.
    Optimal = 1,
    /// A feasible but not certified-optimal answer (iteration limit).
    Feasible = 2,
    /// No torques satisfy saturation and N ≥ N_min: the least-bad answer is published.
    Infeasible = 3,
    /// The model is singular for this state: equal torques are published.
    Degenerate = 4,
    /// The input state was invalid: equal torques are published.
    BadInput = 5,
}

/// Optimal wheel torques and the forces they imply: `rover/torques`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.Torques.v1")]
pub struct Torques {
    /// Common header.
    pub header: Header,
    /// Solver that ran.
    pub solver: Solver,
    /// Its outcome.
    pub status: SolveStatus,
    /// Quasi-static torques Mo (N·m, forward positive).
    pub torque_nm: [f64; WHEELS],
    /// Predicted normal forces (N).
    pub normal_n: [f64; WHEELS],
    /// Predicted traction forces (N).
    pub traction_n: [f64; WHEELS],
    /// Predicted lateral forces on the front and rear wheels (N).
    pub lateral_n: [f64; 2],
    /// Achieved max |T|/N (the friction coefficient these torques need).
    pub mu: f64,
    /// Certified lower bound on the optimum (equal to `mu` when not certified: see status).
    pub lower_bound: f64,
    /// Wall-clock solve time (ns).
    pub solve_ns: u64,
    /// Solver iterations (LPs, or fixed-point/gradient steps).
    pub iterations: u32,
    /// Padding, always 0.
    pub reserved2: u32,
}

/// Controller that produced a wheel command.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.ControlMode.v3")]
pub enum ControlMode {
    /// Optimal torques plus normal-force-distributed velocity correction (the paper).
    #[default]
    Torque = 0,
    /// Per-wheel speed PID.
    Speed = 1,
    /// Per-wheel speed PID with velocity synchronisation.
    SpeedSync = 2,
    /// Torque control with equal quasi-static torques.
    TorqueEqual = 3,
    /// Per-wheel speed PID to the rolling kinematics' rates.
    SpeedKinematic = 4,
    /// As `SpeedKinematic`, torques capped at µ̂·N̂·R.
    SpeedKinematicLimited = 5,
    /// Torque control with spin limiting, online µ̂, slow-down, heading hold and recovery.
    Traction = 6,
}

/// Health of a wheel command.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.CommandStatus.v2")]
pub enum CommandStatus {
    /// No valid, fresh input to drive on: the motor driver holds the rover in its safe state.
    #[default]
    Hold = 0,
    /// All inputs fresh.
    Normal = 1,
    /// The optimiser's output was stale or unusable: the last usable torques were used, their
    /// mean following the gravity share of the current attitude.
    Degraded = 2,
}

/// Wheel torque command of the controller: `rover/wheel_cmd`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.WheelCmd.v4")]
pub struct WheelCmd {
    /// Common header.
    pub header: Header,
    /// Controller that produced it.
    pub mode: ControlMode,
    /// Its health.
    pub status: CommandStatus,
    /// Commanded torque per wheel (N·m), saturated.
    pub torque_nm: [f64; WHEELS],
    /// Quasi-static part Mo (torque mode).
    pub optimal_nm: [f64; WHEELS],
    /// Correction part Mw (torque mode; traction mode: with the heading correction, and a wheel
    /// in the air its brake to the rolling rate) or PID output (speed modes).
    pub correction_nm: [f64; WHEELS],
    /// Velocity PID output Mc (torque and traction modes).
    pub mc_nm: f64,
    /// Speed error (m/s): the set-point (Vd, ramped when driving starts or resumes) minus Vr, or
    /// in the speed modes minus the wheels' mean speed.
    pub speed_error_mps: f64,
    /// Per-wheel speed set-points (rad/s, speed modes; nominal in torque mode; in traction mode
    /// each wheel's rolling rate at the scaled set-point).
    pub wheel_setpoint_rad_s: [f64; WHEELS],
    /// Bit i set: wheel i flagged as deviating by the synchronisation layer.
    pub sync_flags: u32,
    /// Traction mode: bit i set, wheel i spins; bit 8 + i, it stalls; bit 16 + i, its spin cap
    /// reduced its torque.
    pub spin_flags: u32,
    /// Friction estimate µ̂ per wheel (traction mode; 0 in the other modes).
    pub mu_hat: [f64; WHEELS],
    /// Factor on the speed set-point from the slow-down and recovery (traction mode; 1
    /// otherwise).
    pub setpoint_scale: f64,
    /// Torque added to the right wheels and taken from the left ones to hold the heading (N·m,
    /// traction mode).
    pub heading_correction_nm: f64,
    /// The speed the velocity loop ran on (m/s): the state's, or traction's slip-aware estimate.
    pub speed_estimate_mps: f64,
    /// Recoveries started since the controller started (traction mode).
    pub recovery: u32,
    /// Recovery phase: 0 driving, 1 backing off, 2 retrying at a lower set-point, 3 retrying on
    /// the wheel-rate loops.
    pub recovery_phase: u32,
}

/// State of the motor driver's safety latch.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.DriverState.v2")]
pub enum DriverState {
    /// Safe state: the amplifiers brake and hold the wheels (the state a driver starts in with
    /// `motor_driver.safe_state = "brake"`).
    #[default]
    SafeBrake = 0,
    /// Safe state: zero torque.
    SafeZeroTorque = 1,
    /// Following commands.
    Armed = 2,
}

impl DriverState {
    /// Whether this is one of the safe states.
    pub fn is_safe(self) -> bool {
        self != Self::Armed
    }
}

/// Torques sent to the motor amplifiers: `rover/hw/motors`. Its default is a driver in its
/// safe state that has followed no command.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.HwMotors.v2")]
pub struct HwMotors {
    /// Common header.
    pub header: Header,
    /// Driver state.
    pub state: DriverState,
    /// Padding, always 0.
    pub reserved: u32,
    /// Torque per wheel (N·m) after limits; 0 in a safe state (the amplifier brakes by itself).
    pub torque_nm: [f64; WHEELS],
    /// Tick of the command these torques follow (u64::MAX when none).
    pub command_tick: u64,
    /// Ticks without a fresh command while armed or re-arming (cumulative, this incarnation).
    pub missed_deadlines: u64,
    /// Entries into the safe state after being armed (cumulative, this incarnation).
    pub safe_entries: u64,
}

impl Default for HwMotors {
    fn default() -> Self {
        Self {
            header: Header::default(),
            state: DriverState::default(),
            reserved: 0,
            torque_nm: [0.0; WHEELS],
            command_tick: u64::MAX,
            missed_deadlines: 0,
            safe_entries: 0,
        }
    }
}

/// Where a simulated run stands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.RunEnd.v1")]
pub enum RunEnd {
    /// Still going.
    #[default]
    Running = 0,
    /// `stack.distance_m` of progress along the start heading reached (or `stack.duration_s`,
    /// when no distance is set), on the terrain.
    Finished = 1,
    /// `stack.duration_s` ran out before `stack.distance_m` was reached.
    TimeLimit = 2,
    /// The rover left the terrain's extent or dropped below its surface.
    FellOff = 3,
}

/// What drove the wheels over the period before a [`SimTruth`] sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.Actuation.v1")]
pub enum Actuation {
    /// Braked while the rover settled before tick 0 (or the period before the first command
    /// when commands act one period late).
    #[default]
    Settling = 0,
    /// The motor driver's torques.
    Commanded = 1,
    /// The motor driver's safe state (the amplifiers brake, or apply zero torque).
    DriverSafe = 2,
    /// No motor command in time: the amplifiers' own watchdog applied the safe state.
    Watchdog = 3,
}

/// Ground truth from the simulator: `sim/truth`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.SimTruth.v4")]
pub struct SimTruth {
    /// Common header.
    pub header: Header,
    /// Simulated time since tick 0 (s).
    pub time_s: f64,
    /// Body reference point (world, m).
    pub position_m: [f64; 3],
    /// Body orientation quaternion (w, x, y, z), world from body.
    pub orientation: [f64; 4],
    /// Roll, pitch (nose up positive), yaw (rad).
    pub rpy_rad: [f64; 3],
    /// Body linear velocity (world, m/s).
    pub velocity_mps: [f64; 3],
    /// Body angular velocity (world, rad/s).
    pub angular_velocity_rad_s: [f64; 3],
    /// Forward speed along the body x axis (m/s).
    pub speed_mps: f64,
    /// Path length travelled by the body reference point since tick 0 (m).
    pub distance_m: f64,
    /// How far the body reference point has advanced since tick 0 along the start heading,
    /// horizontally (m): what `stack.distance_m` asks for. Rolling back lowers it.
    pub progress_m: f64,
    /// Wheel centres (world, m).
    pub wheel_center_m: [[f64; 3]; WHEELS],
    /// Wheel angle about its axle relative to its carrier (rad, cumulative).
    pub wheel_angle_rad: [f64; WHEELS],
    /// True wheel displacement over the last tick, Δw of equation (8) (m).
    pub wheel_disp_m: [f64; WHEELS],
    /// Slip over the last tick, s = Δw − Δθ·R of equation (8) (m), Δθ the wheel's rotation
    /// relative to the ground (carrier-relative rotation plus the carrier's rotation).
    pub wheel_slip_m: [f64; WHEELS],
    /// Σ|s| per wheel since tick 0 (m); the sum over wheels is S of equation (9).
    pub wheel_slip_total_m: [f64; WHEELS],
    /// Σ|s| per wheel since tick 0 over the ticks in which the wheel touched the ground (m):
    /// S without the spin of wheels in the air.
    pub contact_slip_total_m: [f64; WHEELS],
    /// Contact normal force per wheel (N).
    pub normal_n: [f64; WHEELS],
    /// Contact traction force per wheel, along the wheel's rolling direction (N).
    pub traction_n: [f64; WHEELS],
    /// Contact lateral force per wheel, along its axle (N).
    pub lateral_n: [f64; WHEELS],
    /// True contact angle per wheel from the contact geometry (rad, relative to the body).
    pub contact_angle_rad: [f64; WHEELS],
    /// Left and right bogie angles (rad).
    pub bogie_rad: [f64; 2],
    /// Fork angle (rad).
    pub fork_rad: f64,
    /// Torque actually applied by each motor this tick (N·m).
    pub applied_torque_nm: [f64; WHEELS],
    /// Mechanical energy delivered by the motors since tick 0 (J, Σ max(0, M·ω)·dt).
    pub motor_energy_j: f64,
    /// Bit i set: wheel i touched the ground this tick.
    pub contact_mask: u32,
    /// Where the run stands: anything but [`RunEnd::Running`] ends it.
    pub end: RunEnd,
    /// What drove the wheels over the period before this sample.
    pub actuation: Actuation,
    /// Padding, always 0.
    pub reserved: u32,
    /// Ticks at which no motor command arrived in time (cumulative).
    pub missed_commands: u64,
}

/// The recorder's progress: `recorder/progress`, published when it starts and after each pass
/// over its inputs.
/// In lockstep the simulator waits while the recorder lags far behind, so that no sample is
/// overwritten in the recorder's buffers before it is written, and no sample a killed recorder
/// had not flushed has left the publishers' history before its successor connects.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.RecorderProgress.v1")]
pub struct RecorderProgress {
    /// Common header; `tick` is the tick through which this incarnation's samples are in its
    /// file (flushed to the operating system; meaningless while `written` is 0).
    pub header: Header,
    /// Samples this incarnation has written: 0 from a recorder that has just started, which
    /// has nothing to catch up on.
    pub written: u64,
}

/// The stack's freshness rule: a sample of tick `sample` is fresh at tick `now` when it is not
/// from the future and less than `max_age` ticks old (`max_age` 1: only the current tick's; 0
/// counts as 1). The motor driver's command deadline and the controller's inputs both use it.
pub fn is_fresh(sample: u64, now: u64, max_age: u64) -> bool {
    sample <= now && now - sample < max_age.max(1)
}

/// Payloads that start with a [`Header`].
pub trait HasHeader {
    /// The sample's header.
    fn header(&self) -> &Header;
}

macro_rules! has_header {
    ($($t:ty),*) => {$(
        impl HasHeader for $t {
            fn header(&self) -> &Header {
                &self.header
            }
        }
    )*};
}
has_header!(
    HwSensors,
    Sensors,
    State,
    Torques,
    WheelCmd,
    HwMotors,
    SimTruth,
    RecorderProgress
);

/// Severity of a [`LogEntry`], with the numbers of Foxglove's `foxglove.Log` levels.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Serialize, JsonSchema)]
#[repr(C)]
#[type_name("rover.LogLevel.v1")]
pub enum LogLevel {
    /// Routine progress (a process started).
    #[default]
    Info = 2,
    /// Something went wrong and was handled (an exit followed by a restart).
    Warning = 3,
    /// Something went wrong that ends or degrades the run (a process gone for good).
    Error = 4,
}

/// Longest text of a [`LogEntry`] (bytes of UTF-8); longer texts are cut at a character boundary.
pub const LOG_TEXT_BYTES: usize = 240;

/// One line of the run's log from the launcher: `rover/log` (process starts, exits, restarts,
/// hangs, the run's outcome). The recorder writes each as a `foxglove.Log` message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("rover.LogEntry.v1")]
pub struct LogEntry {
    /// Common header; `tick` is the newest simulator tick the launcher had seen.
    pub header: Header,
    /// Severity.
    pub level: LogLevel,
    /// Bytes of `text` in use.
    pub text_len: u32,
    /// What the entry is about: a process name ([`Process::name`]), or `run`.
    pub subject: [u8; 16],
    /// The message, UTF-8, `text_len` bytes.
    pub text: [u8; LOG_TEXT_BYTES],
}

impl LogEntry {
    /// An entry about `subject` (cut to 16 bytes) saying `text` (cut to [`LOG_TEXT_BYTES`]).
    pub fn new(header: Header, level: LogLevel, subject: &str, text: &str) -> Self {
        let mut e = Self {
            header,
            level,
            text_len: 0,
            subject: [0; 16],
            text: [0; LOG_TEXT_BYTES],
        };
        let s = utf8_prefix(subject, 16);
        e.subject[..s.len()].copy_from_slice(s.as_bytes());
        let t = utf8_prefix(text, LOG_TEXT_BYTES);
        e.text[..t.len()].copy_from_slice(t.as_bytes());
        e.text_len = t.len() as u32;
        e
    }

    /// The subject, as written.
    pub fn subject(&self) -> &str {
        let n = self.subject.iter().position(|&b| b == 0).unwrap_or(16);
        std::str::from_utf8(&self.subject[..n]).unwrap_or("?")
    }

    /// The message, as written (empty if the bytes are not UTF-8).
    pub fn text(&self) -> &str {
        let n = (self.text_len as usize).min(LOG_TEXT_BYTES);
        std::str::from_utf8(&self.text[..n]).unwrap_or("")
    }
}

/// The longest prefix of `s` of at most `max` bytes that ends on a character boundary.
fn utf8_prefix(s: &str, max: usize) -> &str {
    let mut n = s.len().min(max);
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    &s[..n]
}

#[cfg(test)]
mod log_tests {
    use super::*;

    #[test]
    fn log_entries_keep_their_text_and_cut_long_ones_on_a_character_boundary() {
        let e = LogEntry::new(
            Header::default(),
            LogLevel::Warning,
            "motor-driver",
            "exited",
        );
        assert_eq!((e.subject(), e.text()), ("motor-driver", "exited"));
        let long = "é".repeat(200);
        let e = LogEntry::new(
            Header::default(),
            LogLevel::Info,
            "a-very-long-subject-name",
            &long,
        );
        assert_eq!(e.text().len(), LOG_TEXT_BYTES);
        assert_eq!(e.subject(), "a-very-long-subj");
        assert!(e.text().chars().all(|c| c == 'é'));
    }
}
