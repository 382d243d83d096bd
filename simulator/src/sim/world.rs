//! Building the rapier world (solver settings, terrain collider, wheel contact hook), the pose
//! the rover is dropped in, and settling it before tick 0.

use rapier3d::glamx::{DQuat, DVec3};
use rapier3d::prelude::*;
use rover_config::{LaunchConfig, SafeState};
use shm_types::WHEELS;
use std::sync::Arc;

use super::Simulator;
use super::actuators::Drive;
use crate::contact::WheelContactHook;
use crate::error::SimError;
use crate::math::{f3, quat_from_rpy};
use crate::rover::{G_BODY, G_TERRAIN, G_WHEEL, Geometry, Handles};
use crate::terrain::Terrain;
use crate::wheel_ground::Prefetched;

/// Clearance between the lowest wheel and the ground when the rover is dropped (m).
pub const DROP_CLEARANCE_M: f64 = 0.003;
/// Contact prediction distance (m): contacts closer than this enter the solver (speculatively).
/// rapier's default of 2 cm makes each wheel test many more terrain triangles for nothing at
/// rover speeds (a wheel moves 0.1 mm per physics step at 0.1 m/s).
pub const PREDICTION_M: f64 = 0.005;
pub use shm_types::GRAVITY;

/// The physics world with its solver settings and the terrain's collider, and the prefetch
/// cache of the analytic wheel–heightfield contacts when they are in use.
pub(super) fn physics_world(
    cfg: &LaunchConfig,
    terrain: &Terrain,
    dt: f64,
) -> (PhysicsWorld, Option<Arc<Prefetched>>) {
    let mut world = PhysicsWorld::new();
    let analytic = cfg.sim.wheel_contacts == rover_config::WheelContacts::Analytic;
    let prefetched = analytic.then(|| Arc::new(Prefetched::default()));
    if let Some(p) = &prefetched {
        world.narrow_phase =
            NarrowPhase::with_query_dispatcher(crate::wheel_ground::dispatcher(p.clone()));
    }
    world.gravity = Vector::new(0.0, 0.0, -GRAVITY as Real);
    let ip = &mut world.integration_parameters;
    // One physics step per control tick by default (100 Hz), so a step's contact and
    // constraint setup is paid once per tick. The substeps and passes are set by statics, not
    // by slip (the total slip S converges at far coarser settings): `rover validate-model`
    // poses must move < 1 mm in 2 s under the optimiser's torques (docs/PERFORMANCE.md).
    ip.dt = dt as Real;
    ip.num_solver_iterations = cfg.sim.solver_iterations.max(1) as usize;
    // Fresh contacts every step, for the tactile emulation.
    ip.contact_recycling = false;
    // One friction cone per contact point, so each point's friction impulse is exact.
    ip.friction_model = FrictionModel::Coulomb;
    ip.warmstart_joints = true;
    // Without friction in the bias pass, the joints' position corrections drag friction-locked
    // wheels: a braked rover at rest keeps lateral wheel preloads of 0.4–0.7 of its normal
    // force at friction 0.7, against 0.04 with it (`examples/settings.rs`).
    ip.friction_in_bias_pass = true;
    // No contact clustering: a wheel on a mesh or heightfield touches two to four triangles,
    // one manifold each, and clustering merges them into one solver manifold rebuilt every step
    // whose warm-start impulses are carried over by nearest point. At rest that carry-over
    // alternates between points from step to step, so the friction impulses holding the rover
    // laterally restart from the wrong split every other step: the body's lateral speed and
    // specific force flip sign each tick. Per-triangle manifolds keep their own warm start.
    ip.contact_clustering = false;
    ip.normalized_prediction_distance = PREDICTION_M as Real;
    ip.length_unit = 1.0;
    ip.num_internal_pgs_iterations = cfg.sim.pgs_iterations.max(1) as usize;
    ip.num_internal_stabilization_iterations = cfg.sim.stabilization_iterations.max(1) as usize;

    world.insert_collider(
        terrain.collider().collision_groups(InteractionGroups::new(
            G_TERRAIN,
            G_WHEEL | G_BODY,
            InteractionTestMode::And,
        )),
        None,
    );
    (world, prefetched)
}

/// The hook that makes the wheels' contacts exact and gives them the friction patches.
pub(super) fn wheel_contact_hook(
    cfg: &LaunchConfig,
    h: &Handles,
    geom: &Geometry,
    dt: f64,
) -> WheelContactHook {
    WheelContactHook {
        wheels: (0..WHEELS)
            .map(|i| (h.wheel_colliders[i], h.wheels[i], f3(geom.axle_dir[i])))
            .collect(),
        radius: geom.radius as Real,
        half_width: (0.5 * geom.width) as Real,
        patches: cfg.terrain.friction_patches.clone(),
        step_dt: dt as Real,
    }
}

impl Simulator {
    /// Settles the dropped rover for `settle_s` (zero torque, brakes on), then starts tick 0:
    /// counters from zero, the last settling period standing as the "previous tick" for the
    /// sensors (its slip and displacement are not part of the run).
    pub(super) fn settle(&mut self, settle_s: f64) {
        for i in 0..WHEELS {
            self.wheels[i].centre = self.wheel_centre(i);
        }
        let settle_periods = (settle_s / self.p.control_dt).round() as u64;
        for _ in 0..settle_periods {
            self.run_period(Drive::Safe(SafeState::Brake));
        }
        self.tick = 0;
        self.distance = 0.0;
        self.energy = 0.0;
        self.missed = 0;
        self.slip_total = [0.0; WHEELS];
        self.contact_slip_total = [0.0; WHEELS];
        self.last.slip = [0.0; WHEELS];
        self.last.disp = [0.0; WHEELS];
        for w in &mut self.wheels {
            w.angle = 0.0;
        }
        self.tick_pos = self.reference_point();
        let yaw = self.p.start_yaw;
        self.start = (self.tick_pos, DVec3::new(yaw.cos(), yaw.sin(), 0.0));
        self.progress = 0.0;
    }
}

/// Checks that the terrain covers the rover's start footprint (every wheel's tread at
/// `sim.start_xy_m`, heading `sim.start_yaw_deg`, in the nominal pose): a rover dropped partly
/// over nothing falls off before the run starts. The error names the terrain and both ranges.
pub fn check_start_on_terrain(cfg: &LaunchConfig, terrain: &Terrain) -> Result<(), SimError> {
    let Some(([x0, x1], [y0, y1])) = terrain.extent() else {
        return Ok(());
    };
    let g = Geometry::new(&cfg.rover);
    let qyaw = DQuat::from_rotation_z(cfg.sim.start_yaw_deg.to_radians());
    let [sx, sy] = cfg.sim.start_xy_m;
    let (fwd, left) = (qyaw * DVec3::X, qyaw * DVec3::Y);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for a in &g.axle {
        let c = DVec3::new(sx, sy, 0.0) + qyaw * DVec3::new(a.x, a.y, 0.0);
        for (f, l) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
            let p = c + fwd * (f * g.radius) + left * (l * 0.5 * g.width);
            lo = [lo[0].min(p.x), lo[1].min(p.y)];
            hi = [hi[0].max(p.x), hi[1].max(p.y)];
        }
    }
    if lo[0] >= x0 && hi[0] <= x1 && lo[1] >= y0 && hi[1] <= y1 {
        return Ok(());
    }
    Err(SimError::config(
        "sim.start_xy_m",
        format!(
            "{} covers x [{x0:.3}, {x1:.3}] m, y [{y0:.3}, {y1:.3}] m, but the rover's start \
             footprint needs x [{:.3}, {:.3}] m, y [{:.3}, {:.3}] m (start [{sx}, {sy}] m, \
             heading {}°): extend the terrain or move the start with sim.start_xy_m",
            terrain.describe(),
            lo[0],
            hi[0],
            lo[1],
            hi[1],
            cfg.sim.start_yaw_deg
        ),
    ))
}

/// Where the rover is dropped: at the configured xy and heading, tilted like the plane fitted
/// through the ground under its six wheels, the lowest wheel `DROP_CLEARANCE_M` above the ground.
pub(super) fn initial_pose(terrain: &Terrain, g: &Geometry, cfg: &LaunchConfig) -> (DVec3, DQuat) {
    let yaw = cfg.sim.start_yaw_deg.to_radians();
    let [sx, sy] = cfg.sim.start_xy_m;
    let qyaw = DQuat::from_rotation_z(yaw);
    let fwd = qyaw * DVec3::X;
    let left = qyaw * DVec3::Y;
    let r = g.radius;
    // Lowest centre height a wheel at `c` may have: its rim, z_c − √(R² − s²) at forward offset
    // s, must clear the ground everywhere under the tread (exact for planes: h + R/cos α).
    let clearance = |c: DVec3| {
        let mut z = f64::NEG_INFINITY;
        for k in -8..=8 {
            let s = r * k as f64 / 8.0;
            for b in [-0.5, 0.0, 0.5] {
                let p = c + fwd * s + left * (b * g.width);
                z = z.max(terrain.height(p.x, p.y) + (r * r - s * s).max(0.0).sqrt());
            }
        }
        z
    };
    let xy: Vec<DVec3> = g
        .axle
        .iter()
        .map(|a| DVec3::new(sx, sy, 0.0) + qyaw * DVec3::new(a.x, a.y, 0.0))
        .collect();
    let hs: Vec<f64> = xy.iter().map(|&c| terrain.height(c.x, c.y)).collect();
    // Least-squares plane z = c0 + gx·x + gy·y through the ground under the six wheels.
    let (gx, gy) = fit_plane(&xy, &hs);
    let pitch = (gx * fwd.x + gy * fwd.y).atan();
    let roll = (gx * left.x + gy * left.y).atan();
    let q = quat_from_rpy(roll, pitch, yaw);
    let mut z = f64::NEG_INFINITY;
    for a in &g.axle {
        let c = q * *a;
        z = z.max(clearance(DVec3::new(sx + c.x, sy + c.y, 0.0)) - c.z);
    }
    (DVec3::new(sx, sy, z + DROP_CLEARANCE_M), q)
}

/// The slopes (gx, gy) of the least-squares plane z = c0 + gx·x + gy·y through heights `h` at
/// points `p`; flat when the points do not span a plane.
fn fit_plane(p: &[DVec3], h: &[f64]) -> (f64, f64) {
    let n = p.len() as f64;
    let mx = p.iter().map(|q| q.x).sum::<f64>() / n;
    let my = p.iter().map(|q| q.y).sum::<f64>() / n;
    let mh = h.iter().sum::<f64>() / n;
    let (mut sxx, mut sxy, mut syy, mut sxh, mut syh) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (q, &z) in p.iter().zip(h) {
        let (dx, dy, dh) = (q.x - mx, q.y - my, z - mh);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
        sxh += dx * dh;
        syh += dy * dh;
    }
    let det = sxx * syy - sxy * sxy;
    if det.abs() < 1e-12 {
        return (0.0, 0.0);
    }
    ((syy * sxh - sxy * syh) / det, (sxx * syh - sxy * sxh) / det)
}
