//! The solver-contact hook of the wheels: exact rim contacts in place of parry's, the friction
//! patches, and speculative contacts kept out of the solver until they can close.

use rapier3d::glamx::Vec3;
use rapier3d::prelude::*;

use crate::sim::GRAVITY;

/// The wheels' solver-contact hook: per manifold, the friction of the patch under it, the
/// speculative contacts that cannot close left out, and parry's face contacts made exact.
///
/// parry finds cylinder contacts by GJK/EPA on the cylinder's support map: the contact normal
/// of a face contact comes from the ground's face and is exact, but the contact *points* on the
/// curved rim are off by up to ~0.5° of arc. The solver uses those points as lever arms, so a
/// wheel at rest on a plane would feel a spurious torque of N·R·sin(0.5°) (comparable to its
/// rolling resistance) and creep. On meshes, half-spaces, boxes and the grid spots left to
/// parry, the hook therefore rebuilds each face contact from the wheel's exact geometry: the
/// wheel point is the rim point whose outward normal opposes the exact face normal. Contacts on
/// a terrain edge or vertex (a step corner) and on the wheel's flat sides keep parry's; those
/// of [`crate::wheel_ground`] are exact already.
#[derive(Debug, Clone, Default)]
pub struct WheelContactHook {
    /// Wheel collider, its body, and its axle in the body's local frame.
    pub wheels: Vec<(ColliderHandle, RigidBodyHandle, Vec3)>,
    /// Wheel radius.
    pub radius: Real,
    /// Half the wheel width.
    pub half_width: Real,
    /// Ground rectangles with their own friction (`terrain.friction_patches`), first match wins.
    pub patches: Vec<rover_config::FrictionPatch>,
    /// The physics step (s): a speculative contact that cannot close within it is left out.
    pub step_dt: Real,
}

/// Margin of a speculative contact kept in the solver beyond what the wheel can close in one
/// step (m).
pub const SPECULATIVE_MARGIN_M: Real = 0.001;

fn perp(v: Vec3, a: Vec3) -> Option<Vec3> {
    let p = v - a * v.dot(a);
    let l = p.length();
    (l > 1e-6).then(|| p / l)
}

/// A contact normal within this angle of a ground face's normal is a contact with that face.
pub const FACE_SNAP_RAD: f32 = 0.05;
/// A rim point counts as over a terrain triangle when within this distance of it (m).
pub const FACE_MARGIN_M: f32 = 0.002;

/// The ground face a wheel contact lies on.
struct Face {
    /// Outward unit normal.
    normal: Vec3,
    /// A point of its plane.
    point: Vec3,
    /// Its corners, for a triangle (boxes and half-spaces are unbounded here).
    triangle: Option<[Vec3; 3]>,
}

/// Whether `p` (on the triangle's plane) lies inside the triangle grown by `margin`.
fn inside(tri: &[Vec3; 3], n: Vec3, p: Vec3, margin: f32) -> bool {
    (0..3).all(|k| {
        let (a, b) = (tri[k], tri[(k + 1) % 3]);
        let e = b - a;
        let out = e.cross(n).normalize_or_zero();
        // `out` points away from the triangle for a counter-clockwise winding about n; accept
        // either winding by testing against the third corner.
        let c = tri[(k + 2) % 3];
        let s = if (c - a).dot(out) > 0.0 { -1.0 } else { 1.0 };
        (p - a).dot(out) * s <= margin
    })
}

impl WheelContactHook {
    /// The exact plane (outward normal, a point on it) of the ground face the manifold touches,
    /// if its normal is within [`FACE_SNAP_RAD`] of that face's (boxes: the closest of their six
    /// faces; heightfields: the touched triangle); `None` for a contact on an edge or a vertex
    /// of the terrain.
    fn face_plane(
        &self,
        ctx: &ContactModificationContext,
        ground: ColliderHandle,
        subshape: u32,
        n_ground_up: Vec3,
    ) -> Option<Face> {
        let col = ctx.colliders.get(ground)?;
        let pose = col.position();
        let tri = if let Some(hf) = col.shape().as_heightfield() {
            hf.triangle_at_id(subshape)
        } else {
            col.shape().as_trimesh().map(|tm| tm.triangle(subshape))
        };
        let (n, p, tri) = if let Some(tri) = tri {
            let n = pose.rotation * tri.normal()?;
            let n = if n.dot(n_ground_up) < 0.0 { -n } else { n };
            let w = [tri.a, tri.b, tri.c].map(|v| pose.transform_point(v));
            (n, w[0], Some(w))
        } else if let Some(cub) = col.shape().as_cuboid() {
            let l = pose.rotation.inverse() * n_ground_up;
            let he = cub.half_extents;
            let (ax, ay, az) = (l.x.abs(), l.y.abs(), l.z.abs());
            let local = if ax >= ay && ax >= az {
                Vec3::X * l.x.signum() * he.x
            } else if ay >= az {
                Vec3::Y * l.y.signum() * he.y
            } else {
                Vec3::Z * l.z.signum() * he.z
            };
            (
                pose.rotation * local.normalize(),
                pose.transform_point(local),
                None,
            )
        } else if let Some(hs) = col.shape().as_halfspace() {
            (pose.rotation * hs.normal, pose.translation, None)
        } else {
            return None;
        };
        (n.dot(n_ground_up) > FACE_SNAP_RAD.cos()).then_some(Face {
            normal: n,
            point: p,
            triangle: tri,
        })
    }

    /// Sets the manifold's friction to that of the patch under its contacts (their mean ground
    /// point), if any patch holds it.
    fn apply_patch_friction(&self, ctx: &mut ContactModificationContext, wheel_is_1: bool) {
        if self.patches.is_empty() {
            return;
        }
        let Some(m) = ctx.rigid_mut() else {
            return;
        };
        let n = m.solver_contacts.len();
        if n == 0 {
            return;
        }
        let sum = m
            .solver_contacts
            .iter()
            .map(|sc| if wheel_is_1 { sc.anchor2 } else { sc.anchor1 })
            .fold(Vec3::ZERO, |a, p| a + p);
        let p = sum / n as Real;
        let (x, y) = (f64::from(p.x), f64::from(p.y));
        if let Some(patch) = self.patches.iter().find(|r| r.contains(x, y)) {
            *m.friction = patch.friction as Real;
        }
    }

    /// Leaves out of the solver the speculative contacts (a gap within the prediction distance)
    /// that cannot close within this step: gap > twice the wheel's approach speed at the point
    /// times the step, plus gravity's fall over it, plus [`SPECULATIVE_MARGIN_M`]. Each distinct
    /// normal is its own solver constraint, as dear as a touching one; on type 2 about half of a
    /// wheel's contact normals are such gaps, and leaving them out makes a step 6–10% cheaper.
    /// Contacts that stay out are kept by the narrow phase and rejoin the solver once the gap can
    /// close.
    fn cull_speculative(
        &self,
        ctx: &mut ContactModificationContext,
        body: RigidBodyHandle,
        wheel_is_1: bool,
    ) {
        let Some(rb) = ctx.bodies.get(body) else {
            return;
        };
        let (v, w, com) = (rb.linvel(), rb.angvel(), rb.center_of_mass());
        let Some(m) = ctx.rigid_mut() else {
            return;
        };
        let dt = self.step_dt;
        let fall = GRAVITY as Real * dt * dt + SPECULATIVE_MARGIN_M;
        let n_w2g = if wheel_is_1 { *m.normal } else { -*m.normal };
        m.solver_contacts.retain(|sc| {
            let p = if wheel_is_1 { sc.anchor1 } else { sc.anchor2 };
            let approach = (v + w.cross(p - com)).dot(n_w2g).max(0.0);
            sc.dist <= 2.0 * approach * dt + fall
        });
    }
}

impl PhysicsHooks for WheelContactHook {
    fn modify_solver_contacts(&self, ctx: &mut ContactModificationContext) {
        let (wheel_is_1, body, axle_local) = match self
            .wheels
            .iter()
            .find(|w| w.0 == ctx.collider1 || w.0 == ctx.collider2)
        {
            Some(&(c, b, a)) => (c == ctx.collider1, b, a),
            None => return,
        };
        let ground = if wheel_is_1 {
            ctx.collider2
        } else {
            ctx.collider1
        };
        self.apply_patch_friction(ctx, wheel_is_1);
        self.cull_speculative(ctx, body, wheel_is_1);
        // Contacts from [`crate::wheel_ground`] are exact already.
        if ctx
            .rigid()
            .is_some_and(|m| m.manifold.data.user_data == crate::wheel_ground::EXACT_CONTACTS)
        {
            return;
        }
        let Some(rb) = ctx.bodies.get(body) else {
            return;
        };
        let centre = rb.translation();
        let a = *rb.rotation() * axle_local;
        let (normal, subshape) = match ctx.rigid() {
            Some(m) => (
                *m.normal,
                if wheel_is_1 {
                    m.manifold.subshape2
                } else {
                    m.manifold.subshape1
                },
            ),
            None => return,
        };
        // Outward normal of the wheel towards the ground.
        let n_w2g = if wheel_is_1 { normal } else { -normal };
        if n_w2g.dot(a).abs() > 0.7 {
            return; // The wheel's flat side: leave parry's contact alone.
        }
        // Edges and vertices of the terrain (step corners) keep parry's contact.
        let Some(face) = self.face_plane(ctx, ground, subshape, -n_w2g) else {
            return;
        };
        let (p0, n) = (face.point, -face.normal);
        let Some(rad) = perp(n, a) else {
            return;
        };
        let (r, h) = (self.radius, self.half_width);
        // A rim point that would touch the face's plane outside the triangle means the wheel
        // really touches one of its edges: keep parry's contact.
        if let (Some(tri), Some(m)) = (face.triangle, ctx.rigid()) {
            let over = m.solver_contacts.iter().all(|sc| {
                let pg = if wheel_is_1 { sc.anchor2 } else { sc.anchor1 };
                let t = (pg - centre).dot(a).clamp(-h, h);
                let pw = centre + rad * r + a * t;
                let on_plane = pw + n * (p0 - pw).dot(n);
                inside(&tri, face.normal, on_plane, FACE_MARGIN_M)
            });
            if !over {
                return;
            }
        }
        let Some(m) = ctx.rigid_mut() else {
            return;
        };
        // The rim line touching the face: each contact keeps its place across the tread.
        for sc in m.solver_contacts.iter_mut() {
            let pg = if wheel_is_1 { sc.anchor2 } else { sc.anchor1 };
            let t = (pg - centre).dot(a).clamp(-h, h);
            let pw = centre + rad * r + a * t;
            let dist = (p0 - pw).dot(n);
            let pg2 = pw + n * dist;
            if wheel_is_1 {
                sc.anchor1 = pw;
                sc.anchor2 = pg2;
            } else {
                sc.anchor1 = pg2;
                sc.anchor2 = pw;
            }
            sc.dist = dist;
        }
        *m.normal = if wheel_is_1 { n } else { -n };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Solver contacts of a wheel released with its rim `gap` above flat ground, moving down at
    /// `sink` m/s, after one 10 ms step (prediction distance 5 mm).
    fn solver_contacts_after_one_step(gap: Real, sink: Real) -> usize {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -crate::sim::GRAVITY as Real);
        world.integration_parameters.dt = 0.01;
        world.integration_parameters.contact_recycling = false;
        world.integration_parameters.normalized_prediction_distance = 0.005;
        world.insert_collider(
            ColliderBuilder::new(SharedShape::halfspace(Vector::Z)),
            None,
        );
        let (b, c) = world.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, 0.0, 0.075 + gap))
                .linvel(Vector::new(0.0, 0.0, -sink))
                .can_sleep(false),
            ColliderBuilder::cylinder(0.025, 0.075)
                .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS),
        );
        let hook = WheelContactHook {
            wheels: vec![(c, b, Vec3::Y)],
            radius: 0.075,
            half_width: 0.025,
            step_dt: 0.01,
            ..Default::default()
        };
        world.step_with_events(&hook, &());
        world
            .narrow_phase
            .contact_pairs_with(c)
            .flat_map(|p| p.solver_manifolds().iter())
            .map(|m| m.data.solver_contacts.len())
            .sum()
    }

    #[test]
    fn speculative_contacts_stay_out_of_the_solver_until_their_gap_can_close() {
        // At rest a 3 mm gap cannot close in 10 ms (gravity: 1 mm, margin 1 mm); a 1 mm gap can.
        assert_eq!(solver_contacts_after_one_step(0.003, 0.0), 0);
        assert_eq!(solver_contacts_after_one_step(0.001, 0.0), 2);
        // Sinking at 0.2 m/s the wheel can cover 4 mm in the step: the 3 mm gap stays in.
        assert_eq!(solver_contacts_after_one_step(0.003, 0.2), 2);
    }
}
