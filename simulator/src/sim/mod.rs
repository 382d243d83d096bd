//! The simulated rover on its terrain: the [`Simulator`] type, its state and its public surface;
//! building, actuators, stepping, sensors and truth each have a module of their own.

mod actuators;
mod kinematics;
mod sensors;
mod step;
mod truth;
mod world;

pub use actuators::{BRAKE_HOLD_BELOW_RAD_S, BRAKE_HOLD_HZ};
pub use step::{FORK_DAMPING, ROLLING_EPS_RAD_S};
pub use world::{DROP_CLEARANCE_M, GRAVITY, PREDICTION_M, check_start_on_terrain};

use rand_chacha::ChaCha8Rng;
use rapier3d::glamx::DVec3;
use rapier3d::prelude::*;
use rover_config::{LaunchConfig, Rover, SafeState};
use shm_types::{Actuation, RunEnd, TACTILE_SENSORS, WHEELS};
use std::sync::Arc;

use crate::contact::WheelContactHook;
use crate::error::SimError;
use crate::rover::{self, Geometry, Handles};
use crate::terrain::Terrain;
use crate::wheel_ground::Prefetched;

/// Per-wheel running state, updated every physics step.
#[derive(Debug, Clone, Copy, Default)]
struct WheelState {
    /// Cumulative wheel angle relative to its carrier (rad, forward positive).
    angle: f64,
    /// Last raw twist angle of wheel relative to carrier (for unwrapping).
    twist: f64,
    /// Wheel centre after the last physics step (world).
    centre: DVec3,
    /// Normal force of the last physics step (N), for rolling resistance.
    normal: f64,
    /// Contact angle relative to the body, held while the wheel touches nothing.
    gamma: f64,
    /// Contact angle of the last tick (force-weighted over the tick), held likewise.
    gamma_tick: f64,
}

/// Sums over one control period (each term integrated over time, `dt` per physics step).
#[derive(Debug, Clone, Copy)]
struct Period {
    steps: u32,
    force: [DVec3; WHEELS],
    radial: [[f64; 2]; WHEELS],
    sectors: [[f64; TACTILE_SENSORS]; WHEELS],
    disp: [f64; WHEELS],
    slip: [f64; WHEELS],
    torque: [f64; WHEELS],
    touched: [bool; WHEELS],
    gyro: DVec3,
    /// Reference-point velocity at the start of the period (world).
    vel_start: DVec3,
}

impl Period {
    fn new(vel_start: DVec3) -> Self {
        Period {
            steps: 0,
            force: [DVec3::ZERO; WHEELS],
            radial: [[0.0; 2]; WHEELS],
            sectors: [[0.0; TACTILE_SENSORS]; WHEELS],
            disp: [0.0; WHEELS],
            slip: [0.0; WHEELS],
            torque: [0.0; WHEELS],
            touched: [false; WHEELS],
            gyro: DVec3::ZERO,
            vel_start,
        }
    }

    /// The period's length (s) with physics steps of `dt`; never zero, as it divides.
    fn duration(&self, dt: f64) -> f64 {
        (self.steps as f64 * dt).max(f64::MIN_POSITIVE)
    }
}

/// Settings the step loop reads, in f64.
#[derive(Debug, Clone)]
struct Params {
    dt: f64,
    substeps: usize,
    control_dt: f64,
    torque_max: f64,
    /// Motor no-load speed (rad/s, 0 = no torque–speed curve).
    no_load_speed: f64,
    rolling: f64,
    brake_gain: f64,
    /// Stiffness (N·m/rad) and damping (N·m·s/rad) of a stopped braked wheel's hold.
    brake_hold: (f64, f64),
    safe_state: SafeState,
    distance_limit: f64,
    duration_limit: f64,
    /// The start heading (rad): progress is measured along it.
    start_yaw: f64,
    sensors: rover_config::Sensors,
}

impl Params {
    /// The step loop's settings; the physics rate must be a whole multiple of the control rate.
    fn from_config(cfg: &LaunchConfig) -> Result<Self, SimError> {
        let s = &cfg.stack;
        if !(s.physics_hz.is_finite() && s.control_hz.is_finite() && s.physics_hz >= s.control_hz) {
            return Err(SimError::config(
                "stack.physics_hz",
                "must be a whole multiple of stack.control_hz",
            ));
        }
        let substeps = s.substeps().max(1);
        let control_dt = s.control_dt();
        Ok(Params {
            dt: control_dt / substeps as f64,
            substeps,
            control_dt,
            torque_max: cfg.rover.torque_max_nm,
            no_load_speed: cfg.rover.motor_no_load_speed_rad_s,
            rolling: cfg.terrain.rolling_resistance,
            brake_gain: cfg.motor_driver.brake_gain,
            brake_hold: actuators::brake_hold(cfg),
            safe_state: cfg.motor_driver.safe_state,
            distance_limit: s.distance_m,
            duration_limit: s.duration_s,
            start_yaw: cfg.sim.start_yaw_deg.to_radians(),
            sensors: cfg.sensors.clone(),
        })
    }
}

/// The simulated rover on its terrain. The crate docs list the conventions it follows.
pub struct Simulator {
    world: PhysicsWorld,
    geom: Geometry,
    h: Handles,
    hook: WheelContactHook,
    terrain: Terrain,
    rover: Rover,
    p: Params,
    wheels: [WheelState; WHEELS],
    acc: Period,
    last: Period,
    rng: ChaCha8Rng,
    gyro_bias: DVec3,
    tick: u64,
    distance: f64,
    energy: f64,
    missed: u64,
    slip_total: [f64; WHEELS],
    /// Σ|slip| over the periods in which the wheel touched the ground.
    contact_slip_total: [f64; WHEELS],
    tick_pos: DVec3,
    /// The reference point at tick 0 and the horizontal start heading: progress is measured
    /// from one along the other.
    start: (DVec3, DVec3),
    /// Progress since tick 0 along the start heading (m).
    progress: f64,
    /// Where the run stands; latched once it is no longer running.
    end: RunEnd,
    /// What drove the wheels over the last period.
    actuation: Actuation,
    braking: bool,
    /// Per wheel, the joint angle a braked wheel is held at once it has stopped.
    brake_hold: [Option<f64>; WHEELS],
    /// Contacts found ahead of a step, when the analytic wheel–heightfield contacts are in use.
    prefetched: Option<Arc<Prefetched>>,
}

impl std::fmt::Debug for Simulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulator")
            .field("tick", &self.tick)
            .field("terrain", &self.terrain.kind)
            .field("distance_m", &self.distance)
            .finish_non_exhaustive()
    }
}

impl Simulator {
    /// Builds the terrain and the rover from the launch description, drops the rover at
    /// `sim.start_xy_m` heading `sim.start_yaw_deg` (world z up, yaw 0 along +x) and settles it
    /// for `sim.settle_s` (zero torque, brakes on). The tick counter then starts at 0.
    pub fn new(cfg: &LaunchConfig) -> Result<Self, SimError> {
        let terrain = Terrain::from_config(&cfg.terrain)?;
        Self::with_terrain(cfg, terrain)
    }

    /// As [`Simulator::new`] with an already built terrain (e.g. to reuse a parsed file).
    pub fn with_terrain(cfg: &LaunchConfig, terrain: Terrain) -> Result<Self, SimError> {
        check_start_on_terrain(cfg, &terrain)?;
        let p = Params::from_config(cfg)?;
        let r = cfg.rover.clone();
        let geom = Geometry::new(&r);
        let (mut world, prefetched) = world::physics_world(cfg, &terrain, p.dt);
        let (origin, q) = world::initial_pose(&terrain, &geom, cfg);
        let h = rover::build(&mut world, &r, &geom, origin, q, terrain.friction);
        let hook = world::wheel_contact_hook(cfg, &h, &geom, p.dt);
        let (rng, gyro_bias) = sensors::noise_source(cfg);
        let mut sim = Simulator {
            world,
            geom,
            h,
            hook,
            terrain,
            rover: r,
            p,
            wheels: [WheelState::default(); WHEELS],
            acc: Period::new(DVec3::ZERO),
            last: Period::new(DVec3::ZERO),
            rng,
            gyro_bias,
            tick: 0,
            distance: 0.0,
            energy: 0.0,
            missed: 0,
            slip_total: [0.0; WHEELS],
            contact_slip_total: [0.0; WHEELS],
            tick_pos: origin,
            start: (origin, DVec3::X),
            progress: 0.0,
            end: RunEnd::Running,
            actuation: Actuation::Settling,
            braking: false,
            brake_hold: [None; WHEELS],
            prefetched,
        };
        sim.settle(cfg.sim.settle_s);
        Ok(sim)
    }

    /// Ticks stepped since tick 0.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Simulated time since tick 0 (s).
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.p.control_dt
    }

    /// The terrain the rover drives on.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// The rover geometry used to build the world.
    pub fn geometry(&self) -> &Geometry {
        &self.geom
    }

    /// Physics step length (s).
    pub fn physics_dt(&self) -> f64 {
        self.p.dt
    }

    /// Physics steps per control period.
    pub fn substeps(&self) -> usize {
        self.p.substeps
    }

    /// Path length of the body reference point since tick 0 (m).
    pub fn distance_m(&self) -> f64 {
        self.distance
    }

    /// Progress since tick 0 along the start heading, horizontally (m): what
    /// `stack.distance_m` asks for.
    pub fn progress_m(&self) -> f64 {
        self.progress
    }

    /// Whether the main body box touches the terrain (high-centred).
    pub fn body_touches_ground(&self) -> bool {
        self.world
            .narrow_phase
            .contact_pairs_with(self.h.body_collider)
            .any(|p| {
                p.solver_manifolds()
                    .iter()
                    .any(|m| m.points.iter().any(|pt| pt.data.impulse > 0.0))
            })
    }

    /// Total mass of the simulated rover as rapier sees it (kg).
    pub fn total_mass(&self) -> f64 {
        self.h
            .links
            .iter()
            .chain(self.h.wheels.iter())
            .map(|&b| self.world.bodies[b].mass() as f64)
            .sum()
    }
}
