//! Wheel–ground contact forces from rapier's solver contacts after a step, and the tactile
//! arrays' share of them.

use rapier3d::glamx::{DVec3, Vec3};
use rapier3d::prelude::*;
use shm_types::TACTILE_SENSORS;

use crate::math::d3;

/// Half-width of the tactile kernel, in sensor spacings.
pub const KERNEL_HALF_WIDTH: f64 = 1.0;

/// The axes of one wheel (world coordinates): its axle, and the forward/up directions of the
/// wheel plane relative to the body (`f`, `u`) and to its carrier (`fc`, `uc`).
#[derive(Debug, Clone, Copy)]
pub struct Axes {
    /// Axle direction (the wheel's +y).
    pub axle: DVec3,
    /// Body-relative forward direction in the wheel plane.
    pub f: DVec3,
    /// Body-relative up direction in the wheel plane.
    pub u: DVec3,
    /// Carrier-relative forward direction.
    pub fc: DVec3,
    /// Carrier-relative up direction.
    pub uc: DVec3,
}

/// What one wheel's contacts did during one physics step.
#[derive(Debug, Clone, Copy, Default)]
pub struct WheelContact {
    /// Total contact force on the wheel (world, N).
    pub force: DVec3,
    /// Σ w·(sin γ, cos γ) over the points, γ relative to the body, w the in-plane normal force.
    pub radial: [f64; 2],
    /// Σ w: zero when the wheel touched nothing.
    pub weight: f64,
}

/// rapier's friction basis: `tangent1 = orthonormal_vector(dir1)` (Pixar's branchless basis),
/// `tangent2 = dir1 × tangent1`, computed in f32 exactly as the solver does.
fn friction_basis(dir1: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(dir1.z);
    let a = -1.0 / (sign + dir1.z);
    let b = dir1.x * dir1.y * a;
    let t1 = Vec3::new(b, sign + dir1.y * dir1.y * a, -dir1.y);
    (t1, dir1.cross(t1))
}

/// Adds `load` at angle `gamma` (rad, from straight down, positive towards the front) to the
/// 16 sensors at angles 2πj/16, with the triangular kernel.
///
/// A rigid cylinder touches the ground at a few points, whereas the real tyre compresses over a
/// patch. Each point's normal force is spread over the sensors with a triangular kernel of
/// half-width one sensor spacing (22.5°: the patch of a tyre compressed by about 3 mm,
/// √(2Rδ) ≈ 21 mm ≈ ±16° of arc), normalised so the sensors of a wheel share exactly its load;
/// the weighted circular mean of the 16 sensor angles then reproduces the point's angle within
/// 0.06° (linear interpolation between the two nearest sensors).
pub fn spread(sectors: &mut [f64; TACTILE_SENSORS], gamma: f64, load: f64) {
    let n = TACTILE_SENSORS as f64;
    let u = gamma.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU * n;
    let base = u.floor() as i64;
    let h = KERNEL_HALF_WIDTH;
    for k in (base - h as i64 + 1)..=(base + h as i64) {
        let w = (1.0 - (u - k as f64).abs() / h).max(0.0) / h;
        if w > 0.0 {
            sectors[k.rem_euclid(TACTILE_SENSORS as i64) as usize] += w * load;
        }
    }
}

/// Measures one wheel's contacts after a physics step; the tactile loads (N·s over the step) are
/// added to `sectors`.
///
/// Every solver contact of a wheel carries the normal impulse and the two friction impulses the
/// solver applied over the step (Coulomb friction model: one friction constraint per point, in
/// the basis rapier builds from the contact normal). Dividing by the step gives forces; their
/// sum is the wheel's contact force. The contact angle of a point is where it sits around the
/// axle, and the wheel's contact angle is the circular mean of its points' angles weighted by
/// their normal forces.
pub fn measure_wheel(
    world: &PhysicsWorld,
    collider: ColliderHandle,
    centre: DVec3,
    ax: &Axes,
    dt: f64,
    sectors: &mut [f64; TACTILE_SENSORS],
) -> WheelContact {
    let mut out = WheelContact::default();
    for pair in world.narrow_phase.contact_pairs_with(collider) {
        let sign: f64 = if pair.collider1 == collider {
            1.0
        } else {
            -1.0
        };
        for m in pair.solver_manifolds() {
            let dir1 = -m.data.normal;
            let (t1, t2) = friction_basis(dir1);
            for sc in &m.data.solver_contacts {
                let idx = sc.contact_indices()[0] as usize;
                let Some(pt) = m.points.get(idx) else {
                    continue;
                };
                let d = pt.data;
                if d.impulse <= 0.0 && d.tangent_impulse.x == 0.0 && d.tangent_impulse.y == 0.0 {
                    continue;
                }
                let imp = dir1 * d.impulse + t1 * d.tangent_impulse.x + t2 * d.tangent_impulse.y;
                out.force += d3(imp) * (sign / dt);
                let fnorm = d.impulse as f64 / dt;
                if fnorm <= 0.0 {
                    continue;
                }
                // The ground-side point: it does not move with the wheel after the step.
                let (p1, p2) = m.data.solver_contact_world_points(sc, &world.bodies);
                let r = d3(if sign > 0.0 { p2 } else { p1 }) - centre;
                // Only the in-plane part of the normal loads the tyre radially.
                let n_wheel = d3(dir1) * sign;
                let inplane = (1.0 - n_wheel.dot(ax.axle).powi(2)).max(0.0).sqrt();
                let w = fnorm * inplane;
                let g = r.dot(ax.f).atan2(-r.dot(ax.u));
                out.radial[0] += w * g.sin();
                out.radial[1] += w * g.cos();
                out.weight += w;
                let gc = r.dot(ax.fc).atan2(-r.dot(ax.uc));
                spread(sectors, gc, w * dt);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean_angle(s: &[f64; TACTILE_SENSORS]) -> f64 {
        let (mut a, mut b) = (0.0, 0.0);
        for (j, &w) in s.iter().enumerate() {
            let th = std::f64::consts::TAU * j as f64 / TACTILE_SENSORS as f64;
            a += w * th.sin();
            b += w * th.cos();
        }
        a.atan2(b)
    }

    #[test]
    fn kernel_keeps_the_load_and_the_angle() {
        for k in 0..720 {
            let g = (k as f64 * 0.5 - 180.0).to_radians();
            let mut s = [0.0; TACTILE_SENSORS];
            spread(&mut s, g, 10.0);
            let sum: f64 = s.iter().sum();
            assert!((sum - 10.0).abs() < 1e-9);
            let e = crate::math::wrap_pi(mean_angle(&s) - g).to_degrees();
            assert!(e.abs() < 0.06, "angle {g}: error {e}°");
            assert!(s.iter().filter(|&&x| x > 0.0).count() <= 2);
        }
    }

    #[test]
    fn friction_basis_is_orthonormal() {
        for v in [
            Vec3::Z,
            -Vec3::Z,
            Vec3::new(0.3, -0.2, 0.9).normalize(),
            Vec3::X,
        ] {
            let (a, b) = friction_basis(v);
            assert!(a.dot(v).abs() < 1e-6 && b.dot(v).abs() < 1e-6 && a.dot(b).abs() < 1e-6);
            assert!((a.length() - 1.0).abs() < 1e-6 && (b.length() - 1.0).abs() < 1e-6);
        }
    }
}

#[cfg(test)]
mod physics_tests {
    use super::*;
    use crate::math::f3;

    /// A box pushed sideways on the ground: the measured contact force must balance weight and push.
    fn pushed_box(push: DVec3, cyl: bool) -> DVec3 {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -crate::sim::GRAVITY as Real);
        world.integration_parameters.dt = 0.001;
        world.integration_parameters.contact_recycling = false;
        world.integration_parameters.friction_model = FrictionModel::Coulomb;
        world.insert_collider(
            ColliderBuilder::cuboid(10.0, 10.0, 0.5)
                .translation(Vector::new(0.0, 0.0, -0.5))
                .friction(0.7),
            None,
        );
        let shape = if cyl {
            ColliderBuilder::cylinder(0.025, 0.075)
        } else {
            ColliderBuilder::cuboid(0.1, 0.1, 0.1)
        };
        let z = if cyl { 0.075 } else { 0.1 };
        let (b, c) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, 0.0, z))
                .can_sleep(false),
            shape.mass(2.0).friction(0.7),
        );
        let ax = Axes {
            axle: DVec3::Y,
            f: DVec3::X,
            u: DVec3::Z,
            fc: DVec3::X,
            uc: DVec3::Z,
        };
        let mut f = DVec3::ZERO;
        let mut s = [0.0; TACTILE_SENSORS];
        for k in 0..600 {
            let rb = &mut world.bodies[b];
            rb.reset_forces(false);
            rb.add_force(f3(push), true);
            if cyl {
                // Keep a wheel from rolling: lock its spin with a counter-torque of friction × R.
                rb.lock_rotations(true, true);
            }
            world.step();
            if k >= 500 {
                let centre = d3(world.bodies[b].translation());
                f += measure_wheel(&world, c, centre, &ax, 0.001, &mut s).force / 100.0;
            }
        }
        f
    }

    #[test]
    fn measured_contact_force_balances_the_loads() {
        for cyl in [false, true] {
            for push in [
                DVec3::new(5.0, 0.0, 0.0),
                DVec3::new(0.0, -4.0, 0.0),
                DVec3::new(3.0, 2.0, 0.0),
            ] {
                let f = pushed_box(push, cyl);
                let want = DVec3::new(-push.x, -push.y, 2.0 * crate::sim::GRAVITY);
                assert!(
                    (f - want).length() < 0.05,
                    "cyl {cyl} push {push}: measured {f}, want {want}"
                );
            }
        }
    }
}
