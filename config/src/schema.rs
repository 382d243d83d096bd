//! Typed launch description. Every field has a default (see `launch.toml` for the documented
//! file), unknown keys are errors, and [`LaunchConfig::validate`] checks ranges.

use serde::{Deserialize, Serialize};
pub use shm_types::Process;

/// The whole launch description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct LaunchConfig {
    /// Rates, time mode, service prefix, seed, run length.
    pub stack: Stack,
    /// Which processes run and how they are supervised.
    #[serde(rename = "process")]
    pub processes: Vec<ProcessEntry>,
    /// Geometry, masses and motor limits of the rover.
    pub rover: Rover,
    /// The ground the simulator builds.
    pub terrain: Terrain,
    /// Velocity loop and torque distribution.
    pub controller: Controller,
    /// Torque optimiser settings.
    pub optimiser: Optimiser,
    /// Quasi-static model switches.
    pub model: Model,
    /// State estimator settings.
    pub estimator: Estimator,
    /// Motor driver limits and safe state.
    pub motor_driver: MotorDriver,
    /// Raw sensor models (resolution and noise) used by the simulator and the sensor process.
    pub sensors: Sensors,
    /// Physics engine settings.
    pub sim: Sim,
    /// Trace output.
    pub recorder: Recorder,
    /// The live view for Foxglove.
    pub viewer: Viewer,
}

/// How time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TimeMode {
    /// The simulator is the clock: publish tick k, wait for its motor command, step. Deterministic.
    #[default]
    Lockstep,
    /// The sensor process is the metronome at the control rate; the simulator follows the wall clock.
    Realtime,
}

impl TimeMode {
    /// Its name in `stack.mode`, as a person reads it in a table or a log.
    pub fn name(self) -> &'static str {
        match self {
            TimeMode::Lockstep => "lockstep",
            TimeMode::Realtime => "realtime",
        }
    }
}

/// Longest `stack.prefix` (characters). iceoryx2 0.10 builds every file of a run as one path of
/// at most 255 bytes (`iceoryx2_pal_configuration::PATH_LENGTH`; it panics past that): the
/// longest, a publisher–subscriber connection, is `/tmp/iceoryx2/` + `iox2_<prefix>.` + a 40-byte
/// type hash + `_<sender id>_<receiver id>` (two decimal u128 port ids, up to 39 digits each) +
/// `.connection`, 151 bytes besides the prefix, so a prefix of up to 104 characters always fits.
/// The service names `<prefix>/rover/hw/sensors` (at most 255 bytes) and the node's files
/// (`/tmp/iceoryx2/nodes/<node id>/iox2_<prefix>.<hash>.service_tag`, 118 bytes besides the prefix)
/// allow more. 64 leaves room to spare.
pub const MAX_PREFIX_LEN: usize = 64;

/// `[stack]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Stack {
    /// `lockstep` or `realtime`.
    pub mode: TimeMode,
    /// Control rate in Hz (one tick of the whole chain), 1 to 1000.
    pub control_hz: f64,
    /// Physics rate in Hz, 10 to 20 000; a whole multiple of `control_hz`.
    pub physics_hz: f64,
    /// Prefix of every shared-memory service name of this run: 1 to [`MAX_PREFIX_LEN`] (64)
    /// ASCII letters, digits, `-` or `_`.
    pub prefix: String,
    /// Seed of every random generator of the run (noise), any 64-bit value (above
    /// 9223372036854775807, TOML's largest integer, as a string); terrain has its own seed.
    #[serde(with = "crate::seed")]
    pub seed: u64,
    /// The run ends when the rover has advanced this far along its start heading, horizontally
    /// (metres, 0 to 10 000; 0 = no distance limit): rolling back and forth does not count.
    pub distance_m: f64,
    /// The run ends after this much simulated time (seconds, 0 to 10^6; 0 = no time limit).
    pub duration_s: f64,
    /// Lockstep: how long (wall ms, 1 to 60 000) a process waits for an input of the current
    /// tick before it falls back; the motor driver waits twice, the simulator four times this long.
    pub lockstep_timeout_ms: f64,
    /// Wall-clock seconds (0.1 to 600) the launcher waits for all processes to connect before
    /// giving up.
    pub startup_timeout_s: f64,
    /// Lockstep: the motor command of tick k acts over period k + `command_delay_ticks` (0 or 1).
    /// With 1 the simulator steps period k while the stack computes tick k's command, so both
    /// run at once, at the price of one control period of actuation latency.
    pub command_delay_ticks: u32,
    /// Lockstep: how long (wall µs, 0 to 10 000) the simulator checks for the tick's motor
    /// command before it sleeps on its arrival (0 = sleep at once). Waking a sleeping core of a
    /// VM costs ~20 µs per tick; the spin is skipped when the simulator may run on one CPU only.
    pub lockstep_spin_us: f64,
}

impl Default for Stack {
    fn default() -> Self {
        Self {
            mode: TimeMode::Lockstep,
            control_hz: 100.0,
            physics_hz: 100.0,
            prefix: "rover".into(),
            seed: 1,
            distance_m: 1.0,
            duration_s: 60.0,
            lockstep_timeout_ms: 100.0,
            startup_timeout_s: 20.0,
            command_delay_ticks: 0,
            lockstep_spin_us: 200.0,
        }
    }
}

impl Stack {
    /// Control period in seconds.
    pub fn control_dt(&self) -> f64 {
        1.0 / self.control_hz
    }
    /// Physics substeps per control tick.
    pub fn substeps(&self) -> usize {
        (self.physics_hz / self.control_hz).round() as usize
    }
}

/// Restart policy of a supervised process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Never restart: once it exits, the run ends (`aborted`) if the process is `required`,
    /// and goes on without it otherwise.
    Never,
    /// Restart when it exits non-zero or by a signal.
    #[default]
    OnFailure,
    /// Restart whenever it exits before the run ends.
    Always,
}

/// `[[process]]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessEntry {
    /// Which process.
    pub name: Process,
    /// Whether the launcher starts it.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// What the launcher does when it exits early.
    #[serde(default)]
    pub restart: RestartPolicy,
    /// Restarts allowed before the launcher gives up on this process (0 to 1000).
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    /// CPU cores the process may run on (empty: any; each 0 to 1023, and one this machine lets
    /// the launcher use), e.g. to keep the simulator's caches to itself on a machine with cores
    /// to spare.
    #[serde(default)]
    pub cpus: Vec<u32>,
    /// A process alive but without progress (stopped, deadlocked, spinning) for this long is
    /// killed and restarted by its policy, as a crash is (ms, 200 to 600 000).
    #[serde(default = "default_hang_timeout_ms")]
    pub hang_timeout_ms: f64,
    /// Whether the run needs it: once a required process is gone for good (out of restarts, or
    /// exited with `restart = "never"`), the run ends `aborted`; without it the run goes on.
    #[serde(default = "yes")]
    pub required: bool,
}

fn yes() -> bool {
    true
}
fn default_max_restarts() -> u32 {
    5
}
/// Default of [`ProcessEntry::hang_timeout_ms`]: ten times the longest a process's loop waits
/// between two signs of progress (100 ms).
pub fn default_hang_timeout_ms() -> f64 {
    1000.0
}

impl LaunchConfig {
    /// The process list with defaults filled in: every known process, enabled, unless the file
    /// lists `[[process]]` entries (then those, and missing ones are disabled). The viewer is
    /// the exception either way: it runs exactly when `viewer.listen` is set (and its entry, if
    /// listed, is not disabled), and it is never required, since a live view must not end a run.
    pub fn process_table(&self) -> Vec<ProcessEntry> {
        Process::ALL
            .into_iter()
            .map(|n| {
                if n == Process::Viewer {
                    let listed = self.processes.iter().find(|p| p.name == n);
                    let mut e = listed.cloned().unwrap_or_else(|| ProcessEntry {
                        name: n,
                        enabled: true,
                        restart: RestartPolicy::OnFailure,
                        max_restarts: default_max_restarts(),
                        cpus: Vec::new(),
                        hang_timeout_ms: default_hang_timeout_ms(),
                        required: false,
                    });
                    e.enabled &= !self.viewer.listen.is_empty();
                    e.required = false;
                    e
                } else if self.processes.is_empty() {
                    ProcessEntry {
                        name: n,
                        enabled: true,
                        restart: RestartPolicy::OnFailure,
                        max_restarts: default_max_restarts(),
                        cpus: Vec::new(),
                        hang_timeout_ms: default_hang_timeout_ms(),
                        required: true,
                    }
                } else {
                    self.processes
                        .iter()
                        .find(|p| p.name == n)
                        .cloned()
                        .unwrap_or(ProcessEntry {
                            name: n,
                            enabled: false,
                            restart: RestartPolicy::Never,
                            max_restarts: 0,
                            cpus: Vec::new(),
                            hang_timeout_ms: default_hang_timeout_ms(),
                            required: false,
                        })
                }
            })
            .collect()
    }

    /// Whether the process is enabled.
    pub fn enabled(&self, process: Process) -> bool {
        self.process_table()
            .iter()
            .any(|p| p.name == process && p.enabled)
    }
}

/// `[rover]`: Table 1 of the paper where it gives a value; other dimensions are plausible
/// Shrimp/SOLERO-like values (body frame: x forward, y left, z up, origin midway between the front
/// and rear axles at axle height in the nominal pose).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rover {
    /// Main body mass (Table 1; kg, 0.1 to 1000).
    pub body_mass_kg: f64,
    /// Main body centre of mass in the body frame (m, each −5 to 5).
    pub body_com_m: [f64; 3],
    /// Main body collision box (length, width, height; m, each 0.01 to 5), centred on
    /// `body_com_m`.
    pub body_size_m: [f64; 3],
    /// Mass of each wheel (Table 1; kg, 0.01 to 100).
    pub wheel_mass_kg: f64,
    /// Wheel diameter (Table 1; m, 0.02 to 2).
    pub wheel_diameter_m: f64,
    /// Wheel (tyre) width (m, 0.005 to 1).
    pub wheel_width_m: f64,
    /// Mass of each steering mechanism (Table 1; kg, 0 to 100): one on the fork, one on the body
    /// at the rear.
    pub steering_mass_kg: f64,
    /// Height of the steering mechanisms' centre of mass above their wheel axle (m, 0 to 1).
    pub steering_height_m: f64,
    /// Front fork spring stiffness (Table 1; N/m, 1 to 10^6).
    pub fork_spring_n_per_m: f64,
    /// Lever arm of the fork spring about the fork pivot (torsional stiffness k·l²; m, 0.001
    /// to 1).
    pub fork_spring_lever_m: f64,
    /// Spring compression at fork angle 0 (m, 0 to 1); sets how much load the front wheel takes.
    pub fork_spring_precompression_m: f64,
    /// Fork pivot in the body frame (m, each −5 to 5).
    pub fork_pivot_m: [f64; 3],
    /// Front axle in the body frame at fork angle 0 (m, each −5 to 5; ahead of the rear axle).
    pub front_axle_m: [f64; 3],
    /// Fork angle limits (front wheel up positive; degrees, lower −89 to 0, upper 0 to 89).
    pub fork_limits_deg: [f64; 2],
    /// Rear axle in the body frame (fixed to the body; m, each −5 to 5).
    pub rear_axle_m: [f64; 3],
    /// Left bogie pivot in the body frame (m, each −5 to 5, y > 0); the right one is its mirror
    /// image in y.
    pub bogie_pivot_m: [f64; 3],
    /// Distance between the two axles of a bogie (m, 0.01 to 5); axles lie at
    /// pivot.x ± spacing/2, z = 0.
    pub bogie_wheel_spacing_m: f64,
    /// Bogie angle limit (symmetric, front wheel up positive; degrees, 1 to 89).
    pub bogie_limit_deg: f64,
    /// Mass of the fork link (kg, 0 to 100; simulated, in the model only with
    /// `model.include_link_weights`).
    pub fork_link_mass_kg: f64,
    /// Mass of each bogie link (kg, 0 to 100; as above).
    pub bogie_link_mass_kg: f64,
    /// Motor saturation (stall) torque at the wheel, after gearing (N·m, 0.01 to 1000).
    pub torque_max_nm: f64,
    /// Motor no-load speed at the wheel (rad/s, 0 to 10 000): available driving torque falls
    /// linearly to zero at this speed (DC motor curve, in the simulator); 0 = no curve.
    pub motor_no_load_speed_rad_s: f64,
    /// Smallest normal force a wheel may be asked to carry (N, 0.001 to 10 000).
    pub normal_min_n: f64,
    /// Steering angle of the front and rear wheels held by the servos (degrees, −45 to 45).
    pub steering_deg: f64,
}

impl Default for Rover {
    fn default() -> Self {
        Self {
            body_mass_kg: 7.4,
            body_com_m: [0.0, 0.0, 0.08],
            body_size_m: [0.36, 0.20, 0.10],
            wheel_mass_kg: 0.7,
            wheel_diameter_m: 0.15,
            wheel_width_m: 0.05,
            steering_mass_kg: 0.6,
            steering_height_m: 0.08,
            fork_spring_n_per_m: 357.0,
            fork_spring_lever_m: 0.10,
            fork_spring_precompression_m: 0.05,
            fork_pivot_m: [0.17, 0.0, 0.10],
            front_axle_m: [0.30, 0.0, 0.0],
            fork_limits_deg: [-30.0, 40.0],
            rear_axle_m: [-0.30, 0.0, 0.0],
            bogie_pivot_m: [0.0, 0.21, 0.04],
            bogie_wheel_spacing_m: 0.22,
            bogie_limit_deg: 40.0,
            fork_link_mass_kg: 0.3,
            bogie_link_mass_kg: 0.4,
            torque_max_nm: 2.5,
            motor_no_load_speed_rad_s: 12.0,
            normal_min_n: 0.5,
            steering_deg: 0.0,
        }
    }
}

impl Rover {
    /// Wheel radius.
    pub fn wheel_radius(&self) -> f64 {
        0.5 * self.wheel_diameter_m
    }
    /// A wheel's moment of inertia about its axle (kg·m²): a uniform disc of `wheel_mass_kg`.
    pub fn wheel_inertia(&self) -> f64 {
        0.5 * self.wheel_mass_kg * self.wheel_radius().powi(2)
    }
    /// Torsional stiffness of the fork spring about its pivot (N·m/rad).
    pub fn fork_torsional_stiffness(&self) -> f64 {
        self.fork_spring_n_per_m * self.fork_spring_lever_m * self.fork_spring_lever_m
    }
    /// Spring moment about the fork pivot at fork angle `phi` (rad, wheel up positive); positive
    /// pushes the front wheel down.
    pub fn fork_spring_moment(&self, phi: f64) -> f64 {
        self.fork_spring_n_per_m
            * self.fork_spring_lever_m
            * (self.fork_spring_precompression_m + self.fork_spring_lever_m * phi)
    }
    /// The inertia one wheel sees when all six roll together (kg·m²): a sixth of the rover at
    /// the wheel radius plus the wheel's own, a disc.
    pub fn rolling_inertia_per_wheel(&self) -> f64 {
        (self.total_mass() / 6.0 + 0.5 * self.wheel_mass_kg) * self.wheel_radius().powi(2)
    }
    /// Total mass of the simulated rover.
    pub fn total_mass(&self) -> f64 {
        self.body_mass_kg
            + 6.0 * self.wheel_mass_kg
            + 2.0 * self.steering_mass_kg
            + self.fork_link_mass_kg
            + 2.0 * self.bogie_link_mass_kg
    }
}

/// Terrain generators and sources.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TerrainKind {
    /// Horizontal plane.
    #[default]
    Flat,
    /// Plane rising along +x by `slope_deg`.
    Slope,
    /// Seeded 2D profile with many slope changes, extruded across y (the paper's Fig. 6).
    Type1,
    /// Seeded 3D heightfield of steps, sinus, circles and deposited particles (Fig. 8).
    Type2,
    /// 2D profile from a CSV file with header `x,z`.
    Profile,
    /// 3D heightmap from a CSV file of z values (rows along y, columns along x).
    Heightmap,
}

/// `[terrain]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Terrain {
    /// Which ground to build.
    pub kind: TerrainKind,
    /// Seed of the terrain generators (any 64-bit value, above 9223372036854775807 as a string).
    #[serde(with = "crate::seed")]
    pub seed: u64,
    /// Slope of `kind = "slope"` (degrees, −45 to 45, uphill along +x).
    pub slope_deg: f64,
    /// Coulomb friction coefficient between wheels and ground (0 to 5).
    pub friction: f64,
    /// Rolling resistance coefficient (0 to 1): resisting torque c·N·R on each wheel.
    pub rolling_resistance: f64,
    /// Terrain file for `profile` and `heightmap`.
    pub file: String,
    /// Grid spacing of heightfields, generated or from file (m, 0.001 to 1).
    pub spacing_m: f64,
    /// World position of the heightmap's first sample ([x, y]; m, each −1000 to 1000).
    pub origin_m: [f64; 2],
    /// Extent of generated terrain along x (m, 0.5 to 100).
    pub length_m: f64,
    /// Extent of generated terrain along y (m, 0.5 to 100).
    pub width_m: f64,
    /// Height scale of the generated `type1` and `type2` features (0.1 to 2; 1 is the paper's
    /// scale: type-1 profiles rising 0.3–0.7 m over 2 m, type-2 features of 5–15 cm).
    pub scale: f64,
    /// Rectangles of the ground with their own friction (the first that holds a contact wins;
    /// elsewhere `friction`).
    pub friction_patches: Vec<FrictionPatch>,
}

/// A rectangle of the ground, in world x and y, with its own friction coefficient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionPatch {
    /// World x range `[from, to]` (m, each −1000 to 1000, from < to).
    pub x_m: [f64; 2],
    /// World y range `[from, to]` (m, each −1000 to 1000, from < to).
    pub y_m: [f64; 2],
    /// Coulomb friction coefficient inside it (0 to 5).
    pub friction: f64,
}

impl FrictionPatch {
    /// Whether world (x, y) lies in the patch (edges included).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (self.x_m[0]..=self.x_m[1]).contains(&x) && (self.y_m[0]..=self.y_m[1]).contains(&y)
    }
}

impl Terrain {
    /// The friction coefficient of the ground at world (x, y): the first patch holding it, else
    /// `friction`.
    pub fn friction_at(&self, x: f64, y: f64) -> f64 {
        self.friction_patches
            .iter()
            .find(|p| p.contains(x, y))
            .map_or(self.friction, |p| p.friction)
    }
}

impl Default for Terrain {
    fn default() -> Self {
        Self {
            kind: TerrainKind::Flat,
            seed: 1,
            slope_deg: 0.0,
            friction: 0.7,
            rolling_resistance: 0.02,
            file: String::new(),
            spacing_m: 0.02,
            origin_m: [-1.0, -1.0],
            length_m: 6.0,
            width_m: 2.0,
            scale: 1.0,
            friction_patches: Vec::new(),
        }
    }
}

/// Which controller drives the wheels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerMode {
    /// The paper: optimal torques plus a velocity PID distributed by normal force.
    #[default]
    Torque,
    /// Plain per-wheel speed PID to the nominal wheel speed.
    Speed,
    /// Per-wheel speed PID with FIDO-style velocity synchronisation (a reconstruction).
    SpeedSync,
    /// Per-wheel speed PID to the rates the rover's rolling kinematics give each wheel.
    SpeedKinematic,
    /// As `speed-kinematic`, each wheel's torque capped at µ̂·N̂·R from the model's normal forces.
    SpeedKinematicLimited,
    /// Torque control with equal quasi-static torques Mo (the optimiser's `equal` solver).
    TorqueEqual,
    /// The stack's own: the paper's Mo plus the velocity PID, with a slip-aware speed estimate,
    /// per-wheel spin limiting, online µ̂, a feasibility slow-down, heading hold and recovery
    /// (each switched by its `traction_*` key).
    Traction,
}

impl ControllerMode {
    /// The name used in the launch file and in summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Torque => "torque",
            Self::Speed => "speed",
            Self::SpeedSync => "speed-sync",
            Self::SpeedKinematic => "speed-kinematic",
            Self::SpeedKinematicLimited => "speed-kinematic-limited",
            Self::TorqueEqual => "torque-equal",
            Self::Traction => "traction",
        }
    }

    /// Every mode, in the order of the docs.
    pub const ALL: [ControllerMode; 7] = [
        Self::Torque,
        Self::TorqueEqual,
        Self::Speed,
        Self::SpeedSync,
        Self::SpeedKinematic,
        Self::SpeedKinematicLimited,
        Self::Traction,
    ];

    /// The mode of a launch-file name (`torque`, `speed-kinematic`, …).
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.as_str() == name)
    }

    /// Whether the mode drives on per-wheel speed loops (the baselines) rather than torques.
    pub fn is_speed(self) -> bool {
        matches!(
            self,
            Self::Speed | Self::SpeedSync | Self::SpeedKinematic | Self::SpeedKinematicLimited
        )
    }

    /// Whether the mode's wheel set-points come from the rolling kinematics.
    pub fn is_kinematic(self) -> bool {
        matches!(self, Self::SpeedKinematic | Self::SpeedKinematicLimited)
    }
}

/// `[controller]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Controller {
    /// `torque`, `torque-equal`, `speed`, `speed-sync`, `speed-kinematic`,
    /// `speed-kinematic-limited` or `traction`.
    pub mode: ControllerMode,
    /// Desired rover speed Vd (m/s, −1 to 1).
    pub speed_mps: f64,
    /// Velocity PID proportional gain (N·m per m/s, per wheel before distribution; 0 to 10 000).
    pub kp: f64,
    /// Velocity PID integral gain (N·m per m, 0 to 10 000).
    pub ki: f64,
    /// Velocity PID derivative gain (N·m per m/s², 0 to 10 000).
    pub kd: f64,
    /// Per-wheel speed PID proportional gain (N·m per rad/s, 0 to 10 000), speed modes.
    pub wheel_kp: f64,
    /// Per-wheel speed PID integral gain (N·m per rad, 0 to 10 000), speed modes.
    pub wheel_ki: f64,
    /// Per-wheel speed PID derivative gain (N·m per rad/s², 0 to 10 000), speed modes.
    pub wheel_kd: f64,
    /// Torque slew limit of the command (N·m/s, 0.1 to 100 000).
    pub slew_nm_per_s: f64,
    /// The speed set-point ramps from the measured speed to `speed_mps` at this acceleration
    /// whenever driving starts or resumes after a hold (m/s², 0 to 10; 0: a step).
    pub accel_mps2: f64,
    /// Torque and traction modes: the speed set-point's scale while the optimiser's torques are
    /// stale (degraded mode, on the held Mo): a rover driving on an estimate slows down (0 to 1).
    pub degraded_speed_scale: f64,
    /// Optimiser output older than this many ticks (1 to 1000) is stale: fall back to equal
    /// distribution.
    pub stale_ticks: u64,
    /// FIDO sync: a wheel deviates when |v − median| exceeds this many robust spreads (0.01 to
    /// 100)…
    pub sync_threshold_sigma: f64,
    /// …and at least this absolute speed difference (m/s, 0 to 1).
    pub sync_min_dev_mps: f64,
    /// FIDO sync: samples a deviation must persist before the wheel is flagged (1 to 1000).
    pub sync_persistence: u32,
    /// FIDO sync: gain pulling a flagged wheel's set-point towards the consensus (per tick, 0
    /// to 1).
    pub sync_gain: f64,
    /// FIDO sync: largest set-point correction (m/s, 0 to 1).
    pub sync_max_correction_mps: f64,
    /// FIDO sync: decay factor of the correction per tick once a wheel agrees again (0 to 1).
    pub sync_decay: f64,
    /// Per-wheel speed PID proportional gain of the kinematic modes (N·m per rad/s, 0 to
    /// 10 000).
    pub kinematic_kp: f64,
    /// Per-wheel speed PID integral gain of the kinematic modes (N·m per rad, 0 to 10 000).
    pub kinematic_ki: f64,
    /// Weight of the measured bogie and fork rates against the rolling constraints in the
    /// kinematic modes' least squares (m, 0.001 to 10: the lever arm at which a joint-rate error
    /// of 1 rad/s counts as a contact-velocity error of 1 m/s).
    pub kinematic_rate_weight_m: f64,
    /// Time constant of the low-pass filter on the bogie and fork rates differentiated from the
    /// state (s, 0 to 10).
    pub kinematic_rate_filter_s: f64,
    /// µ̂ of `speed-kinematic-limited`: each wheel's torque is capped at µ̂·N̂·R (0.01 to 5).
    pub limit_mu: f64,
    /// Traction: the velocity loop runs on a slip-aware speed estimate (the state's speed, the
    /// lowest-slip wheel's kinematic speed and the accelerometer) instead of the state's speed.
    pub traction_speed_estimate: bool,
    /// Traction: a wheel turning faster than its rolling rate has its torque capped (TCS) and
    /// the velocity loop stops integrating against the cap.
    pub traction_spin_limit: bool,
    /// Traction: µ̂ per wheel is learnt from |T|/N where slip sets in (and where it does not).
    pub traction_mu_estimate: bool,
    /// Traction: the speed set-point drops while the optimiser needs more friction than µ̂.
    pub traction_slowdown: bool,
    /// Traction: left and right torques differ to hold the heading from the gyro's yaw rate
    /// (on a retry on the wheel-rate loops, their rates).
    pub traction_heading_hold: bool,
    /// Traction: without progress for `stuck_s` the rover backs off and retries slower.
    pub traction_recovery: bool,
    /// Traction: from the second retry at one point until past it, each wheel is driven to its
    /// rolling rate (the kinematic gains), so every wheel pushes up to what its ground holds.
    pub traction_rate_retry: bool,
    /// Traction: each wheel on the ground is pulled to its rolling rate at the body's speed
    /// (proportional, `traction_damping_kp`), so a wheel turning ahead of the body loses torque.
    pub traction_slip_damping: bool,
    /// Traction: gain of the slip damping (N·m per rad/s, 0 to 100).
    pub traction_damping_kp: f64,
    /// Traction: slip ratio (ω − ω_roll)/|ω_roll| above which a wheel spins (0.05 to 5).
    pub traction_spin_slip: f64,
    /// Traction: rate at which a spin cap rises again once its wheel grips (N·m/s, 0.01 to
    /// 1000).
    pub traction_cap_recover_nm_per_s: f64,
    /// Traction: µ̂ of every wheel before any slip is seen (0.05 to 5).
    pub traction_mu_init: f64,
    /// Traction: lowest speed set-point scale of the slow-down and of a retry (0.05 to 1).
    pub traction_min_scale: f64,
    /// Traction: heading hold gain (N·m of left/right difference per rad, 0 to 100).
    pub traction_heading_kp: f64,
    /// Traction: largest heading correction per side (N·m, 0 to 10).
    pub traction_heading_max_nm: f64,
    /// Traction: seconds without progress that count as stuck (0.5 to 600).
    pub stuck_s: f64,
    /// Traction: farthest a recovery backs off behind the farthest point reached (m, 0 to 1).
    pub max_backoff_m: f64,
    /// Traction: set-point scale of each retry relative to the one before (0.05 to 1).
    pub traction_retry_scale: f64,
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            mode: ControllerMode::Torque,
            speed_mps: 0.1,
            kp: 3.0,
            ki: 6.0,
            kd: 0.0,
            wheel_kp: 0.05,
            wheel_ki: 0.5,
            wheel_kd: 0.0,
            slew_nm_per_s: 40.0,
            accel_mps2: 0.5,
            degraded_speed_scale: 0.5,
            stale_ticks: 2,
            sync_threshold_sigma: 3.0,
            sync_min_dev_mps: 0.02,
            sync_persistence: 3,
            sync_gain: 0.2,
            sync_max_correction_mps: 0.05,
            sync_decay: 0.9,
            kinematic_kp: 0.4,
            kinematic_ki: 13.5,
            kinematic_rate_weight_m: 0.005,
            kinematic_rate_filter_s: 0.05,
            limit_mu: 0.7,
            traction_speed_estimate: false,
            traction_spin_limit: true,
            traction_mu_estimate: true,
            traction_slowdown: false,
            traction_heading_hold: true,
            traction_recovery: true,
            traction_rate_retry: true,
            traction_slip_damping: true,
            traction_damping_kp: 0.4,
            traction_spin_slip: 0.3,
            traction_cap_recover_nm_per_s: 1.0,
            traction_mu_init: 1.0,
            traction_min_scale: 0.3,
            traction_heading_kp: 2.0,
            traction_heading_max_nm: 0.3,
            stuck_s: 3.0,
            max_backoff_m: 0.1,
            traction_retry_scale: 0.6,
        }
    }
}

/// Torque optimiser algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// Equal torques on all wheels (the paper's first check).
    #[default]
    Equal,
    /// The paper's chain: equal → phase-one LP → fixed point → gradient.
    Paper,
    /// Global optimum of max |T|/N over linear programmes, with a certificate.
    Exact,
    /// As `exact`, with ‖(T, L)‖/N for the front and rear wheels (second-order cones).
    Exact3d,
}

impl SolverKind {
    /// The name used in the launch file and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Equal => "equal",
            Self::Paper => "paper",
            Self::Exact => "exact",
            Self::Exact3d => "exact3d",
        }
    }
}

/// `[optimiser]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Optimiser {
    /// Which solver the optimiser process runs.
    pub solver: SolverKind,
}

impl Default for Optimiser {
    fn default() -> Self {
        Self {
            solver: SolverKind::Exact,
        }
    }
}

/// `[model]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Model {
    /// Keep the fork and bogie link weights in the quasi-static model (the default). The paper
    /// neglects them; here they are 8% of the rover's weight, and without them the model's normal
    /// forces miss the physics by up to 6% of the weight on some poses (`rover validate-model`).
    pub include_link_weights: bool,
}

impl Default for Model {
    fn default() -> Self {
        Model {
            include_link_weights: true,
        }
    }
}

/// `[estimator]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Estimator {
    /// Complementary filter time constant for roll and pitch (s, 0.001 to 100): gyro below,
    /// accelerometer above.
    pub attitude_tau_s: f64,
    /// Tactile sum (fraction of full scale, 0 to 1) below which a wheel counts as touching
    /// nothing.
    pub contact_threshold: f64,
    /// Time constant of the speed estimate's low-pass (s, 0.001 to 100).
    pub speed_tau_s: f64,
    /// Samples (1 to 1000) of the window that must be steady (by its mean and spread against the
    /// sensors' stated noise: gravity-sized specific force, no rotation, a wheel speed that
    /// neither spreads nor trends) before the estimate is valid: after the start, a restart, or
    /// a gap in its input.
    pub settle_samples: u32,
    /// An estimate not valid for longer than this (s, 0.01 to 600) carries a warning that names
    /// the readiness criterion that fails and its value, logged once per spell.
    pub ready_warn_s: f64,
}

impl Default for Estimator {
    fn default() -> Self {
        Self {
            attitude_tau_s: 0.5,
            contact_threshold: 0.02,
            speed_tau_s: 0.05,
            settle_samples: 10,
            ready_warn_s: 1.0,
        }
    }
}

/// What the motor driver does when commands stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SafeState {
    /// Zero torque: the wheels roll freely.
    ZeroTorque,
    /// Active brake: torque opposing wheel rotation, within the saturation.
    #[default]
    Brake,
}

/// `[motor_driver]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorDriver {
    /// Output when no fresh command arrives in time.
    pub safe_state: SafeState,
    /// A command older than this many control periods (1 to 1000) is stale.
    pub deadline_periods: u64,
    /// Torque slew limit (N·m/s, 0.1 to 100 000).
    pub slew_nm_per_s: f64,
    /// Consecutive fresh commands needed to leave the safe state (0 to 1000).
    pub rearm_ticks: u32,
    /// The amplifiers' brake: torque per wheel speed (N·m per rad/s, 0 to 10 000), saturated at
    /// the motor limit; a wheel it has slowed below 0.02 rad/s it holds where it is.
    pub brake_gain: f64,
}

impl Default for MotorDriver {
    fn default() -> Self {
        Self {
            safe_state: SafeState::Brake,
            deadline_periods: 2,
            slew_nm_per_s: 100.0,
            rearm_ticks: 3,
            brake_gain: 50.0,
        }
    }
}

/// `[sensors]`: device resolution and noise of the simulated hardware.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensors {
    /// Wheel encoder counts per wheel revolution (16 to 2^24).
    pub encoder_cpr: u32,
    /// Resolution of the absolute bogie and fork angle sensors (bits per turn, 6 to 24).
    pub angle_bits: u32,
    /// Accelerometer white noise (m/s², standard deviation per sample, 0 to 10).
    pub accel_noise: f64,
    /// Accelerometer resolution (m/s² per count, 10^-6 to 1).
    pub accel_lsb: f64,
    /// Gyro white noise (rad/s, standard deviation per sample, 0 to 1).
    pub gyro_noise: f64,
    /// Gyro constant bias (rad/s, 0 to 1, drawn once per run within ± this value).
    pub gyro_bias: f64,
    /// Gyro resolution (rad/s per count, 10^-7 to 0.1).
    pub gyro_lsb: f64,
    /// Tactile sensor full scale (N of tyre load in one sector at saturation, 0.1 to 100 000).
    pub tactile_full_scale_n: f64,
    /// Tactile sensor resolution (bits, 4 to 16).
    pub tactile_bits: u32,
    /// Tactile sensor noise (fraction of full scale, standard deviation, 0 to 0.5).
    pub tactile_noise: f64,
}

impl Default for Sensors {
    fn default() -> Self {
        Self {
            encoder_cpr: 4096,
            angle_bits: 14,
            accel_noise: 0.02,
            accel_lsb: 0.001,
            gyro_noise: 0.002,
            gyro_bias: 0.002,
            gyro_lsb: 0.0001,
            tactile_full_scale_n: 60.0,
            tactile_bits: 12,
            tactile_noise: 0.002,
        }
    }
}

/// `[sim]`: physics engine settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sim {
    /// Solver iterations (rapier substeps) per physics step (1 to 100).
    pub solver_iterations: u32,
    /// Constraint (PGS) passes within each solver iteration (1 to 100).
    pub pgs_iterations: u32,
    /// Position-stabilisation passes within each solver iteration (1 to 100).
    pub stabilization_iterations: u32,
    /// Seconds of simulated settling (zero torque, brakes on) before tick 0 (0 to 60).
    pub settle_s: f64,
    /// Rover start position [x, y] (m, each −1000 to 1000; z is found by dropping it onto the
    /// ground).
    pub start_xy_m: [f64; 2],
    /// Rover start heading (degrees about z, −360 to 360).
    pub start_yaw_deg: f64,
    /// How wheel contacts with heightfields are found.
    pub wheel_contacts: WheelContacts,
}

/// How the simulator finds wheel contacts on heightfields (type 2, heightmaps).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WheelContacts {
    /// Closed-form rim–face, rim–edge and rim–vertex contacts (fast).
    #[default]
    Analytic,
    /// parry's GJK between the wheel and every triangle under it (the reference, ~4× slower).
    Parry,
}

impl Default for Sim {
    fn default() -> Self {
        Self {
            solver_iterations: 6,
            pgs_iterations: 16,
            stabilization_iterations: 6,
            settle_s: 1.0,
            start_xy_m: [0.0, 0.0],
            start_yaw_deg: 0.0,
            wheel_contacts: WheelContacts::Analytic,
        }
    }
}

/// MCAP chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Compression {
    /// zstd (default).
    #[default]
    Zstd,
    /// lz4.
    Lz4,
    /// none.
    None,
}

/// `[recorder]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Recorder {
    /// Output MCAP file (not empty); its directory is created.
    pub path: String,
    /// Chunk size before a chunk is closed and flushed (KiB, 1 to 65 536): at most this is lost
    /// if killed.
    pub chunk_kib: u64,
    /// Chunk compression.
    pub compression: Compression,
    /// Rate of the 3D channels (frame trees, contact forces) in the trace (Hz, 0 to 1000; every
    /// k-th control tick, k the nearest whole ratio, at most every tick; 0: no 3D channels).
    /// The log is never thinned.
    pub scene_hz: f64,
}

impl Default for Recorder {
    fn default() -> Self {
        Self {
            path: "runs/latest.mcap".into(),
            chunk_kib: 256,
            compression: Compression::Zstd,
            scene_hz: 50.0,
        }
    }
}

/// `[viewer]`: a live view of the run in the Foxglove app, over Foxglove's WebSocket protocol,
/// with the channels the recorder writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Viewer {
    /// Address to serve on, an IP address and port (`127.0.0.1:8765`); empty: no viewer.
    pub listen: String,
    /// Lockstep with a client connected: simulated time runs at this multiple of real time (0.1
    /// to 100), or 0: as fast as the stack runs (a slow client misses messages). Never paces in
    /// real time or without a client.
    pub pace: f64,
}

impl Default for Viewer {
    fn default() -> Self {
        Self {
            listen: String::new(),
            pace: 1.0,
        }
    }
}

impl Viewer {
    /// The address of `listen`, if set; the error names `viewer.listen`.
    pub fn address(&self) -> Result<Option<std::net::SocketAddr>, InvalidKey> {
        if self.listen.is_empty() {
            return Ok(None);
        }
        self.listen.parse().map(Some).map_err(|e| InvalidKey {
            key: "viewer.listen".into(),
            message: format!(
                "`{}` is not an IP address and port such as 127.0.0.1:8765 ({e})",
                self.listen
            ),
        })
    }
}

/// A launch key whose value is not allowed: the dotted key, and why (with the value and its
/// range).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("key `{key}`: {message}")]
pub struct InvalidKey {
    /// The dotted key, e.g. `stack.control_hz`.
    pub key: String,
    /// What is wrong with its value.
    pub message: String,
}

/// `Err(InvalidKey)` for `key` with `message`.
fn invalid(key: &str, message: String) -> Check {
    Err(InvalidKey {
        key: key.to_string(),
        message,
    })
}

type Check = Result<(), InvalidKey>;

/// `v` within `[lo, hi]` (and finite).
fn range(key: &str, v: f64, lo: f64, hi: f64) -> Check {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        invalid(key, format!("{v} is outside [{lo}, {hi}]"))
    }
}

/// Every element of `v` within `[lo, hi]`; the error names the element (`key[i]`).
fn ranges(key: &str, v: &[f64], lo: f64, hi: f64) -> Check {
    for (i, &x) in v.iter().enumerate() {
        range(&format!("{key}[{i}]"), x, lo, hi)?;
    }
    Ok(())
}

/// An integer `v` within `[lo, hi]`.
fn int_range(key: &str, v: impl Into<u64>, lo: u64, hi: u64) -> Check {
    let v = v.into();
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        invalid(key, format!("{v} is outside [{lo}, {hi}]"))
    }
}

/// Checks a run prefix: 1 to [`MAX_PREFIX_LEN`] ASCII letters, digits, `-` or `_`; the error
/// is on `stack.prefix`.
pub fn check_prefix(prefix: &str) -> Result<(), InvalidKey> {
    if prefix.is_empty()
        || !prefix
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return invalid(
            "stack.prefix",
            format!("`{prefix}` must be non-empty ASCII letters, digits, - or _"),
        );
    }
    if prefix.len() > MAX_PREFIX_LEN {
        return invalid(
            "stack.prefix",
            format!(
                "`{prefix}` is {} characters long; at most {MAX_PREFIX_LEN} (every shared-memory file \
             name of the run starts with it)",
                prefix.len()
            ),
        );
    }
    Ok(())
}

impl LaunchConfig {
    /// Parses a TOML table (after overrides) into a config.
    pub fn deserialize_table(table: toml::Table) -> Result<Self, toml::de::Error> {
        toml::Value::Table(table).try_into()
    }

    /// Checks every range (each key's documentation states its own); the error names the dotted
    /// key, the value and the range.
    pub fn validate(&self) -> Result<(), InvalidKey> {
        let s = &self.stack;
        range("stack.control_hz", s.control_hz, 1.0, 1000.0)?;
        range("stack.physics_hz", s.physics_hz, 10.0, 20000.0)?;
        let ratio = s.physics_hz / s.control_hz;
        if ratio < 1.0 || (ratio - ratio.round()).abs() > 1e-9 {
            return invalid(
                "stack.physics_hz",
                format!(
                    "{} must be a whole multiple of stack.control_hz = {}",
                    s.physics_hz, s.control_hz
                ),
            );
        }
        check_prefix(&s.prefix)?;
        range("stack.distance_m", s.distance_m, 0.0, 1.0e4)?;
        range("stack.duration_s", s.duration_s, 0.0, 1.0e6)?;
        if s.distance_m == 0.0 && s.duration_s == 0.0 {
            return invalid(
                "stack.duration_s",
                "one of stack.distance_m and stack.duration_s must be positive".into(),
            );
        }
        range(
            "stack.lockstep_timeout_ms",
            s.lockstep_timeout_ms,
            1.0,
            60_000.0,
        )?;
        range("stack.startup_timeout_s", s.startup_timeout_s, 0.1, 600.0)?;
        int_range("stack.command_delay_ticks", s.command_delay_ticks, 0, 1)?;
        range("stack.lockstep_spin_us", s.lockstep_spin_us, 0.0, 10_000.0)?;

        for (i, p) in self.processes.iter().enumerate() {
            range(
                &format!("process[{i}].hang_timeout_ms ({})", p.name),
                p.hang_timeout_ms,
                200.0,
                600_000.0,
            )?;
            int_range(
                &format!("process[{i}].max_restarts ({})", p.name),
                p.max_restarts,
                0,
                1000,
            )?;
            for &c in &p.cpus {
                int_range(&format!("process[{i}].cpus ({})", p.name), c, 0, 1023)?;
            }
            if self.processes[..i].iter().any(|q| q.name == p.name) {
                return invalid(
                    &format!("process[{i}].name"),
                    format!("`{}` listed twice", p.name),
                );
            }
        }
        if !self.enabled(Process::Simulator) && self.stack.mode == TimeMode::Lockstep {
            return invalid(
                "process",
                "lockstep mode needs the simulator (it is the clock)".into(),
            );
        }

        let r = &self.rover;
        range("rover.body_mass_kg", r.body_mass_kg, 0.1, 1000.0)?;
        ranges("rover.body_com_m", &r.body_com_m, -5.0, 5.0)?;
        ranges("rover.body_size_m", &r.body_size_m, 0.01, 5.0)?;
        range("rover.wheel_mass_kg", r.wheel_mass_kg, 0.01, 100.0)?;
        range("rover.wheel_diameter_m", r.wheel_diameter_m, 0.02, 2.0)?;
        range("rover.wheel_width_m", r.wheel_width_m, 0.005, 1.0)?;
        range("rover.steering_mass_kg", r.steering_mass_kg, 0.0, 100.0)?;
        range("rover.steering_height_m", r.steering_height_m, 0.0, 1.0)?;
        range(
            "rover.fork_spring_n_per_m",
            r.fork_spring_n_per_m,
            1.0,
            1.0e6,
        )?;
        range(
            "rover.fork_spring_lever_m",
            r.fork_spring_lever_m,
            0.001,
            1.0,
        )?;
        range(
            "rover.fork_spring_precompression_m",
            r.fork_spring_precompression_m,
            0.0,
            1.0,
        )?;
        ranges("rover.fork_pivot_m", &r.fork_pivot_m, -5.0, 5.0)?;
        ranges("rover.front_axle_m", &r.front_axle_m, -5.0, 5.0)?;
        ranges("rover.rear_axle_m", &r.rear_axle_m, -5.0, 5.0)?;
        ranges("rover.bogie_pivot_m", &r.bogie_pivot_m, -5.0, 5.0)?;
        if r.bogie_pivot_m[1] <= 0.0 {
            return invalid(
                "rover.bogie_pivot_m",
                "the left bogie pivot needs y > 0 (y points left)".into(),
            );
        }
        if r.front_axle_m[0] <= r.rear_axle_m[0] {
            return invalid(
                "rover.front_axle_m",
                "the front axle must lie ahead (larger x) of the rear axle".into(),
            );
        }
        range(
            "rover.bogie_wheel_spacing_m",
            r.bogie_wheel_spacing_m,
            0.01,
            5.0,
        )?;
        range("rover.bogie_limit_deg", r.bogie_limit_deg, 1.0, 89.0)?;
        range("rover.fork_limits_deg[0]", r.fork_limits_deg[0], -89.0, 0.0)?;
        range("rover.fork_limits_deg[1]", r.fork_limits_deg[1], 0.0, 89.0)?;
        range("rover.fork_link_mass_kg", r.fork_link_mass_kg, 0.0, 100.0)?;
        range("rover.bogie_link_mass_kg", r.bogie_link_mass_kg, 0.0, 100.0)?;
        range("rover.torque_max_nm", r.torque_max_nm, 0.01, 1000.0)?;
        range(
            "rover.motor_no_load_speed_rad_s",
            r.motor_no_load_speed_rad_s,
            0.0,
            1.0e4,
        )?;
        range("rover.normal_min_n", r.normal_min_n, 0.001, 1.0e4)?;
        range("rover.steering_deg", r.steering_deg, -45.0, 45.0)?;

        let t = &self.terrain;
        range("terrain.slope_deg", t.slope_deg, -45.0, 45.0)?;
        range("terrain.friction", t.friction, 0.0, 5.0)?;
        for (i, p) in t.friction_patches.iter().enumerate() {
            let key = |f: &str| format!("terrain.friction_patches[{i}].{f}");
            range(&key("friction"), p.friction, 0.0, 5.0)?;
            for (f, r) in [("x_m", p.x_m), ("y_m", p.y_m)] {
                ranges(&key(f), &r, -1000.0, 1000.0)?;
                if r[0] >= r[1] {
                    return invalid(
                        &key(f),
                        format!(
                            "must be [from, to] with from < to, got [{}, {}]",
                            r[0], r[1]
                        ),
                    );
                }
            }
        }
        range("terrain.rolling_resistance", t.rolling_resistance, 0.0, 1.0)?;
        range("terrain.spacing_m", t.spacing_m, 0.001, 1.0)?;
        range("terrain.length_m", t.length_m, 0.5, 100.0)?;
        range("terrain.width_m", t.width_m, 0.5, 100.0)?;
        range("terrain.scale", t.scale, 0.1, 2.0)?;
        ranges("terrain.origin_m", &t.origin_m, -1000.0, 1000.0)?;
        if matches!(t.kind, TerrainKind::Profile | TerrainKind::Heightmap) && t.file.is_empty() {
            return invalid(
                "terrain.file",
                format!("terrain.kind = \"{:?}\" needs a file", t.kind).to_lowercase(),
            );
        }

        let c = &self.controller;
        range("controller.speed_mps", c.speed_mps, -1.0, 1.0)?;
        for (k, v) in [
            ("controller.kp", c.kp),
            ("controller.ki", c.ki),
            ("controller.kd", c.kd),
            ("controller.wheel_kp", c.wheel_kp),
            ("controller.wheel_ki", c.wheel_ki),
            ("controller.wheel_kd", c.wheel_kd),
        ] {
            range(k, v, 0.0, 1.0e4)?;
        }
        range("controller.slew_nm_per_s", c.slew_nm_per_s, 0.1, 1.0e5)?;
        range("controller.accel_mps2", c.accel_mps2, 0.0, 10.0)?;
        range(
            "controller.degraded_speed_scale",
            c.degraded_speed_scale,
            0.0,
            1.0,
        )?;
        int_range("controller.stale_ticks", c.stale_ticks, 1, 1000)?;
        range(
            "controller.sync_threshold_sigma",
            c.sync_threshold_sigma,
            0.01,
            100.0,
        )?;
        range("controller.sync_min_dev_mps", c.sync_min_dev_mps, 0.0, 1.0)?;
        int_range("controller.sync_persistence", c.sync_persistence, 1, 1000)?;
        range("controller.sync_gain", c.sync_gain, 0.0, 1.0)?;
        range(
            "controller.sync_max_correction_mps",
            c.sync_max_correction_mps,
            0.0,
            1.0,
        )?;
        range("controller.sync_decay", c.sync_decay, 0.0, 1.0)?;
        range("controller.kinematic_kp", c.kinematic_kp, 0.0, 1.0e4)?;
        range("controller.kinematic_ki", c.kinematic_ki, 0.0, 1.0e4)?;
        range(
            "controller.kinematic_rate_weight_m",
            c.kinematic_rate_weight_m,
            0.001,
            10.0,
        )?;
        range(
            "controller.kinematic_rate_filter_s",
            c.kinematic_rate_filter_s,
            0.0,
            10.0,
        )?;
        range("controller.limit_mu", c.limit_mu, 0.01, 5.0)?;
        range(
            "controller.traction_spin_slip",
            c.traction_spin_slip,
            0.05,
            5.0,
        )?;
        range(
            "controller.traction_cap_recover_nm_per_s",
            c.traction_cap_recover_nm_per_s,
            0.01,
            1000.0,
        )?;
        range("controller.traction_mu_init", c.traction_mu_init, 0.05, 5.0)?;
        range(
            "controller.traction_min_scale",
            c.traction_min_scale,
            0.05,
            1.0,
        )?;
        range(
            "controller.traction_damping_kp",
            c.traction_damping_kp,
            0.0,
            100.0,
        )?;
        range(
            "controller.traction_heading_kp",
            c.traction_heading_kp,
            0.0,
            100.0,
        )?;
        range(
            "controller.traction_heading_max_nm",
            c.traction_heading_max_nm,
            0.0,
            10.0,
        )?;
        range("controller.stuck_s", c.stuck_s, 0.5, 600.0)?;
        range("controller.max_backoff_m", c.max_backoff_m, 0.0, 1.0)?;
        range(
            "controller.traction_retry_scale",
            c.traction_retry_scale,
            0.05,
            1.0,
        )?;

        let e = &self.estimator;
        range("estimator.attitude_tau_s", e.attitude_tau_s, 0.001, 100.0)?;
        range("estimator.contact_threshold", e.contact_threshold, 0.0, 1.0)?;
        range("estimator.speed_tau_s", e.speed_tau_s, 0.001, 100.0)?;
        int_range("estimator.settle_samples", e.settle_samples, 1, 1000)?;
        range("estimator.ready_warn_s", e.ready_warn_s, 0.01, 600.0)?;

        let m = &self.motor_driver;
        int_range("motor_driver.deadline_periods", m.deadline_periods, 1, 1000)?;
        range("motor_driver.slew_nm_per_s", m.slew_nm_per_s, 0.1, 1.0e5)?;
        int_range("motor_driver.rearm_ticks", m.rearm_ticks, 0, 1000)?;
        range("motor_driver.brake_gain", m.brake_gain, 0.0, 1.0e4)?;

        let n = &self.sensors;
        int_range("sensors.encoder_cpr", n.encoder_cpr, 16, 1 << 24)?;
        int_range("sensors.angle_bits", n.angle_bits, 6, 24)?;
        int_range("sensors.tactile_bits", n.tactile_bits, 4, 16)?;
        range("sensors.accel_noise", n.accel_noise, 0.0, 10.0)?;
        range("sensors.accel_lsb", n.accel_lsb, 1.0e-6, 1.0)?;
        range("sensors.gyro_noise", n.gyro_noise, 0.0, 1.0)?;
        range("sensors.gyro_bias", n.gyro_bias, 0.0, 1.0)?;
        range("sensors.gyro_lsb", n.gyro_lsb, 1.0e-7, 0.1)?;
        range(
            "sensors.tactile_full_scale_n",
            n.tactile_full_scale_n,
            0.1,
            1.0e5,
        )?;
        range("sensors.tactile_noise", n.tactile_noise, 0.0, 0.5)?;

        for (key, n) in [
            ("sim.solver_iterations", self.sim.solver_iterations),
            ("sim.pgs_iterations", self.sim.pgs_iterations),
            (
                "sim.stabilization_iterations",
                self.sim.stabilization_iterations,
            ),
        ] {
            int_range(key, n, 1, 100)?;
        }
        range("sim.settle_s", self.sim.settle_s, 0.0, 60.0)?;
        ranges("sim.start_xy_m", &self.sim.start_xy_m, -1000.0, 1000.0)?;
        range("sim.start_yaw_deg", self.sim.start_yaw_deg, -360.0, 360.0)?;

        if self.recorder.path.is_empty() {
            return invalid("recorder.path", "must not be empty".into());
        }
        int_range("recorder.chunk_kib", self.recorder.chunk_kib, 1, 65536)?;
        self.viewer.address()?;
        if self.viewer.pace != 0.0 {
            range("viewer.pace", self.viewer.pace, 0.1, 100.0)?;
        }
        range("recorder.scene_hz", self.recorder.scene_hz, 0.0, 1000.0)?;
        Ok(())
    }
}
