//! The ground: flat, a uniform slope, the paper's two generated kinds, or a user's file.
//!
//! | `terrain.kind` | what is built | rapier shape |
//! | --- | --- | --- |
//! | `flat` | the plane z = 0 | box, top face at z = 0 |
//! | `slope` | the plane z = x·tan(`slope_deg`), rising along +x | rotated box |
//! | `type1` | seeded 2D profile (x, z), extruded across y (Fig. 6) | heightfield |
//! | `type2` | seeded 3D heightfield: steps, sinus, circles, particle deposition (Fig. 8) | heightfield |
//! | `profile` | CSV with header `x,z`, x strictly increasing, extruded across y | heightfield |
//! | `heightmap` | CSV of z values, rows along y, columns along x | heightfield |
//!
//! Generated and file terrains cover `length_m` × `width_m` from `origin_m` (file profiles take
//! their x range from the file). Generated terrains keep 1.5 m of flat ground after the origin
//! edge so the rover can be dropped and settled (the default origin is 1 m behind the start);
//! their features then span about 2 m (type 1) or 3.5 m (type 2) along x. The same
//! `terrain.seed` always gives the same heights, bit for bit.
//!
//! Heightfields use `FIX_INTERNAL_EDGES` so a wheel rolling across triangle edges on a flat
//! part feels no bumps. A profile is resampled at `spacing_m` (corners between samples are cut).

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::glamx::DVec3;
use rapier3d::prelude::*;
use rover_config::TerrainKind;

use crate::error::SimError;
use crate::math::{f3, fq, smoothstep};

/// Largest terrain file accepted (bytes).
pub const MAX_FILE_BYTES: u64 = 128 << 20;
/// Largest number of heightmap samples accepted (rows × columns).
pub const MAX_HEIGHTMAP_SAMPLES: usize = 4_000_000;
/// Largest number of profile points accepted, in the file and after resampling.
pub const MAX_PROFILE_POINTS: usize = 1_000_000;
/// Largest height a terrain file may give, either way (m): |z| ≤ this.
pub const MAX_FILE_HEIGHT_M: f64 = 100.0;
/// Largest x a profile file may give, either way (m): |x| ≤ this (the world is simulated in
/// f32, whose steps are 0.06 mm at 1 km).
pub const MAX_PROFILE_X_M: f64 = 1000.0;
/// Range of the x step between consecutive points of a profile file (m), to within 1 nm (the
/// rounding of decimal x values).
pub const PROFILE_STEP_M: (f64, f64) = (0.001, 100.0);

/// Flat ground kept after the origin edge of generated terrains (m).
pub const RUN_UP_M: f64 = 1.5;
/// Length of the featured part of a type-1 profile (m).
pub const TYPE1_FEATURES_M: f64 = 2.0;
/// Highest point of a type-1 profile above its start (m).
pub const TYPE1_MAX_HEIGHT_M: f64 = 0.5;
/// Steepest segment of a type-1 profile (degrees).
pub const TYPE1_MAX_SLOPE_DEG: f64 = 25.0;
/// Length of the featured part of a type-2 heightfield (m).
pub const TYPE2_FEATURES_M: f64 = 3.5;

/// A regular grid of heights: sample (ix, iy) sits at (origin.x + ix·dx, origin.y + iy·dy).
#[derive(Debug, Clone, PartialEq)]
pub struct HeightGrid {
    /// World position of sample (0, 0).
    pub origin: [f64; 2],
    /// Spacing along x.
    pub dx: f64,
    /// Spacing along y.
    pub dy: f64,
    /// Samples along x (≥ 2).
    pub nx: usize,
    /// Samples along y (≥ 2).
    pub ny: usize,
    /// Heights, row-major: `z[iy * nx + ix]`.
    pub z: Vec<f64>,
}

impl HeightGrid {
    fn at(&self, ix: usize, iy: usize) -> f64 {
        self.z[iy * self.nx + ix]
    }

    /// Height at (x, y), interpolated on the same triangles rapier's heightfield uses; outside the
    /// grid the nearest edge value.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let gx = ((x - self.origin[0]) / self.dx).clamp(0.0, (self.nx - 1) as f64);
        let gy = ((y - self.origin[1]) / self.dy).clamp(0.0, (self.ny - 1) as f64);
        // The heightfield's local rows run along −y (see `collider`): row i = ny − 1 − iy.
        let v = (self.ny - 1) as f64 - gy;
        let j = (gx.floor() as usize).min(self.nx - 2);
        let i = (v.floor() as usize).min(self.ny - 2);
        let fu = gx - j as f64;
        let fv = v - i as f64;
        let h = |i: usize, j: usize| self.at(j, self.ny - 1 - i);
        let (h00, h10, h01, h11) = (h(i, j), h(i + 1, j), h(i, j + 1), h(i + 1, j + 1));
        if fu + fv <= 1.0 {
            h00 + fv * (h10 - h00) + fu * (h01 - h00)
        } else {
            h11 + (1.0 - fv) * (h01 - h11) + (1.0 - fu) * (h10 - h11)
        }
    }

    /// Lowest and highest sample.
    pub fn z_range(&self) -> (f64, f64) {
        self.z
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &z| {
                (lo.min(z), hi.max(z))
            })
    }

    /// x extent.
    pub fn x_range(&self) -> (f64, f64) {
        (
            self.origin[0],
            self.origin[0] + (self.nx - 1) as f64 * self.dx,
        )
    }

    /// y extent.
    pub fn y_range(&self) -> (f64, f64) {
        (
            self.origin[1],
            self.origin[1] + (self.ny - 1) as f64 * self.dy,
        )
    }
}

/// The shape of the ground.
#[derive(Debug, Clone, PartialEq)]
pub enum Ground {
    /// z = 0 everywhere.
    Flat,
    /// z = x·tan(angle), angle in radians.
    Slope {
        /// Uphill angle along +x (rad).
        angle: f64,
    },
    /// A 2D profile z(x), extruded across y: a strip of triangles through its vertices.
    Profile(Profile),
    /// A heightfield.
    Grid(HeightGrid),
}

/// A 2D profile: straight segments between `points` (x strictly increasing), extruded over
/// `y_range`; beyond its ends the end heights continue.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// Vertices (x, z).
    pub points: Vec<(f64, f64)>,
    /// Extent across y.
    pub y_range: (f64, f64),
}

/// The terrain of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    /// What the launch file asked for.
    pub kind: TerrainKind,
    /// Its shape.
    pub ground: Ground,
    /// Whether the heights vary along x only (a 2D profile extruded across y).
    pub is_profile: bool,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// The file it came from, if any.
    pub source: Option<PathBuf>,
}

impl Terrain {
    /// Builds the terrain the launch file describes (reads its file, if any).
    pub fn from_config(t: &rover_config::Terrain) -> Result<Self, SimError> {
        let (ground, is_profile, source) = match t.kind {
            TerrainKind::Flat => (Ground::Flat, true, None),
            TerrainKind::Slope => (
                Ground::Slope {
                    angle: t.slope_deg.to_radians(),
                },
                true,
                None,
            ),
            TerrainKind::Type1 => (Ground::Profile(generate_type1(t)), true, None),
            TerrainKind::Type2 => {
                let (nx, ny) = grid_counts(t);
                if nx.saturating_mul(ny) > MAX_HEIGHTMAP_SAMPLES {
                    return Err(SimError::config(
                        "terrain.spacing_m",
                        format!(
                            "a {} m x {} m type-2 grid at {} m spacing has {nx} x {ny} samples \
                             (at most {MAX_HEIGHTMAP_SAMPLES})",
                            t.length_m, t.width_m, t.spacing_m
                        ),
                    ));
                }
                (Ground::Grid(generate_type2(t)), false, None)
            }
            TerrainKind::Profile => {
                let path = PathBuf::from(&t.file);
                let text = read_limited(&path)?;
                let points = parse_profile(&path, &text)?;
                (
                    Ground::Profile(Profile {
                        points,
                        y_range: (t.origin_m[1], t.origin_m[1] + t.width_m),
                    }),
                    true,
                    Some(path),
                )
            }
            TerrainKind::Heightmap => {
                let path = PathBuf::from(&t.file);
                let text = read_limited(&path)?;
                (
                    Ground::Grid(parse_heightmap(&path, &text, t)?),
                    false,
                    Some(path),
                )
            }
        };
        if !(t.friction.is_finite() && t.friction >= 0.0) {
            return Err(SimError::config(
                "terrain.friction",
                "must be a finite, non-negative number",
            ));
        }
        Ok(Terrain {
            kind: t.kind,
            ground,
            is_profile,
            friction: t.friction,
            source,
        })
    }

    /// Ground height at (x, y).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        match &self.ground {
            Ground::Flat => 0.0,
            Ground::Slope { angle } => x * angle.tan(),
            Ground::Profile(p) => interp_profile(&p.points, x),
            Ground::Grid(g) => g.height(x, y),
        }
    }

    /// Upward unit normal at (x, y) (central differences over 1 cm, exact for planes).
    pub fn normal(&self, x: f64, y: f64) -> DVec3 {
        match &self.ground {
            Ground::Flat => DVec3::Z,
            Ground::Slope { angle } => DVec3::new(-angle.sin(), 0.0, angle.cos()),
            Ground::Profile(_) | Ground::Grid(_) => {
                let e = 0.01;
                let gx = (self.height(x + e, y) - self.height(x - e, y)) / (2.0 * e);
                let gy = (self.height(x, y + e) - self.height(x, y - e)) / (2.0 * e);
                DVec3::new(-gx, -gy, 1.0).normalize()
            }
        }
    }

    /// The (x, y) ranges the ground covers (m), or `None` when it is unbounded (flat, slope).
    pub fn extent(&self) -> Option<([f64; 2], [f64; 2])> {
        match &self.ground {
            Ground::Flat | Ground::Slope { .. } => None,
            Ground::Profile(p) => {
                let x0 = p.points.first().map_or(0.0, |q| q.0);
                let x1 = p.points.last().map_or(0.0, |q| q.0);
                Some(([x0, x1], [p.y_range.0, p.y_range.1]))
            }
            Ground::Grid(g) => {
                let (x, y) = (g.x_range(), g.y_range());
                Some(([x.0, x.1], [y.0, y.1]))
            }
        }
    }

    /// Where the terrain came from, for messages: its file, or its kind.
    pub fn describe(&self) -> String {
        match &self.source {
            Some(f) => format!("terrain.file `{}`", f.display()),
            None => format!("the {} terrain", format!("{:?}", self.kind).to_lowercase()),
        }
    }

    /// The profile, if the ground is one.
    pub fn profile(&self) -> Option<&Profile> {
        match &self.ground {
            Ground::Profile(p) => Some(p),
            _ => None,
        }
    }

    /// The heightfield, if the ground is one.
    pub fn grid(&self) -> Option<&HeightGrid> {
        match &self.ground {
            Ground::Grid(g) => Some(g),
            _ => None,
        }
    }

    /// The rapier collider of this ground (fixed, friction set, in the terrain collision group).
    pub(crate) fn collider(&self) -> ColliderBuilder {
        let builder = match &self.ground {
            Ground::Flat => ColliderBuilder::new(SharedShape::halfspace(Vector::Z)),
            Ground::Slope { angle } => {
                let n = DVec3::new(-angle.sin(), 0.0, angle.cos());
                ColliderBuilder::new(SharedShape::halfspace(f3(n).normalize()))
            }
            Ground::Profile(p) => {
                let (y0, y1) = p.y_range;
                let mut v = Vec::with_capacity(2 * p.points.len());
                for &(x, z) in &p.points {
                    v.push(Vector::new(x as Real, y0 as Real, z as Real));
                    v.push(Vector::new(x as Real, y1 as Real, z as Real));
                }
                let mut idx = Vec::with_capacity(2 * p.points.len());
                for i in 0..p.points.len().saturating_sub(1) as u32 {
                    let (a, c, b, d) = (2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3);
                    idx.push([a, b, c]);
                    idx.push([b, d, c]);
                }
                match ColliderBuilder::trimesh_with_flags(v, idx, TriMeshFlags::FIX_INTERNAL_EDGES)
                {
                    Ok(b) => b,
                    // Unreachable for a validated profile (≥ 2 points, x increasing); a flat
                    // ground keeps the run going rather than panicking.
                    Err(_) => ColliderBuilder::new(SharedShape::halfspace(Vector::Z)),
                }
            }
            Ground::Grid(g) => {
                let nrows = g.ny;
                let ncols = g.nx;
                let mut data: Vec<Real> = vec![0.0; nrows * ncols];
                for i in 0..nrows {
                    for j in 0..ncols {
                        data[i + j * nrows] = g.at(j, g.ny - 1 - i) as Real;
                    }
                }
                let heights = Array2::new(nrows, ncols, data);
                let lx = (g.nx - 1) as f64 * g.dx;
                let ly = (g.ny - 1) as f64 * g.dy;
                let centre = DVec3::new(g.origin[0] + 0.5 * lx, g.origin[1] + 0.5 * ly, 0.0);
                let rot = rapier3d::glamx::DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
                ColliderBuilder::heightfield_with_flags(
                    heights,
                    Vector::new(lx as Real, 1.0, ly as Real),
                    HeightFieldFlags::FIX_INTERNAL_EDGES,
                )
                .position(Pose::from_parts(f3(centre), fq(rot)))
            }
        };
        builder.friction(self.friction as Real)
    }
}

fn read_limited(path: &Path) -> Result<String, SimError> {
    let meta = std::fs::metadata(path).map_err(|source| SimError::Read {
        file: path.to_path_buf(),
        source,
    })?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(SimError::file(
            path,
            0,
            format!(
                "file too large: {} bytes (at most {MAX_FILE_BYTES})",
                meta.len()
            ),
        ));
    }
    std::fs::read_to_string(path).map_err(|source| SimError::Read {
        file: path.to_path_buf(),
        source,
    })
}

/// Lines that carry data: 1-based line number and trimmed text; blank lines and `#` comments
/// are skipped.
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

fn parse_number(path: &Path, line: usize, field: &str, what: &str) -> Result<f64, SimError> {
    let v: f64 = field.trim().parse().map_err(|_| {
        SimError::file(
            path,
            line,
            format!("{what}: `{}` is not a number", field.trim()),
        )
    })?;
    if !v.is_finite() {
        return Err(SimError::file(
            path,
            line,
            format!("{what}: `{}` is not finite", field.trim()),
        ));
    }
    Ok(v)
}

/// A parsed value of a terrain file within `[-limit, limit]`, else an error naming the line.
fn within(path: &Path, line: usize, what: &str, v: f64, limit: f64) -> Result<f64, SimError> {
    if v.abs() <= limit {
        Ok(v)
    } else {
        Err(SimError::file(
            path,
            line,
            format!("{what}: {v} m is outside [-{limit}, {limit}] m"),
        ))
    }
}

/// Parses a profile CSV (`x,z` header, then one `x,z` pair per line): |z| ≤
/// [`MAX_FILE_HEIGHT_M`], |x| ≤ [`MAX_PROFILE_X_M`], x increasing by a step within
/// [`PROFILE_STEP_M`].
pub fn parse_profile(path: &Path, text: &str) -> Result<Vec<(f64, f64)>, SimError> {
    let mut lines = data_lines(text);
    let Some((hl, header)) = lines.next() else {
        return Err(SimError::file(
            path,
            0,
            "empty profile: expected a header `x,z` and at least two points",
        ));
    };
    let cols: Vec<String> = header
        .split(',')
        .map(|s| s.trim().to_ascii_lowercase())
        .collect();
    if cols != ["x", "z"] {
        return Err(SimError::file(
            path,
            hl,
            format!("expected the header `x,z`, found `{header}`"),
        ));
    }
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for (ln, l) in lines {
        let f: Vec<&str> = l.split(',').collect();
        if f.len() != 2 {
            return Err(SimError::file(
                path,
                ln,
                format!("expected 2 values `x,z`, found {}", f.len()),
            ));
        }
        let x = parse_number(path, ln, f[0], "x")?;
        let z = parse_number(path, ln, f[1], "z")?;
        within(path, ln, "x", x, MAX_PROFILE_X_M)?;
        within(path, ln, "z", z, MAX_FILE_HEIGHT_M)?;
        if let Some(&(px, _)) = pts.last() {
            if x <= px {
                return Err(SimError::file(
                    path,
                    ln,
                    format!("x must be strictly increasing: {x} follows {px}"),
                ));
            }
            let (lo, hi) = PROFILE_STEP_M;
            if !(lo - 1e-9..=hi + 1e-9).contains(&(x - px)) {
                return Err(SimError::file(
                    path,
                    ln,
                    format!(
                        "x step {} m (from {px} to {x}) is outside [{lo}, {hi}] m",
                        x - px
                    ),
                ));
            }
        }
        if pts.len() >= MAX_PROFILE_POINTS {
            return Err(SimError::file(
                path,
                ln,
                format!("too many points (at most {MAX_PROFILE_POINTS})"),
            ));
        }
        pts.push((x, z));
    }
    if pts.len() < 2 {
        return Err(SimError::file(
            path,
            0,
            format!("a profile needs at least two points, found {}", pts.len()),
        ));
    }
    Ok(pts)
}

/// Linear interpolation in a strictly increasing polyline (clamped at its ends).
pub fn interp_profile(pts: &[(f64, f64)], x: f64) -> f64 {
    if x <= pts[0].0 {
        return pts[0].1;
    }
    let last = pts[pts.len() - 1];
    if x >= last.0 {
        return last.1;
    }
    let k = pts.partition_point(|p| p.0 <= x);
    let (x0, z0) = pts[k - 1];
    let (x1, z1) = pts[k];
    z0 + (z1 - z0) * (x - x0) / (x1 - x0)
}

/// Parses a heightmap CSV: rows along y (first row at `origin_m[1]`), columns along x, every
/// |z| ≤ [`MAX_FILE_HEIGHT_M`]; the spacing is `terrain.spacing_m`.
pub fn parse_heightmap(
    path: &Path,
    text: &str,
    t: &rover_config::Terrain,
) -> Result<HeightGrid, SimError> {
    let mut z: Vec<f64> = Vec::new();
    let mut nx = 0usize;
    let mut ny = 0usize;
    for (ln, l) in data_lines(text) {
        let fields: Vec<&str> = l.split(',').collect();
        if ny == 0 {
            nx = fields.len();
            if nx < 2 {
                return Err(SimError::file(
                    path,
                    ln,
                    format!("a heightmap row needs at least 2 values, found {nx}"),
                ));
            }
        } else if fields.len() != nx {
            return Err(SimError::file(
                path,
                ln,
                format!(
                    "ragged row: {} values where the first row has {nx}",
                    fields.len()
                ),
            ));
        }
        if (ny + 1) * nx > MAX_HEIGHTMAP_SAMPLES {
            return Err(SimError::file(
                path,
                ln,
                format!("heightmap too large (at most {MAX_HEIGHTMAP_SAMPLES} samples)"),
            ));
        }
        for (c, f) in fields.iter().enumerate() {
            let what = format!("column {}", c + 1);
            let v = parse_number(path, ln, f, &what)?;
            z.push(within(path, ln, &what, v, MAX_FILE_HEIGHT_M)?);
        }
        ny += 1;
    }
    if ny == 0 {
        return Err(SimError::file(
            path,
            0,
            "empty heightmap: no rows of z values",
        ));
    }
    if ny < 2 {
        return Err(SimError::file(
            path,
            0,
            "a heightmap needs at least 2 rows, found 1",
        ));
    }
    Ok(HeightGrid {
        origin: t.origin_m,
        dx: t.spacing_m,
        dy: t.spacing_m,
        nx,
        ny,
        z,
    })
}

fn grid_counts(t: &rover_config::Terrain) -> (usize, usize) {
    let nx = ((t.length_m / t.spacing_m).round() as usize + 1).max(2);
    let ny = ((t.width_m / t.spacing_m).round() as usize + 1).max(2);
    (nx, ny)
}

/// The vertices of a seeded type-1 profile: flat run-up, ~2 m of straight segments 12–40 cm
/// long with random slopes (|slope| ≤ 25°, mostly climbing over the first half and descending
/// over the second, heights within [0, 0.5] m), then flat again.
pub fn type1_vertices(t: &rover_config::Terrain) -> Vec<(f64, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(t.seed ^ 0x7970_6531); // "ype1"
    let x0 = t.origin_m[0];
    let x_end = x0 + t.length_m;
    let dx = t.spacing_m;
    let snap = |x: f64| x0 + ((x - x0) / dx).round() * dx;
    let xs = snap(x0 + RUN_UP_M.min(0.4 * t.length_m));
    let xf = snap((xs + TYPE1_FEATURES_M).min(x_end - 0.3 * (x_end - xs)));
    let mut v = vec![(x0, 0.0), (xs, 0.0)];
    let (mut x, mut h) = (xs, 0.0f64);
    let tmax = TYPE1_MAX_SLOPE_DEG.to_radians().tan();
    while x < xf - 1e-9 {
        let len = rng.random_range(0.12..0.40f64);
        let nx = snap((x + len).min(xf)).max(x + dx);
        let seg = nx - x;
        // A hill: mostly up over the first half of the features, mostly down after.
        let up = if x < 0.5 * (xs + xf) { 0.8 } else { 0.25 };
        let mut g = if rng.random_bool(0.15) {
            0.0
        } else {
            let mag = rng.random_range(0.1 * tmax..tmax);
            if rng.random_bool(up) { mag } else { -mag }
        };
        // Reflect a segment that would leave the height envelope.
        if h + g * seg < 0.0 || h + g * seg > TYPE1_MAX_HEIGHT_M {
            g = -g;
        }
        h = (h + g * seg).clamp(0.0, TYPE1_MAX_HEIGHT_M);
        x = nx;
        v.push((x, h));
    }
    if x_end > x + 1e-9 {
        v.push((x_end, h));
    }
    v
}

/// Seeded type-1 terrain (Fig. 6): a 2D profile extruded across y.
pub fn generate_type1(t: &rover_config::Terrain) -> Profile {
    Profile {
        points: type1_vertices(t),
        y_range: (t.origin_m[1], t.origin_m[1] + t.width_m),
    }
}

/// Seeded type-2 terrain (Fig. 8): steps, sinus, circles and particle deposition on a grid.
pub fn generate_type2(t: &rover_config::Terrain) -> HeightGrid {
    let mut rng = ChaCha8Rng::seed_from_u64(t.seed ^ 0x7970_6532); // "ype2"
    let (nx, ny) = grid_counts(t);
    let d = t.spacing_m;
    let [ox, oy] = t.origin_m;
    let xs = ox + RUN_UP_M.min(0.4 * t.length_m);
    let xe = (xs + TYPE2_FEATURES_M).min(ox + t.length_m - 0.2);
    let ys = (oy + 0.15, oy + t.width_m - 0.15);
    let mut z = vec![0.0f64; nx * ny];
    let pos = |ix: usize, iy: usize| (ox + ix as f64 * d, oy + iy as f64 * d);
    let ramp = |x: f64| smoothstep(xs - 0.1, xs + 0.3, x);

    // Sinus: two plane waves of a few centimetres.
    let waves: Vec<(f64, f64, f64, f64)> = (0..2)
        .map(|_| {
            let amp = rng.random_range(0.01..0.03);
            let lambda = rng.random_range(0.5..1.5);
            let dir = rng.random_range(-1.2..1.2f64);
            let phase = rng.random_range(0.0..std::f64::consts::TAU);
            (amp, lambda, dir, phase)
        })
        .collect();
    // Steps: straight edges across the track, slightly skewed, up or down.
    let n_steps = rng.random_range(2..=4);
    let mut level = 0.0f64;
    let steps: Vec<(f64, f64, f64)> = (0..n_steps)
        .map(|k| {
            let xk = xs
                + 0.3
                + (xe - xs - 0.5) * (k as f64 + rng.random_range(0.2..0.8)) / n_steps as f64;
            let skew = rng.random_range(-0.35..0.35f64);
            let mut hk = rng.random_range(0.02..0.06);
            if level + hk > 0.15 || (level > 0.0 && rng.random_bool(0.4)) {
                hk = -hk;
            }
            level += hk;
            (xk, skew, hk)
        })
        .collect();
    // Circles: flat-topped mounds and pits with a rounded rim.
    let n_circles = rng.random_range(4..=8);
    let circles: Vec<(f64, f64, f64, f64)> = (0..n_circles)
        .map(|_| {
            let cx = rng.random_range(xs + 0.2..xe);
            let cy = rng.random_range(ys.0..ys.1);
            let r = rng.random_range(0.1..0.35);
            let mut h = rng.random_range(0.03..0.09);
            if rng.random_bool(0.3) {
                h = -h;
            }
            (cx, cy, r, h)
        })
        .collect();
    for iy in 0..ny {
        for ix in 0..nx {
            let (x, y) = pos(ix, iy);
            let mut h = 0.0;
            for &(amp, lambda, dir, phase) in &waves {
                let s = x * dir.cos() + y * dir.sin();
                h += amp * (std::f64::consts::TAU * s / lambda + phase).sin();
            }
            h *= ramp(x);
            for &(xk, skew, hk) in &steps {
                // Sharp edge (one grid cell wide).
                let dist = (x - xk) - skew * (y - oy - 0.5 * t.width_m);
                h += hk * smoothstep(-0.5 * d, 0.5 * d, dist);
            }
            for &(cx, cy, r, hc) in &circles {
                let rr = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt();
                let rim = 0.05f64.min(0.5 * r);
                h += hc * (1.0 - smoothstep(r - rim, r, rr));
            }
            z[iy * nx + ix] = h;
        }
    }
    // Particle deposition: grains dropped around a few centres slide downhill while the slope
    // to their lowest neighbour is steeper than the angle of repose, then stay.
    let grain = 0.004;
    let repose = 35f64.to_radians().tan() * d;
    let n_piles = rng.random_range(3..=6);
    for _ in 0..n_piles {
        let cx = rng.random_range(xs + 0.2..xe);
        let cy = rng.random_range(ys.0..ys.1);
        let sigma = rng.random_range(0.05..0.15);
        let grains = rng.random_range(400..1200);
        for _ in 0..grains {
            // Box–Muller for a Gaussian spread around the centre.
            let u1: f64 = rng.random_range(1e-12..1.0);
            let u2: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let rad = sigma * (-2.0 * u1.ln()).sqrt();
            let (px, py) = (cx + rad * u2.cos(), cy + rad * u2.sin());
            let mut ix = (((px - ox) / d).round().max(0.0) as usize).min(nx - 1);
            let mut iy = (((py - oy) / d).round().max(0.0) as usize).min(ny - 1);
            for _ in 0..64 {
                let here = z[iy * nx + ix];
                let mut best = (here, ix, iy);
                for (ddx, ddy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let jx = ix as i64 + ddx;
                    let jy = iy as i64 + ddy;
                    if jx < 0 || jy < 0 || jx >= nx as i64 || jy >= ny as i64 {
                        continue;
                    }
                    let hz = z[jy as usize * nx + jx as usize];
                    if hz < best.0 {
                        best = (hz, jx as usize, jy as usize);
                    }
                }
                if here - best.0 > repose {
                    ix = best.1;
                    iy = best.2;
                } else {
                    break;
                }
            }
            if pos(ix, iy).0 >= xs {
                z[iy * nx + ix] += grain;
            }
        }
    }
    HeightGrid {
        origin: t.origin_m,
        dx: d,
        dy: d,
        nx,
        ny,
        z,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(kind: TerrainKind) -> rover_config::Terrain {
        rover_config::Terrain {
            kind,
            ..Default::default()
        }
    }

    #[test]
    fn grid_height_interpolates_its_samples() {
        let g = generate_type2(&cfg(TerrainKind::Type2));
        for (ix, iy) in [(0, 0), (10, 3), (200, 77), (g.nx - 1, g.ny - 1)] {
            let x = g.origin[0] + ix as f64 * g.dx;
            let y = g.origin[1] + iy as f64 * g.dy;
            assert!((g.height(x, y) - g.at(ix, iy)).abs() < 1e-9);
        }
    }

    #[test]
    fn an_oversized_type2_grid_is_refused_by_its_spacing() {
        let mut c = cfg(TerrainKind::Type2);
        c.spacing_m = 0.001;
        c.length_m = 100.0;
        let e = Terrain::from_config(&c).unwrap_err().to_string();
        assert!(e.contains("terrain.spacing_m"), "{e}");
    }

    #[test]
    fn generators_are_seeded() {
        let mut c = cfg(TerrainKind::Type2);
        let a = generate_type2(&c);
        assert_eq!(a, generate_type2(&c));
        c.seed = 2;
        assert_ne!(a, generate_type2(&c));
        let mut c1 = cfg(TerrainKind::Type1);
        let v = type1_vertices(&c1);
        assert_eq!(v, type1_vertices(&c1));
        c1.seed = 9;
        assert_ne!(v, type1_vertices(&c1));
    }

    #[test]
    fn type1_stays_in_its_envelope() {
        for seed in 0..20 {
            let mut c = cfg(TerrainKind::Type1);
            c.seed = seed;
            let v = type1_vertices(&c);
            let tmax = TYPE1_MAX_SLOPE_DEG.to_radians().tan() + 1e-9;
            let mut hmax = 0.0f64;
            for w in v.windows(2) {
                assert!(w[1].0 > w[0].0);
                assert!(((w[1].1 - w[0].1) / (w[1].0 - w[0].0)).abs() <= tmax);
                hmax = hmax.max(w[1].1);
                assert!((0.0..=TYPE1_MAX_HEIGHT_M + 1e-9).contains(&w[1].1));
            }
            assert!(v.len() > 6, "seed {seed}: only {} vertices", v.len());
            assert!(hmax > 0.1, "seed {seed}: flat profile");
        }
    }
}
