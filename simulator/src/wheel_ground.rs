//! Analytic wheel–heightfield contacts, in place of parry's GJK against every triangle.
//!
//! parry finds cylinder–heightfield contacts by running GJK/EPA between the wheel and each
//! triangle under it (~70 triangles per wheel on a 2 cm grid): 70% of a 0.7 ms type-2 physics
//! step. The wheel is a cylinder and the ground a triangulated height grid, so the contacts have
//! closed forms (all six wheels ≈ 45 µs per step):
//! - **Faces**: for a triangle with upward normal n, the wheel's lowest points along n form the
//!   rim line `c − R·u + t·a`, t ∈ [−w/2, w/2] (u: n projected off the axle a). That line clipped
//!   to the triangle's prism gives up to two contact points, exact on the rim with the exact face
//!   normal and distance.
//! - **Edges**: a grid edge that is convex towards the wheel (both triangles' far corners below it
//!   along the normal) touches the rim at its point closest to the axle, with the radial
//!   normal; an edge along the axle touches across the tread (two points).
//! - **Vertices**: a grid vertex strictly above all its neighbours along the direction to its
//!   closest wheel point (the tip of a bump, a step's corner) touches with that direction.
//!
//! Faces, edges and vertices split the directions between them (a flat patch yields face
//! contacts only), so no contact is found twice. Contacts with the wheel's flat sides come only
//! from vertices. Grids with removed or zigzag cells are left to parry.
//!
//! These cases do not cover every way a grid can cut into a wheel: a step's corner inside the
//! rim's edge that is no summit, or a step's wall against a flat side, touch through no face,
//! convex edge or summit. So every step checks that each grid vertex and edge lying more than
//! [`UNCOVERED_DEPTH_M`] inside the wheel is reached, as deep, by a contact found at one of
//! its faces, edges or itself; if one is not, that wheel's contacts are parry's, warm-started
//! from parry's own of the step before when that was parry's too, until that spot is
//! [`RETURN_GAP_M`] away or reached (in all ~2% of a type-2 drive's wheel steps). A test checks on random wheel poses over a
//! type-2 grid that no penetration deeper than 0.5 mm goes unreached otherwise.
//!
//! The contacts of the next step can be found ahead of it ([`Prefetched`]): the simulator process
//! does so while it waits for the motor command, and the step only copies them.
//!
//! Each contact set is its own manifold keyed by its feature (triangle `2·vertex + k`, edges
//! [`EDGE_TAG`], vertices [`VERTEX_TAG`]; vertex = row + column · rows), so rapier warm-starts
//! contacts that persist from step to step.

use rapier3d::parry::bounding_volume::{Aabb, BoundingVolume};
use rapier3d::parry::query::details::NormalConstraints;
use rapier3d::parry::query::{
    ClosestPoints, Contact, ContactManifoldsWorkspace, DefaultQueryDispatcher,
    NonlinearRigidMotion, PersistentQueryDispatcher, QueryDispatcher, QueryDispatcherChain,
    ShapeCastHit, ShapeCastOptions, TrackedContact, Unsupported,
};
use rapier3d::parry::query::{ShapeDistance, ShapeIntersection};
use rapier3d::parry::shape::{Cylinder, HeightField, PackedFeatureId, Shape};
use rapier3d::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Subshape ids of grid vertices: `VERTEX_TAG | vertex`.
pub const VERTEX_TAG: u32 = 1 << 31;
/// Subshape ids of edges: `EDGE_TAG | 3·vertex + kind` (0: along rows, 1: along columns,
/// 2: the cell's diagonal).
pub const EDGE_TAG: u32 = 1 << 30;
/// `user_data` of the manifolds built here: their contacts are exact, the wheel hook leaves
/// them alone (manifolds of wheels left to parry carry 0 or [`PARRY_SPOT_TAG`] and a spot; the
/// two tags differ in bit 31).
pub const EXACT_CONTACTS: u32 = 0x5748_4c31;
/// A grid vertex or edge this deep inside a wheel must be reached by one of the contacts found
/// at it, else the wheel is left to parry (m).
pub const UNCOVERED_DEPTH_M: Real = 2e-4;
/// A wheel left to parry for a grid vertex or edge its contacts did not reach comes back only
/// once that spot is this far from it (gap, m) or reached: under parry's contacts the spot
/// carries load without cutting in, and coming back at once let the wheel sink into it again,
/// switching between the two every two or three steps and drifting 1–2 mm in 2 s at rest.
pub const RETURN_GAP_M: Real = 2e-3;
/// `user_data` of the manifolds of a wheel left to parry for a spot: this bit and the spot
/// (a grid vertex `vertex`, or an edge [`SPOT_EDGE`]` | 3·vertex + kind`).
const PARRY_SPOT_TAG: u32 = 1 << 31;
/// Spot ids of edges.
const SPOT_EDGE: u32 = 1 << 29;
/// Grid vertices inside a wheel deeper than [`UNCOVERED_DEPTH_M`] checked per step; more leave
/// the wheel to parry.
const DEEP_VERTICES: usize = 32;
/// Grid edges inside a wheel deeper than [`UNCOVERED_DEPTH_M`] checked per step; more leave the
/// wheel to parry.
const DEEP_EDGES: usize = 32;
/// A neighbour counts as higher than a vertex along a direction only beyond this (m).
const SUMMIT_TOLERANCE_M: Real = 1e-6;

/// Handles cylinder–heightfield contact manifolds, taking them from `prefetched` when they were
/// found ahead of the step; every other query is left to the next dispatcher of the chain.
#[derive(Debug, Clone, Default)]
pub struct WheelGroundDispatcher {
    prefetched: Arc<Prefetched>,
}

/// The dispatcher the simulator's narrow phase uses: wheel–heightfield contacts here, the rest
/// parry's.
pub fn dispatcher(
    prefetched: Arc<Prefetched>,
) -> QueryDispatcherChain<WheelGroundDispatcher, DefaultQueryDispatcher> {
    WheelGroundDispatcher { prefetched }.chain(DefaultQueryDispatcher)
}

/// Everything a pair's contacts depend on: the relative pose and prediction distance rapier
/// passes (bits), which side is the wheel, and the two shapes (addresses).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Key {
    watch: Option<u32>,
    pose: [u32; 7],
    prediction: u32,
    flipped: bool,
    shapes: (usize, usize),
}

impl Key {
    fn new(
        watch: Option<u32>,
        pos12: &Pose,
        prediction: Real,
        flipped: bool,
        hf: &HeightField,
        cyl: &Cylinder,
    ) -> Self {
        let (t, r) = (pos12.translation, pos12.rotation);
        Self {
            watch,
            pose: [t.x, t.y, t.z, r.x, r.y, r.z, r.w].map(Real::to_bits),
            prediction: prediction.to_bits(),
            flipped,
            shapes: (
                hf as *const HeightField as usize,
                cyl as *const Cylinder as usize,
            ),
        }
    }
}

/// Wheel–ground contacts found before the step that needs them (while the simulator waits for
/// its motor command), so the step only copies them into its manifolds. Found either way from
/// the same inputs by the same code: prefetching changes the speed, never the contacts.
#[derive(Debug, Default)]
pub struct Prefetched {
    entries: Mutex<Vec<(Key, Found)>>,
    hits: AtomicU64,
    misses: AtomicU64,
}

impl Prefetched {
    /// Finds, at the current poses, the contacts of every wheel–heightfield pair the narrow phase
    /// tracks for `wheels`, as its next update will ask for them. Replaces earlier ones.
    pub fn fill(
        &self,
        colliders: &ColliderSet,
        narrow_phase: &NarrowPhase,
        wheels: &[ColliderHandle],
        prediction: Real,
    ) {
        let mut entries = self.lock();
        entries.clear();
        for &w in wheels {
            for pair in narrow_phase.contact_pairs_with(w) {
                let (Some(co1), Some(co2)) =
                    (colliders.get(pair.collider1), colliders.get(pair.collider2))
                else {
                    continue;
                };
                let pos12 = co1.position().inv_mul(co2.position());
                let watch = parry_spot(pair.manifolds());
                if let Some((key, hf, cyl, pose)) =
                    wheel_pair(watch, &pos12, co1.shape(), co2.shape(), prediction)
                {
                    entries.push((key, grid_features(hf, cyl, &pose, prediction, watch)));
                }
            }
        }
    }

    /// (contact sets taken from the prefetch, found during the step) since the start.
    pub fn counts(&self) -> (u64, u64) {
        (
            self.hits.load(Ordering::Relaxed),
            self.misses.load(Ordering::Relaxed),
        )
    }

    fn take(&self, key: &Key) -> Option<Found> {
        let mut entries = self.lock();
        let found = entries.iter().position(|(k, _)| k == key);
        let counter = if found.is_some() {
            &self.hits
        } else {
            &self.misses
        };
        counter.fetch_add(1, Ordering::Relaxed);
        found.map(|i| entries.swap_remove(i).1)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<(Key, Found)>> {
        // A panic while holding the lock leaves a valid Vec: keep using it.
        self.entries.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The grid, the wheel and the wheel's pose in the grid's frame, if `g1`–`g2` is a wheel on a
/// heightfield (either order).
fn wheel_pair<'a>(
    watch: Option<u32>,
    pos12: &Pose,
    g1: &'a dyn Shape,
    g2: &'a dyn Shape,
    prediction: Real,
) -> Option<(Key, &'a HeightField, &'a Cylinder, Pose)> {
    if let (Some(hf), Some(cyl)) = (g1.as_heightfield(), g2.as_cylinder()) {
        Some((
            Key::new(watch, pos12, prediction, false, hf, cyl),
            hf,
            cyl,
            *pos12,
        ))
    } else if let (Some(cyl), Some(hf)) = (g1.as_cylinder(), g2.as_heightfield()) {
        let key = Key::new(watch, pos12, prediction, true, hf, cyl);
        Some((key, hf, cyl, pos12.inverse()))
    } else {
        None
    }
}

impl QueryDispatcher for WheelGroundDispatcher {
    fn intersection_test(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
    ) -> Result<ShapeIntersection, Unsupported> {
        Err(Unsupported)
    }

    fn distance(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
    ) -> Result<ShapeDistance, Unsupported> {
        Err(Unsupported)
    }

    fn contact(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
        _: Real,
    ) -> Result<Option<Contact>, Unsupported> {
        Err(Unsupported)
    }

    fn closest_points(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
        _: Real,
    ) -> Result<ClosestPoints, Unsupported> {
        Err(Unsupported)
    }

    fn cast_shapes(
        &self,
        _: &Pose,
        _: Vector,
        _: &dyn Shape,
        _: &dyn Shape,
        _: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        Err(Unsupported)
    }

    fn cast_shapes_nonlinear(
        &self,
        _: &NonlinearRigidMotion,
        _: &dyn Shape,
        _: &NonlinearRigidMotion,
        _: &dyn Shape,
        _: Real,
        _: Real,
        _: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        Err(Unsupported)
    }
}

impl PersistentQueryDispatcher<ContactManifoldData, ContactData> for WheelGroundDispatcher {
    fn contact_manifolds(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
        manifolds: &mut Vec<ContactManifold>,
        workspace: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        let watch = parry_spot(manifolds);
        let Some((key, hf, cyl, pose)) = wheel_pair(watch, pos12, g1, g2, prediction) else {
            return Err(Unsupported);
        };
        let got = self
            .prefetched
            .take(&key)
            .unwrap_or_else(|| grid_features(hf, cyl, &pose, prediction, watch));
        let features = match got {
            Ok(features) => features,
            Err(spot) => {
                // parry indexes its manifolds through its workspace: hand it over empty when
                // the manifolds are ours, as its own from the step before when that was
                // parry's too (so its contacts warm-start).
                if !left_to_parry(manifolds) {
                    manifolds.clear();
                    *workspace = None;
                }
                DefaultQueryDispatcher
                    .contact_manifolds(pos12, g1, g2, prediction, manifolds, workspace)?;
                let tag = spot.map_or(0, |s| PARRY_SPOT_TAG | s);
                for m in manifolds.iter_mut() {
                    m.data.user_data = tag;
                }
                return Ok(());
            }
        };
        *workspace = None;
        let mut m = Manifolds {
            old: std::mem::take(manifolds),
            out: manifolds,
            pose: &pose,
            flipped: key.flipped,
        };
        m.out.reserve(features.len());
        for f in &features {
            m.emit(f.subshape, f.n, &f.touches[..f.count]);
        }
        Ok(())
    }

    fn contact_manifold_convex_convex(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
        _: Option<&dyn NormalConstraints>,
        _: Option<&dyn NormalConstraints>,
        _: Real,
        _: &mut ContactManifold,
    ) -> Result<(), Unsupported> {
        Err(Unsupported)
    }
}

/// The pair's contacts of the last step were parry's: manifolds, none of them built here.
fn left_to_parry(manifolds: &[ContactManifold]) -> bool {
    !manifolds.is_empty() && manifolds.iter().all(|m| m.data.user_data != EXACT_CONTACTS)
}

/// The spot a wheel was left to parry for, if its manifolds are parry's and carry one.
fn parry_spot(manifolds: &[ContactManifold]) -> Option<u32> {
    let tag = manifolds.first()?.data.user_data;
    (tag & PARRY_SPOT_TAG != 0).then_some(tag & !PARRY_SPOT_TAG)
}

/// A wheel's contact sets on a grid, or why it is left to parry: the vertex or edge they missed
/// (`None`: the grid is parry's here).
type Found = Result<Vec<Feature>, Option<u32>>;

/// One contact set of a wheel on a grid: its manifold's subshape id (its feature), normal
/// (heightfield frame) and points.
#[derive(Debug, Clone, Copy)]
struct Feature {
    subshape: u32,
    n: Vector,
    touches: [Touch; 2],
    count: usize,
}

/// One contact in the heightfield's frame: the ground point, the wheel point and the signed
/// distance along the manifold's normal.
#[derive(Debug, Clone, Copy)]
struct Touch {
    ground: Vector,
    wheel: Vector,
    dist: Real,
}

/// The manifolds of one pair under construction, carrying over the warm-start data of contacts
/// that persist from the previous step.
struct Manifolds<'a> {
    old: Vec<ContactManifold>,
    out: &'a mut Vec<ContactManifold>,
    pose: &'a Pose,
    flipped: bool,
}

impl Manifolds<'_> {
    fn emit(&mut self, subshape: u32, n: Vector, touches: &[Touch]) {
        let (s1, s2) = if self.flipped {
            (0, subshape)
        } else {
            (subshape, 0)
        };
        let fresh = || ContactManifold::with_data(s1, s2, ContactManifoldData::default());
        let mut m = match self
            .old
            .iter()
            .position(|m| m.subshape1 == s1 && m.subshape2 == s2)
        {
            Some(k) => std::mem::replace(&mut self.old[k], fresh()),
            None => fresh(),
        };
        // Point k keeps feature id k from step to step: it inherits the old point k's warm start.
        let mut warm = [None; 2];
        for (w, p) in warm.iter_mut().zip(&m.points) {
            *w = Some(p.data);
        }
        m.points.clear();
        m.data.user_data = EXACT_CONTACTS;
        let n_wheel = self.pose.rotation.inverse() * -n;
        (m.local_n1, m.local_n2) = if self.flipped {
            (n_wheel, n)
        } else {
            (n, n_wheel)
        };
        for (k, t) in touches.iter().enumerate() {
            let mut p = TrackedContact::flipped(
                t.ground,
                self.pose.inverse_transform_point(t.wheel),
                PackedFeatureId::face(0),
                PackedFeatureId::vertex(k as u32),
                t.dist,
                self.flipped,
            );
            if let Some(Some(data)) = warm.get(k) {
                p.data = *data;
            }
            m.points.push(p);
        }
        self.out.push(m);
    }
}

/// Largest patch of grid vertices examined per wheel (per axis); finer grids go to parry.
const MAX_SPAN: usize = 24;

/// The grid vertices around one wheel, in the heightfield's frame, with the standard split of
/// each cell into `[p00, p10, p01]` and `[p10, p11, p01]` (diagonal from (i+1, j) to (i, j+1)).
/// The patch reaches one vertex beyond the wheel's box so every examined feature sees all its
/// neighbours.
struct Patch {
    /// Grid index of the patch's first vertex (row, column).
    origin: (usize, usize),
    /// Vertices per row and column of the patch.
    size: (usize, usize),
    vertex: [Vector; MAX_SPAN * MAX_SPAN],
    /// How far each vertex lies beyond the wheel's flat sides or beyond its rim, the larger
    /// (m; ≤ 0: inside the wheel).
    beyond: [Real; MAX_SPAN * MAX_SPAN],
}

impl Patch {
    /// Vertex indices along one axis whose coordinate is within one cell of `[lo, hi]`, plus one.
    fn span(lo: Real, hi: Real, vertices: usize, extent: Real) -> (usize, usize) {
        let cells = (vertices - 1) as Real;
        let index = |x: Real| (x / extent + 0.5) * cells;
        let first = (index(lo).floor() as isize - 1).clamp(0, vertices as isize - 1);
        let last = (index(hi).ceil() as isize + 1).clamp(0, vertices as isize - 1);
        (first as usize, (last - first) as usize + 1)
    }

    /// An empty patch, to be filled.
    fn new() -> Self {
        Patch {
            origin: (0, 0),
            size: (0, 0),
            vertex: [Vector::ZERO; MAX_SPAN * MAX_SPAN],
            beyond: [0.0; MAX_SPAN * MAX_SPAN],
        }
    }

    /// Makes this the patch of `hf` around the box `aabb`; `false` if it would be larger than
    /// [`MAX_SPAN`] or any of its cells is removed or split the other way.
    fn fill(&mut self, hf: &HeightField, aabb: &Aabb, wheel: &Wheel) -> bool {
        let (rows, cols) = (hf.nrows() + 1, hf.ncols() + 1);
        let (i0, ni) = Self::span(aabb.mins.z, aabb.maxs.z, rows, hf.scale().z);
        let (j0, nj) = Self::span(aabb.mins.x, aabb.maxs.x, cols, hf.scale().x);
        if ni > MAX_SPAN || nj > MAX_SPAN {
            return false;
        }
        let statuses = hf.cells_statuses();
        for i in i0..(i0 + ni).min(rows - 1) {
            for j in j0..(j0 + nj).min(cols - 1) {
                if !statuses[(i, j)].is_empty() {
                    return false;
                }
            }
        }
        self.origin = (i0, j0);
        self.size = (ni, nj);
        let (heights, sy) = (hf.heights(), hf.scale().y);
        for j in 0..nj {
            let x = hf.x_at(j0 + j);
            for i in 0..ni {
                let v = Vector::new(x, heights[(i0 + i, j0 + j)] * sy, hf.z_at(i0 + i));
                let q = v - wheel.c;
                let y = q.dot(wheel.a);
                let k = i + j * MAX_SPAN;
                self.vertex[k] = v;
                self.beyond[k] = (y.abs() - wheel.h).max((q - wheel.a * y).length() - wheel.r);
            }
        }
        true
    }

    /// Whether the vertex with linear index `k` lies within `reach` of the wheel's slab and
    /// cylinder (close enough for its faces and edges to touch the wheel).
    fn near(&self, k: usize, reach: Real) -> bool {
        self.beyond[k] <= reach
    }

    /// The vertex at patch indices (i, j), if inside the patch.
    fn at(&self, i: isize, j: isize) -> Option<Vector> {
        let (ni, nj) = (self.size.0 as isize, self.size.1 as isize);
        ((0..ni).contains(&i) && (0..nj).contains(&j))
            .then(|| self.vertex[i as usize + j as usize * MAX_SPAN])
    }

    /// A stable id of the vertex at patch indices (i, j) over the whole grid.
    fn id(&self, i: isize, j: isize, rows: usize) -> u32 {
        ((self.origin.0 + i as usize) + (self.origin.1 + j as usize) * rows) as u32
    }
}

/// Whether every point of `others` lies strictly below `p` along `n`.
fn strict_summit(p: Vector, n: Vector, others: impl IntoIterator<Item = Option<Vector>>) -> bool {
    others
        .into_iter()
        .flatten()
        .all(|w| (w - p).dot(n) < -SUMMIT_TOLERANCE_M)
}

/// The contact sets of a wheel (`pose`: cylinder in the heightfield's frame) on a grid, in the
/// order their manifolds are built. `Err(Some(spot))` when the grid cuts into the wheel at a
/// vertex or edge these contacts do not reach (module docs), or when the `watch`ed spot a wheel
/// was left to parry for is still closer than [`RETURN_GAP_M`] and unreached; `Err(None)` for
/// grids left to parry.
fn grid_features(
    hf: &HeightField,
    cyl: &Cylinder,
    pose: &Pose,
    prediction: Real,
    watch: Option<u32>,
) -> Found {
    let wheel = Wheel {
        c: pose.translation,
        a: (pose.rotation * Vector::Y).normalize(),
        r: cyl.radius,
        h: cyl.half_height,
    };
    let aabb = cyl.compute_aabb(pose).loosened(prediction);
    SCRATCH.with(|scratch| {
        let mut scratch = scratch.borrow_mut();
        let Scratch { patch, reached } = &mut **scratch;
        if !patch.fill(hf, &aabb, &wheel) {
            return Err(None);
        }
        let (ni, nj) = patch.size;
        for j in 0..nj {
            reached[j * MAX_SPAN..j * MAX_SPAN + ni].fill(Real::INFINITY);
        }
        patch_features(hf, patch, reached, &wheel, prediction, watch)
    })
}

/// A wheel's patch and, per patch vertex, the deepest contact found at a feature it is a
/// corner of: kept per thread, so the ~12 KB are not initialised and copied for every wheel.
struct Scratch {
    patch: Patch,
    reached: [Real; MAX_SPAN * MAX_SPAN],
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Box<Scratch>> = std::cell::RefCell::new(Box::new(Scratch {
        patch: Patch::new(),
        reached: [Real::INFINITY; MAX_SPAN * MAX_SPAN],
    }));
}

/// [`grid_features`] on the filled patch `g` (`reached`: ∞ over it).
fn patch_features(
    hf: &HeightField,
    g: &Patch,
    reached: &mut [Real; MAX_SPAN * MAX_SPAN],
    wheel: &Wheel,
    prediction: Real,
    watch: Option<u32>,
) -> Found {
    let (dx, dz) = (hf.cell_width(), hf.cell_height());
    let rows = hf.nrows() + 1;
    let mut out = Vec::with_capacity(8);
    // Vertices inside the wheel, and how deep.
    let mut inside = [(0.0, 0usize, 0u32); DEEP_VERTICES];
    let mut n_inside = 0;
    let mut deep_edges = [(0.0, Vector::ZERO, Vector::ZERO, [0usize; 2], 0u32); DEEP_EDGES];
    let mut n_deep = 0;
    let mut emit = |subshape, n, touches: [Touch; 2], count: usize, corners: &[usize]| {
        let depth = touches[..count]
            .iter()
            .map(|t| t.dist)
            .fold(Real::INFINITY, Real::min);
        for &c in corners {
            reached[c] = reached[c].min(depth);
        }
        out.push(Feature {
            subshape,
            n,
            touches,
            count,
        })
    };
    // Features are examined from their first corner; the patch's last row and column only
    // serve as neighbours.
    let (ni, nj) = (g.size.0 as isize, g.size.1 as isize);
    for j in 0..nj - 1 {
        for i in 0..ni - 1 {
            let k = i as usize + j as usize * MAX_SPAN;
            let (k10, k01, k11) = (k + 1, k + MAX_SPAN, k + MAX_SPAN + 1);
            let (lo, hi) = [k10, k01, k11]
                .into_iter()
                .fold((g.vertex[k].y, g.vertex[k].y), |(lo, hi), c| {
                    (lo.min(g.vertex[c].y), hi.max(g.vertex[c].y))
                });
            // A face or edge of this cell whose corners all lie farther than this from the
            // wheel cannot touch it within `prediction`: its interior comes at most
            // diagonal²/(4R) closer than its corners (the cell's diagonal with its height).
            let reach = prediction + (dx * dx + dz * dz + (hi - lo).powi(2)) / (4.0 * wheel.r);
            let [n00, n10, n01, n11] = [k, k10, k01, k11].map(|c| g.near(c, reach));
            if !(n00 || n10 || n01 || n11) {
                continue; // Nothing of this cell or of the edges from (i, j) can touch.
            }
            let [p00, p10, p01, p11] = [k, k10, k01, k11].map(|c| g.vertex[c]);
            let vid = g.id(i, j, rows);
            // The two triangles of cell (i, j).
            let tris = [
                ([p00, p10, p01], [k, k10, k01], n00 || n10 || n01),
                ([p10, p11, p01], [k10, k11, k01], n10 || n11 || n01),
            ];
            for (t_k, (tri, corners, near)) in tris.into_iter().enumerate() {
                if let Some((n, t, count)) = near.then(|| wheel.on_face(tri, prediction)).flatten()
                {
                    emit(2 * vid + t_k as u32, n, t, count, &corners);
                }
            }
            // Convex edges from (i, j): along rows, along columns, and the cell's diagonal; each
            // with the far corners of its two triangles.
            let edges = [
                (
                    n00 || n10,
                    (p00, p10),
                    [Some(p01), g.at(i + 1, j - 1)],
                    [k, k10],
                ),
                (
                    n00 || n01,
                    (p00, p01),
                    [Some(p10), g.at(i - 1, j + 1)],
                    [k, k01],
                ),
                (n10 || n01, (p10, p01), [Some(p00), Some(p11)], [k10, k01]),
            ];
            for (kind, (near, (a, b), far, ends)) in edges.into_iter().enumerate() {
                let Some(span) = near.then(|| wheel.edge_span(a, b)).flatten() else {
                    continue;
                };
                let bound = wheel.edge_depth_bound(&span);
                if bound > UNCOVERED_DEPTH_M {
                    let spot = SPOT_EDGE | (3 * vid + kind as u32);
                    deep_edges[n_deep.min(DEEP_EDGES - 1)] = (bound, a, b, ends, spot);
                    n_deep += 1;
                }
                let Some((n, t, count)) = wheel.on_edge(&span, prediction) else {
                    continue;
                };
                if strict_summit(t[0].ground, n, far) {
                    emit(EDGE_TAG | (3 * vid + kind as u32), n, t, count, &ends);
                }
            }
            // The vertex itself, if it is a strict summit towards the wheel.
            if let Some((n, t)) = n00.then(|| wheel.on_point(p00, prediction)).flatten() {
                let around = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, -1), (-1, 1)]
                    .map(|(di, dj)| g.at(i + di, j + dj));
                if strict_summit(p00, n, around) {
                    emit(VERTEX_TAG | vid, n, [t; 2], 1, &[k]);
                }
                if t.dist < -UNCOVERED_DEPTH_M {
                    inside[n_inside.min(DEEP_VERTICES - 1)] = (t.dist, k, vid);
                    n_inside += 1;
                }
            }
        }
    }
    // A vertex inside the wheel that no contact at its faces, edges or itself reaches (a step's
    // corner beside a bump, the flat side against a wall): the faces, edges and summits above
    // do not cover it, so this wheel is left to parry for this step.
    if n_deep > DEEP_EDGES || n_inside > DEEP_VERTICES {
        return Err(None);
    }
    let missed = |depth: Real, reached: Real| reached > -depth + UNCOVERED_DEPTH_M;
    for &(d, k, spot) in &inside[..n_inside] {
        if missed(-d, reached[k]) {
            return Err(Some(spot));
        }
    }
    for &(bound, a, b, [e0, e1], spot) in &deep_edges[..n_deep] {
        // Reached as deep as the edge can reach: covered without finding its depth.
        let r = reached[e0].min(reached[e1]);
        if r > -bound + UNCOVERED_DEPTH_M {
            let depth = wheel.edge_depth(a, b);
            if depth > UNCOVERED_DEPTH_M && missed(depth, r) {
                return Err(Some(spot));
            }
        }
    }
    match watch {
        Some(spot) if !spot_clear(g, reached, wheel, rows, spot, prediction) => Err(Some(spot)),
        _ => Ok(out),
    }
}

/// Whether the grid vertex or edge `spot` is farther than [`RETURN_GAP_M`] from the wheel, or
/// reached as deep by a contact at one of its features (`reached`, per patch vertex).
fn spot_clear(
    g: &Patch,
    reached: &[Real; MAX_SPAN * MAX_SPAN],
    wheel: &Wheel,
    rows: usize,
    spot: u32,
    prediction: Real,
) -> bool {
    let id = (spot & !SPOT_EDGE) as usize;
    let (vid, kind) = if spot & SPOT_EDGE != 0 {
        (id / 3, Some(id % 3))
    } else {
        (id, None)
    };
    let (i, j) = (
        (vid % rows) as isize - g.origin.0 as isize,
        (vid / rows) as isize - g.origin.1 as isize,
    );
    let k = |i: isize, j: isize| i as usize + j as usize * MAX_SPAN;
    // Outside the wheel's patch: far away.
    let Some(kind) = kind else {
        return match g.at(i, j).and_then(|p| wheel.on_point(p, prediction)) {
            Some((_, t)) => t.dist > RETURN_GAP_M || reached[k(i, j)] <= t.dist + UNCOVERED_DEPTH_M,
            None => true,
        };
    };
    let ((ai, aj), (bi, bj)) = match kind {
        0 => ((i, j), (i + 1, j)),
        1 => ((i, j), (i, j + 1)),
        _ => ((i + 1, j), (i, j + 1)),
    };
    let (Some(a), Some(b)) = (g.at(ai, aj), g.at(bi, bj)) else {
        return true;
    };
    let depth = wheel.edge_depth(a, b);
    let r = reached[k(ai, aj)].min(reached[k(bi, bj)]);
    depth < -RETURN_GAP_M || r <= -depth + UNCOVERED_DEPTH_M
}

/// The touches among `first` and `second` that lie within `prediction`, in that order, and their
/// count; `None` if neither does.
fn within(prediction: Real, first: Touch, second: Option<Touch>) -> Option<([Touch; 2], usize)> {
    let mut out = [first, first];
    let mut count = 0;
    for t in std::iter::once(first).chain(second) {
        if t.dist <= prediction {
            out[count] = t;
            count += 1;
        }
    }
    (count > 0).then_some((out, count))
}

/// A ground edge `q0 + s·d`, s ∈ [0, 1], seen from a wheel: the part s ∈ [lo, hi] between its
/// flat sides' planes, and the edge's start (from the centre) and direction across the axle.
#[derive(Debug, Clone, Copy)]
struct EdgeSpan {
    q0: Vector,
    d: Vector,
    lo: Real,
    hi: Real,
    w_perp: Vector,
    d_perp: Vector,
    dd: Real,
}

/// A wheel in the heightfield's frame: centre, unit axle, radius, half-width.
#[derive(Debug, Clone, Copy)]
struct Wheel {
    c: Vector,
    a: Vector,
    r: Real,
    h: Real,
}

impl Wheel {
    /// The unit vector across the axle towards `n` (any one if `n` is along the axle).
    fn across(&self, n: Vector) -> Vector {
        let w = n - self.a * n.dot(self.a);
        let l = w.length();
        if l > 1e-6 {
            w / l
        } else {
            self.a.any_orthonormal_vector()
        }
    }

    /// Contacts with the triangle `v` (any winding): its upward normal and up to two points of the
    /// rim line inside its prism within `prediction` of its plane.
    fn on_face(&self, v: [Vector; 3], prediction: Real) -> Option<(Vector, [Touch; 2], usize)> {
        let mut n = (v[1] - v[0]).cross(v[2] - v[0]);
        if n.y < 0.0 {
            n = -n;
        }
        let n = n.try_normalize()?;
        let base = self.c - self.across(n) * self.r;
        let slope = n.dot(self.a);
        let d0 = n.dot(base - v[0]);
        if d0 - self.h * slope.abs() > prediction {
            return None;
        }
        // Clip t ∈ [−h, h] of base + t·a to the triangle's prism: inside every edge's half-plane.
        let (mut lo, mut hi) = (-self.h, self.h);
        for k in 0..3 {
            let (p, q) = (v[k], v[(k + 1) % 3]);
            let mut inward = n.cross(q - p);
            if inward.dot(v[(k + 2) % 3] - p) < 0.0 {
                inward = -inward;
            }
            let (s0, s1) = (inward.dot(base - p), inward.dot(self.a));
            if s1.abs() < 1e-12 {
                if s0 < 0.0 {
                    return None;
                }
            } else if s1 > 0.0 {
                lo = lo.max(-s0 / s1);
            } else {
                hi = hi.min(-s0 / s1);
            }
            if lo > hi {
                return None;
            }
        }
        let touch = |t: Real| {
            let wheel = base + self.a * t;
            let dist = d0 + slope * t;
            Touch {
                ground: wheel - n * dist,
                wheel,
                dist,
            }
        };
        let second = (hi - lo > 1e-5).then(|| touch(hi));
        within(prediction, touch(lo), second).map(|(t, count)| (n, t, count))
    }

    /// The ground edge `q0`–`q1` as the wheel sees it (its part between the flat sides' planes
    /// and its parts across the axle), shared by [`Wheel::on_edge`] and
    /// [`Wheel::edge_depth_bound`]; `None` if it passes beside the wheel.
    fn edge_span(&self, q0: Vector, q1: Vector) -> Option<EdgeSpan> {
        let d = q1 - q0;
        let w0 = q0 - self.c;
        let (y0, dy) = (w0.dot(self.a), d.dot(self.a));
        // Part of the edge within the tread: |y0 + s·dy| ≤ h.
        let (lo, hi) = if dy.abs() < 1e-9 {
            if y0.abs() > self.h {
                return None;
            }
            (0.0, 1.0)
        } else {
            let (s0, s1) = ((-self.h - y0) / dy, (self.h - y0) / dy);
            (s0.min(s1).max(0.0), s0.max(s1).min(1.0))
        };
        if lo > hi {
            return None;
        }
        let d_perp = d - self.a * dy;
        Some(EdgeSpan {
            q0,
            d,
            lo,
            hi,
            w_perp: w0 - self.a * y0,
            d_perp,
            dd: d_perp.length_squared(),
        })
    }

    /// Contacts of the ground edge `e` with the rim within `prediction`: the normal from the
    /// edge towards the axle and the edge's closest point to the axle (both ends of the part
    /// under the tread for an edge along the axle). `None` when the closest point is an end of
    /// the edge (a vertex's business).
    fn on_edge(&self, e: &EdgeSpan, prediction: Real) -> Option<(Vector, [Touch; 2], usize)> {
        let EdgeSpan {
            q0,
            d,
            lo,
            hi,
            w_perp,
            d_perp,
            dd,
        } = *e;
        let touch = |s: Real| {
            let q = q0 + d * s;
            let radial = (q - self.c) - self.a * (q - self.c).dot(self.a);
            let rho = radial.length();
            let out = radial / rho.max(1e-9);
            let wheel = self.c + self.a * (q - self.c).dot(self.a) + out * self.r;
            (
                -out,
                Touch {
                    ground: q,
                    wheel,
                    dist: rho - self.r,
                },
            )
        };
        let (n, first, second) = if dd < 2.5e-3 * d.length_squared() {
            // Along the axle (within ~3°): a line contact across the tread.
            let (n, a) = touch(lo);
            (n, a, Some(touch(hi).1))
        } else {
            let s = (-w_perp.dot(d_perp) / dd).clamp(lo, hi);
            if s <= 0.0 || s >= 1.0 {
                return None;
            }
            let (n, a) = touch(s);
            (n, a, None)
        };
        within(prediction, first, second).map(|(t, count)| (n, t, count))
    }

    /// An upper bound on how deep the edge `e` reaches inside the wheel: how much closer than the
    /// radius its part between the flat sides' planes comes to the axle line.
    fn edge_depth_bound(&self, e: &EdgeSpan) -> Real {
        let s = if e.dd > 1e-12 {
            (-e.w_perp.dot(e.d_perp) / e.dd).clamp(e.lo, e.hi)
        } else {
            e.lo
        };
        self.r - (e.w_perp + e.d_perp * s).length()
    }

    /// How deep the segment `q0`–`q1` reaches inside the wheel at its deepest point (depth: the
    /// shorter way out, through the rim or a flat side; negative if it stays outside). The depth
    /// is concave along a segment, so a golden-section search finds its maximum (to 1e-4 of
    /// the segment).
    fn edge_depth(&self, q0: Vector, q1: Vector) -> Real {
        const INV_PHI: Real = 0.618_034;
        let d = q1 - q0;
        let depth = |s: Real| {
            let q = q0 + d * s - self.c;
            let y = q.dot(self.a);
            (self.r - (q - self.a * y).length()).min(self.h - y.abs())
        };
        let (mut lo, mut hi): (Real, Real) = (0.0, 1.0);
        let (mut m1, mut m2) = (hi - INV_PHI * (hi - lo), lo + INV_PHI * (hi - lo));
        let (mut f1, mut f2) = (depth(m1), depth(m2));
        for _ in 0..18 {
            if f1 < f2 {
                lo = m1;
                (m1, f1) = (m2, f2);
                m2 = lo + INV_PHI * (hi - lo);
                f2 = depth(m2);
            } else {
                hi = m2;
                (m2, f2) = (m1, f1);
                m1 = hi - INV_PHI * (hi - lo);
                f1 = depth(m1);
            }
        }
        f1.max(f2).max(depth(0.0)).max(depth(1.0))
    }

    /// The contact of a ground point with the wheel within `prediction`: the normal from the
    /// point towards the wheel and the touch.
    fn on_point(&self, p: Vector, prediction: Real) -> Option<(Vector, Touch)> {
        let q = p - self.c;
        let y = q.dot(self.a);
        let radial = q - self.a * y;
        let rho = radial.length();
        let out = if rho > 1e-9 {
            radial / rho
        } else {
            self.across(-Vector::Y)
        };
        if y.abs() <= self.h && rho <= self.r {
            // Inside the wheel: leave through the nearer of the rim and the flat side.
            let (depth_rim, depth_side) = (self.r - rho, self.h - y.abs());
            let (m, wheel) = if depth_rim <= depth_side {
                (out, self.c + self.a * y + out * self.r)
            } else {
                let side = self.a * y.signum();
                (side, p + side * depth_side)
            };
            let dist = -depth_rim.min(depth_side);
            return Some((
                -m,
                Touch {
                    ground: p,
                    wheel,
                    dist,
                },
            ));
        }
        let wheel = self.c + self.a * y.clamp(-self.h, self.h) + out * rho.min(self.r);
        let gap = p - wheel;
        let dist = gap.length();
        if dist > prediction || dist < 1e-9 {
            return None;
        }
        Some((
            -gap / dist,
            Touch {
                ground: p,
                wheel,
                dist,
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spot_a_wheel_was_left_to_parry_for_rides_on_its_manifolds() {
        let mut m = vec![ContactManifold::default()];
        m[0].data.user_data = PARRY_SPOT_TAG | SPOT_EDGE | 123;
        assert_eq!(parry_spot(&m), Some(SPOT_EDGE | 123));
        m[0].data.user_data = PARRY_SPOT_TAG | 77;
        assert_eq!(parry_spot(&m), Some(77));
        // Ours, and parry's without a spot (a grid left to parry), carry none.
        m[0].data.user_data = EXACT_CONTACTS;
        assert_eq!(parry_spot(&m), None);
        m[0].data.user_data = 0;
        assert_eq!(parry_spot(&m), None);
        assert_eq!(parry_spot(&[]), None);
    }

    /// The rim contact of the ground edge `q0`–`q1` within 5 mm, as the grid finds it.
    fn edge_contact(w: &Wheel, q0: Vector, q1: Vector) -> Option<(Vector, [Touch; 2], usize)> {
        w.edge_span(q0, q1).and_then(|e| w.on_edge(&e, 0.005))
    }

    fn wheel_at(c: Vector) -> Wheel {
        Wheel {
            c,
            a: Vector::Z,
            r: 0.075,
            h: 0.025,
        }
    }

    #[test]
    fn wheel_resting_on_a_flat_triangle_touches_along_its_rim_line() {
        // Heightfield frame: y up; the wheel axle along z, centre 1 mm above the radius.
        let w = wheel_at(Vector::new(0.0, 0.076, 0.0));
        let tri = [
            Vector::new(-0.1, 0.0, -0.1),
            Vector::new(0.1, 0.0, -0.1),
            Vector::new(0.0, 0.0, 0.2),
        ];
        let (n, t, count) = w.on_face(tri, 0.005).unwrap();
        assert!((n - Vector::Y).length() < 1e-6);
        assert_eq!(count, 2);
        for p in &t {
            assert!((p.dist - 0.001).abs() < 1e-6);
            assert!(p.ground.y.abs() < 1e-6 && p.ground.x.abs() < 1e-6);
        }
        assert!((t[0].ground.z - t[1].ground.z).abs() > 0.049);
        // 6 mm above: outside the prediction.
        assert!(
            wheel_at(Vector::new(0.0, 0.081, 0.0))
                .on_face(tri, 0.005)
                .is_none()
        );
    }

    #[test]
    fn a_triangle_beside_the_rim_line_gives_no_face_contact() {
        let w = wheel_at(Vector::new(0.0, 0.075, 0.0));
        let tri = [
            Vector::new(0.01, 0.0, -0.1),
            Vector::new(0.05, 0.0, -0.1),
            Vector::new(0.03, 0.0, 0.1),
        ];
        assert!(w.on_face(tri, 0.005).is_none());
    }

    #[test]
    fn a_sloped_face_touches_the_rim_point_facing_it() {
        let s = 20f32.to_radians();
        // Plane through the origin with normal (−sin s, cos s, 0).
        let n = Vector::new(-s.sin(), s.cos(), 0.0);
        let w = wheel_at(n * 0.075);
        let along = Vector::new(s.cos(), s.sin(), 0.0);
        let tri = [
            -along * 0.2 - Vector::Z * 0.2,
            along * 0.2 - Vector::Z * 0.2,
            Vector::Z * 0.2,
        ];
        let (got, t, _) = w.on_face(tri, 0.005).unwrap();
        assert!((got - n).length() < 1e-5);
        assert!(t[0].dist.abs() < 1e-6 && t[0].ground.x.abs() < 1e-5);
    }

    #[test]
    fn a_crest_under_the_wheel_is_an_edge_contact_where_no_face_touches() {
        // Two faces falling away at 20° from a crest line running obliquely under the axle.
        let w = wheel_at(Vector::new(0.0, 0.0745, 0.0));
        let s = 20f32.to_radians();
        let crest = Vector::new(0.3, 0.0, 1.0).normalize();
        let across = Vector::Y.cross(crest).normalize();
        let down = |side: f32| (across * side * s.cos() - Vector::Y * s.sin()) * 0.1;
        let (q0, q1) = (-crest * 0.1, crest * 0.1);
        for side in [1.0, -1.0] {
            assert!(w.on_face([q0, q1, down(side)], 0.005).is_none());
        }
        let (n, t, count) = edge_contact(&w, q0, q1).unwrap();
        assert_eq!(count, 1);
        assert!((n - Vector::Y).length() < 1e-4, "normal {n}");
        assert!(
            (t[0].dist + 0.0005).abs() < 1e-5,
            "0.5 mm deep: {}",
            t[0].dist
        );
        assert!(
            t[0].ground.length() < 1e-4,
            "under the axle: {}",
            t[0].ground
        );
        // The far corners of both faces lie below the crest along the normal: a convex edge.
        assert!(strict_summit(
            t[0].ground,
            n,
            [Some(down(1.0)), Some(down(-1.0))]
        ));
    }

    #[test]
    fn a_crest_along_the_axle_is_a_line_contact_across_the_tread() {
        let w = wheel_at(Vector::new(0.0, 0.075, 0.0));
        let (n, t, count) =
            edge_contact(&w, Vector::new(0.0, 0.0, -0.1), Vector::new(0.0, 0.0, 0.1)).unwrap();
        assert_eq!(count, 2);
        assert!((n - Vector::Y).length() < 1e-6);
        assert!((t[0].ground.z + 0.025).abs() < 1e-6 && (t[1].ground.z - 0.025).abs() < 1e-6);
        // An edge whose closest point to the axle is its end is left to the vertex.
        let end = edge_contact(&w, Vector::new(0.01, 0.0, 0.0), Vector::new(0.1, 0.0, 0.0));
        assert!(end.is_none());
    }

    #[test]
    fn a_step_corner_is_a_vertex_contact_along_the_radius() {
        // Wheel against the corner of a step ahead of it, 30° up from straight ahead-down.
        let g = 60f32.to_radians();
        let w = wheel_at(Vector::ZERO);
        let corner = Vector::new(g.sin(), -g.cos(), 0.0) * 0.074;
        let (n, t) = w.on_point(corner, 0.005).unwrap();
        assert!(
            (t.dist + 0.001).abs() < 1e-6,
            "penetration 1 mm: {}",
            t.dist
        );
        assert!((n + corner.normalize()).length() < 1e-5);
        assert!(w.on_point(corner * 1.1, 0.005).is_none());
    }
}

#[cfg(test)]
mod completeness {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rapier3d::parry::shape::Triangle;

    /// How deep the triangles of `hf` under the wheel reach inside it, at their deepest point,
    /// found by sampling each triangle finely (the reference the analytic contacts must reach).
    fn sampled_depth(hf: &HeightField, cyl: &Cylinder, pose: &Pose, n: usize) -> Real {
        let a = (pose.rotation * Vector::Y).normalize();
        let aabb = cyl.compute_aabb(pose);
        let mut deepest = Real::NEG_INFINITY;
        hf.map_elements_in_local_aabb(&aabb, &mut |_, tri: &Triangle| {
            for i in 0..=n {
                for j in 0..=(n - i) {
                    let (u, v) = (i as Real / n as Real, j as Real / n as Real);
                    let q = tri.a + (tri.b - tri.a) * u + (tri.c - tri.a) * v - pose.translation;
                    let y = q.dot(a);
                    let depth = (cyl.radius - (q - a * y).length()).min(cyl.half_height - y.abs());
                    deepest = deepest.max(depth);
                }
            }
        });
        deepest
    }

    #[test]
    fn every_penetration_of_a_type_2_grid_is_reached_or_left_to_parry() {
        let mut t = rover_config::LaunchConfig::default().terrain;
        t.kind = rover_config::TerrainKind::Type2;
        let terrain = crate::terrain::Terrain::from_config(&t).unwrap();
        let col = terrain.collider().build();
        let hf = col.shape().as_heightfield().unwrap();
        let cyl = Cylinder::new(0.025, 0.075);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut checked, mut left, mut watched_spots) = (0, 0, 0);
        while checked < 300 {
            let (x, z) = (rng.random_range(-2.0..2.0), rng.random_range(-0.8..0.8));
            let yaw: Real = rng.random_range(0.0..std::f32::consts::TAU);
            let camber: Real = rng.random_range(-0.35..0.35);
            let axle = Vector::new(
                yaw.cos() * camber.cos(),
                camber.sin(),
                yaw.sin() * camber.cos(),
            );
            let rot = rapier3d::glamx::Quat::from_rotation_arc(Vector::Y, axle);
            // Lower the wheel onto the ground from above until it touches, then a little more.
            let mut pose = Pose::from_parts(Vector::new(x, 1.0, z), rot);
            let sink: Real = rng.random_range(0.0003..0.004);
            let (mut lo, mut hi) = (-0.5, 0.6);
            for _ in 0..24 {
                pose.translation.y = 0.5 * (lo + hi);
                if sampled_depth(hf, &cyl, &pose, 8) > sink {
                    lo = pose.translation.y;
                } else {
                    hi = pose.translation.y;
                }
            }
            pose.translation.y = hi;
            let truth = sampled_depth(hf, &cyl, &pose, 40);
            if truth.is_nan() || truth <= 0.0 {
                continue;
            }
            checked += 1;
            match grid_features(hf, &cyl, &pose, 0.005, None) {
                Err(spot) => {
                    left += 1;
                    if let Some(spot) = spot {
                        // A wheel left to parry for that spot stays while it is close, and is
                        // let go once the wheel is clear of it.
                        let watched = grid_features(hf, &cyl, &pose, 0.005, Some(spot));
                        assert!(watched.is_err(), "let go at {pose:?}");
                        let mut away = pose;
                        away.translation.y += 0.1;
                        let cleared = grid_features(hf, &cyl, &away, 0.005, Some(spot));
                        assert_ne!(cleared.err(), Some(Some(spot)), "kept at {away:?}");
                        // Lifted until its own contacts cover it again, the spot is still
                        // within RETURN_GAP_M: usually that keeps the wheel with parry.
                        let mut up = pose;
                        for _ in 0..15 {
                            up.translation.y += 1e-4;
                            if grid_features(hf, &cyl, &up, 0.005, None).is_ok() {
                                let kept = grid_features(hf, &cyl, &up, 0.005, Some(spot));
                                watched_spots += usize::from(kept.is_err());
                                break;
                            }
                        }
                    }
                }
                Ok(f) => {
                    let ours = f
                        .iter()
                        .flat_map(|f| f.touches[..f.count].iter().map(|t| -t.dist))
                        .fold(Real::NEG_INFINITY, Real::max);
                    assert!(
                        ours >= truth - 5e-4,
                        "penetration {truth} m at {pose:?}, deepest contact {ours} m: {f:?}"
                    );
                }
            }
        }
        assert!(
            left < checked / 4,
            "{left} of {checked} poses left to parry"
        );
        assert!(watched_spots > 0, "no wheel kept with parry by its spot");
    }
}
