//! The articulated rover in rapier: main body, spring-suspended fork, two passive bogies and six
//! cylinder wheels, all from `rover_config::Rover`.
//!
//! Every rigid body is created with the body frame's orientation, so each link's local axes are
//! the body axes in the nominal pose. Link origins: the body at the body reference point, the fork
//! and the bogies at their pivots, each wheel at its axle centre. Joints are rapier impulse
//! revolute joints about body y (fork, bogies; with the configured limits) and about the wheel
//! axle (wheels, free). Link masses without a collider (fork, bogies, steering mechanisms) are
//! additional mass properties; only the wheels and the main body box collide, and only with the
//! terrain.

use rapier3d::glamx::{DQuat, DVec3};
use rapier3d::prelude::*;
use rover_config::Rover;
use shm_types::{WHEELS, Wheel};

use crate::math::{f3, fq};

/// Collision group of the terrain.
pub(crate) const G_TERRAIN: Group = Group::GROUP_1;
/// Collision group of the wheels.
pub(crate) const G_WHEEL: Group = Group::GROUP_2;
/// Collision group of the main body box.
pub(crate) const G_BODY: Group = Group::GROUP_3;

/// A rigid link of the rover.
///
/// The fork's and the bogies' link angles (φ, β) are relative to the body, positive with the
/// link's front wheel up: a bogie's axle is at pivot + rot_up(β, nominal − pivot)
/// ([`crate::math::rot_up`]), the fork's likewise with φ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// Main body (carries the rear wheel and the rear steering mechanism).
    Body = 0,
    /// Front fork (carries the front wheel and the front steering mechanism).
    Fork = 1,
    /// Left bogie.
    LeftBogie = 2,
    /// Right bogie.
    RightBogie = 3,
}

/// Number of links.
pub const LINKS: usize = 4;

/// Rover geometry in the body frame (nominal pose), derived once from the launch file.
///
/// Body frame: x forward, y left, z up; its origin, the body reference point, midway between
/// the front and rear axles at axle height in the nominal pose. The bogie axles are nominally
/// at the pivot's x ± half the wheel spacing, z = 0; the front axle is at φ = 0.
#[derive(Debug, Clone)]
pub struct Geometry {
    /// Wheel radius.
    pub radius: f64,
    /// Wheel width.
    pub width: f64,
    /// Axle centres in the nominal pose.
    pub axle: [DVec3; WHEELS],
    /// The link carrying each wheel.
    pub carrier: [Link; WHEELS],
    /// Link origins (pivots) in the body frame: body, fork pivot, left and right bogie pivots.
    pub link_origin: [DVec3; LINKS],
    /// Axle direction of each wheel in its carrier's frame (+y turned by the steering angle).
    pub axle_dir: [DVec3; WHEELS],
    /// Steering angle of each wheel (front and rear: `rover.steering_deg`; bogie wheels 0).
    pub steer: [f64; WHEELS],
    /// Wheel moment of inertia about its axle.
    pub wheel_inertia: f64,
}

impl Geometry {
    /// Derives the geometry from the configuration.
    pub fn new(r: &Rover) -> Self {
        let v = |a: [f64; 3]| DVec3::new(a[0], a[1], a[2]);
        let pl = v(r.bogie_pivot_m);
        let pr = DVec3::new(pl.x, -pl.y, pl.z);
        let half = 0.5 * r.bogie_wheel_spacing_m;
        let mut axle = [DVec3::ZERO; WHEELS];
        axle[Wheel::Front.index()] = v(r.front_axle_m);
        axle[Wheel::LeftFront.index()] = DVec3::new(pl.x + half, pl.y, 0.0);
        axle[Wheel::LeftRear.index()] = DVec3::new(pl.x - half, pl.y, 0.0);
        axle[Wheel::RightFront.index()] = DVec3::new(pr.x + half, pr.y, 0.0);
        axle[Wheel::RightRear.index()] = DVec3::new(pr.x - half, pr.y, 0.0);
        axle[Wheel::Rear.index()] = v(r.rear_axle_m);
        let carrier = [
            Link::Fork,
            Link::LeftBogie,
            Link::LeftBogie,
            Link::RightBogie,
            Link::RightBogie,
            Link::Body,
        ];
        let s = r.steering_deg.to_radians();
        let steer = [s, 0.0, 0.0, 0.0, 0.0, s];
        let axle_dir = steer.map(|a| DQuat::from_rotation_z(a) * DVec3::Y);
        let radius = r.wheel_radius();
        Geometry {
            radius,
            width: r.wheel_width_m,
            axle,
            carrier,
            link_origin: [DVec3::ZERO, v(r.fork_pivot_m), pl, pr],
            axle_dir,
            steer,
            wheel_inertia: r.wheel_inertia(),
        }
    }
}

/// Handles of the rover's rapier objects.
#[derive(Debug, Clone)]
pub(crate) struct Handles {
    pub links: [RigidBodyHandle; LINKS],
    pub wheels: [RigidBodyHandle; WHEELS],
    pub wheel_colliders: [ColliderHandle; WHEELS],
    pub wheel_joints: [ImpulseJointHandle; WHEELS],
    pub body_collider: ColliderHandle,
}

fn box_inertia(m: f64, size: DVec3) -> Vector {
    f3(DVec3::new(
        m / 12.0 * (size.y * size.y + size.z * size.z),
        m / 12.0 * (size.x * size.x + size.z * size.z),
        m / 12.0 * (size.x * size.x + size.y * size.y),
    ))
}

/// A small lumped mass (a 4 cm cube) at `at`.
fn lump(m: f64, at: DVec3) -> MassProperties {
    MassProperties::new(f3(at), m as Real, box_inertia(m, DVec3::splat(0.04)))
}

fn dynamic(pose: Pose) -> RigidBodyBuilder {
    RigidBodyBuilder::dynamic().pose(pose).can_sleep(false)
}

/// Builds the rover into `world` with its body reference point at `origin` and orientation `q`
/// (world from body), all joints at their nominal (zero) angles.
pub(crate) fn build(
    world: &mut PhysicsWorld,
    r: &Rover,
    g: &Geometry,
    origin: DVec3,
    q: DQuat,
    friction: f64,
) -> Handles {
    let at = |p: DVec3| Pose::from_parts(f3(origin + q * p), fq(q));

    // Main body: collision box with the body mass, rear steering mass as a lump.
    let com = DVec3::new(r.body_com_m[0], r.body_com_m[1], r.body_com_m[2]);
    let size = DVec3::new(r.body_size_m[0], r.body_size_m[1], r.body_size_m[2]);
    let rear_steer = g.axle[Wheel::Rear.index()] + DVec3::Z * r.steering_height_m;
    let body = world.insert_body(
        dynamic(at(DVec3::ZERO)).additional_mass_properties(lump(r.steering_mass_kg, rear_steer)),
    );
    let body_collider = world.insert_collider(
        ColliderBuilder::cuboid(
            (0.5 * size.x) as Real,
            (0.5 * size.y) as Real,
            (0.5 * size.z) as Real,
        )
        .translation(f3(com))
        .mass(r.body_mass_kg as Real)
        .friction(friction as Real)
        .collision_groups(InteractionGroups::new(
            G_BODY,
            G_TERRAIN,
            InteractionTestMode::And,
        )),
        Some(body),
    );

    // Fork: link mass midway between pivot and axle, front steering mass above the axle.
    let fork_origin = g.link_origin[Link::Fork as usize];
    let fa = g.axle[Wheel::Front.index()] - fork_origin;
    let fork_link = MassProperties::new(
        f3(0.5 * fa),
        r.fork_link_mass_kg as Real,
        box_inertia(
            r.fork_link_mass_kg,
            DVec3::new(fa.x.abs() + 0.02, 0.03, fa.z.abs() + 0.02),
        ),
    );
    let fork_mass = fork_link + lump(r.steering_mass_kg, fa + DVec3::Z * r.steering_height_m);
    let fork = world.insert_body(dynamic(at(fork_origin)).additional_mass_properties(fork_mass));

    // Bogies: link mass between the pivot and the axle line.
    let bogie_mass = |pivot: DVec3| {
        MassProperties::new(
            f3(DVec3::new(0.0, 0.0, -0.5 * pivot.z)),
            r.bogie_link_mass_kg as Real,
            box_inertia(
                r.bogie_link_mass_kg,
                DVec3::new(r.bogie_wheel_spacing_m + 0.02, 0.02, pivot.z.abs() + 0.02),
            ),
        )
    };
    let pl = g.link_origin[Link::LeftBogie as usize];
    let pr = g.link_origin[Link::RightBogie as usize];
    let left = world.insert_body(dynamic(at(pl)).additional_mass_properties(bogie_mass(pl)));
    let right = world.insert_body(dynamic(at(pr)).additional_mass_properties(bogie_mass(pr)));
    let links = [body, fork, left, right];

    // Impulse joints, warm-started: in a scene of the rover's size they cost about half as much
    // as rapier's multibody joints.
    let deg = |d: f64| d.to_radians() as Real;
    // Rapier's revolute angle is the rotation of the child about +y; the rover's link angles are
    // "front wheel up positive", a rotation about −y: the limits flip.
    let fork_joint = RevoluteJointBuilder::new(Vector::Y)
        .local_anchor1(f3(fork_origin))
        .local_anchor2(Vector::ZERO)
        .limits([deg(-r.fork_limits_deg[1]), deg(-r.fork_limits_deg[0])])
        .contacts_enabled(false);
    world.impulse_joints.insert(body, fork, fork_joint, true);
    for (b, p) in [(left, pl), (right, pr)] {
        let j = RevoluteJointBuilder::new(Vector::Y)
            .local_anchor1(f3(p))
            .local_anchor2(Vector::ZERO)
            .limits([deg(-r.bogie_limit_deg), deg(r.bogie_limit_deg)])
            .contacts_enabled(false);
        world.impulse_joints.insert(body, b, j, true);
    }

    // Wheels: cylinders (axis along local y, turned by the steering angle), free revolute joints
    // (a velocity motor is added only while the actuator watchdog brakes: a motor adds a row to
    // every solver pass; rapier 0.36 solves a rover's joints one at a time either way, as it
    // batches joints into SIMD lanes only in colours of 64 or more).
    let mut wheels = [body; WHEELS];
    let mut wheel_colliders = [body_collider; WHEELS];
    let mut wheel_joints = [ImpulseJointHandle::invalid(); WHEELS];
    for w in Wheel::ALL {
        let i = w.index();
        let wb = world.insert_body(dynamic(at(g.axle[i])).allow_fast_rotation(true));
        let col = ColliderBuilder::cylinder((0.5 * g.width) as Real, g.radius as Real)
            .rotation(f3(DVec3::Z * g.steer[i]))
            .mass(r.wheel_mass_kg as Real)
            .friction(friction as Real)
            .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
            .collision_groups(InteractionGroups::new(
                G_WHEEL,
                G_TERRAIN,
                InteractionTestMode::And,
            ));
        wheel_colliders[i] = world.insert_collider(col, Some(wb));
        let carrier = links[g.carrier[i] as usize];
        let anchor = g.axle[i] - g.link_origin[g.carrier[i] as usize];
        let j = RevoluteJointBuilder::new(f3(g.axle_dir[i]))
            .local_anchor1(f3(anchor))
            .local_anchor2(Vector::ZERO)
            .contacts_enabled(false);
        wheel_joints[i] = world.impulse_joints.insert(carrier, wb, j, true);
        wheels[i] = wb;
    }
    Handles {
        links,
        wheels,
        wheel_colliders,
        wheel_joints,
        body_collider,
    }
}
