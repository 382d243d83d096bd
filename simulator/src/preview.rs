//! PNG previews of a terrain (`rover terrain --preview PATH.png`): a side view drawn to scale for
//! the 2D kinds (flat, slope, type 1, profile files), a shaded height map seen from above for the
//! 3D kinds (type 2, heightmap files). Grid lines every 0.5 m; the rover's wheels (side view) or
//! footprint (map) at its start position show the scale. Friction patches are drawn in cyan:
//! outlined on the map, along the surface line of the side view.

use std::path::Path;

use rover_config::LaunchConfig;

use crate::error::SimError;
use crate::rover::Geometry;
use crate::terrain::Terrain;

/// What a preview shows.
#[derive(Debug, Clone, PartialEq)]
pub struct PreviewInfo {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Side view of a profile (true) or height map from above (false).
    pub profile: bool,
    /// x range shown (m).
    pub x_range: (f64, f64),
    /// y range (map) or z range (side view) shown (m).
    pub v_range: (f64, f64),
    /// Lowest and highest ground height (m).
    pub z_range: (f64, f64),
}

struct Image {
    w: usize,
    h: usize,
    px: Vec<[u8; 3]>,
}

impl Image {
    fn new(w: usize, h: usize, c: [u8; 3]) -> Self {
        Image {
            w,
            h,
            px: vec![c; w * h],
        }
    }
    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            self.px[y as usize * self.w + x as usize] = c;
        }
    }
    fn blend(&mut self, x: usize, y: usize, c: [u8; 3], a: f64) {
        let p = &mut self.px[y * self.w + x];
        for k in 0..3 {
            p[k] = (p[k] as f64 * (1.0 - a) + c[k] as f64 * a).round() as u8;
        }
    }
    fn circle(&mut self, cx: f64, cy: f64, r: f64, c: [u8; 3]) {
        let n = (r * 8.0).max(32.0) as usize;
        for k in 0..n {
            let t = std::f64::consts::TAU * k as f64 / n as f64;
            self.set(
                (cx + r * t.cos()).round() as i64,
                (cy + r * t.sin()).round() as i64,
                c,
            );
        }
    }
    fn write(&self, path: &Path) -> Result<(), SimError> {
        let err = |m: String| SimError::Preview {
            file: path.to_path_buf(),
            message: m,
        };
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        }
        let f = std::fs::File::create(path).map_err(|e| err(e.to_string()))?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(f), self.w as u32, self.h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| err(e.to_string()))?;
        let data: Vec<u8> = self.px.iter().flatten().copied().collect();
        wr.write_image_data(&data).map_err(|e| err(e.to_string()))?;
        wr.finish().map_err(|e| err(e.to_string()))
    }
}

/// Height colour ramp: blue-green low, ochre middle, white-ish high.
/// Colour of the friction patches (`terrain.friction_patches`) in both views.
const PATCH: [u8; 3] = [0, 200, 255];

fn ramp(t: f64) -> [f64; 3] {
    let stops = [
        (0.0, [40.0, 90.0, 140.0]),
        (0.3, [70.0, 140.0, 90.0]),
        (0.6, [190.0, 160.0, 90.0]),
        (0.85, [150.0, 100.0, 70.0]),
        (1.0, [240.0, 240.0, 235.0]),
    ];
    let t = t.clamp(0.0, 1.0);
    for w in stops.windows(2) {
        let (t0, c0) = w[0];
        let (t1, c1) = w[1];
        if t <= t1 {
            let f = (t - t0) / (t1 - t0);
            return [0, 1, 2].map(|k| c0[k] + f * (c1[k] - c0[k]));
        }
    }
    stops[4].1
}

/// Renders the terrain the launch description configures into a PNG at `path`.
pub fn preview(cfg: &LaunchConfig, path: &Path) -> Result<PreviewInfo, SimError> {
    let terrain = Terrain::from_config(&cfg.terrain)?;
    preview_terrain(&terrain, cfg, path)
}

/// Renders an already built terrain (extent from `cfg.terrain` where the terrain has none).
pub fn preview_terrain(
    terrain: &Terrain,
    cfg: &LaunchConfig,
    path: &Path,
) -> Result<PreviewInfo, SimError> {
    let t = &cfg.terrain;
    let (xr, yr) = match (terrain.grid(), terrain.profile()) {
        (Some(g), _) => (g.x_range(), g.y_range()),
        (None, Some(p)) => ((p.points[0].0, p.points[p.points.len() - 1].0), p.y_range),
        _ => (
            (t.origin_m[0], t.origin_m[0] + t.length_m),
            (t.origin_m[1], t.origin_m[1] + t.width_m),
        ),
    };
    let geom = Geometry::new(&cfg.rover);
    let (img, info) = if terrain.is_profile {
        side_view(terrain, &geom, cfg, xr)
    } else {
        map_view(terrain, &geom, cfg, xr, yr)
    };
    img.write(path)?;
    Ok(info)
}

fn side_view(
    terrain: &Terrain,
    geom: &Geometry,
    cfg: &LaunchConfig,
    xr: (f64, f64),
) -> (Image, PreviewInfo) {
    let y0 = cfg.sim.start_xy_m[1];
    let w = 1400usize;
    let scale = w as f64 / (xr.1 - xr.0);
    let n = w * 4;
    let mut zmin = f64::INFINITY;
    let mut zmax = f64::NEG_INFINITY;
    for k in 0..=n {
        let x = xr.0 + (xr.1 - xr.0) * k as f64 / n as f64;
        let z = terrain.height(x, y0);
        zmin = zmin.min(z);
        zmax = zmax.max(z);
    }
    let margin: f64 = 0.25;
    let v0 = zmin - 0.1;
    let v1 = zmax + margin.max(0.3 - (zmax - zmin));
    let h = (((v1 - v0) * scale).round() as usize).clamp(120, 1000);
    let scale_v = h as f64 / (v1 - v0);
    let scale = scale.min(scale_v);
    let mut img = Image::new(w, h, [250, 250, 252]);
    let to_px = |x: f64, z: f64| ((x - xr.0) * scale, h as f64 - (z - v0) * scale);
    for col in 0..w {
        let x = xr.0 + col as f64 / scale;
        let z = terrain.height(x, y0);
        let (_, py) = to_px(x, z);
        for row in 0..h {
            if row as f64 >= py {
                let depth = (row as f64 - py) / scale;
                let shade = (1.0 - (depth / 0.3).min(1.0) * 0.35) * 1.0;
                img.px[row * w + col] = [
                    (150.0 * shade) as u8,
                    (120.0 * shade) as u8,
                    (85.0 * shade) as u8,
                ];
            }
        }
    }
    grid_lines(&mut img, xr.0, xr.0 + w as f64 / scale, scale, true);
    let zs = (v0 / 0.5).ceil() as i64;
    for k in zs..=((v1 / 0.5).floor() as i64) {
        let (_, py) = to_px(xr.0, k as f64 * 0.5);
        let row = py.round() as i64;
        if (0..h as i64).contains(&row) {
            for col in 0..w {
                img.blend(col, row as usize, [120, 120, 140], 0.35);
            }
        }
    }
    // Surface line, in the patch colour where a friction patch lies along the start line.
    let mut prev: Option<(f64, f64)> = None;
    for k in 0..=n {
        let x = xr.0 + (xr.1 - xr.0) * k as f64 / n as f64;
        let p = to_px(x, terrain.height(x, y0));
        if let Some(q) = prev {
            let on_patch = cfg.terrain.friction_at(x, y0) != cfg.terrain.friction;
            line(&mut img, q, p, if on_patch { PATCH } else { [40, 30, 20] });
        }
        prev = Some(p);
    }
    // The rover's wheels at the start, resting on the ground.
    let yaw = cfg.sim.start_yaw_deg.to_radians();
    let sx = cfg.sim.start_xy_m[0];
    for a in &geom.axle {
        let x = sx + a.x * yaw.cos();
        let z = terrain.height(x, y0) + geom.radius;
        let (cx, cy) = to_px(x, z);
        img.circle(cx, cy, geom.radius * scale, [200, 30, 30]);
    }
    let info = PreviewInfo {
        width: w as u32,
        height: h as u32,
        profile: true,
        x_range: xr,
        v_range: (v0, v1),
        z_range: (zmin, zmax),
    };
    (img, info)
}

fn grid_lines(img: &mut Image, x0: f64, x1: f64, scale: f64, vertical: bool) {
    if !vertical {
        return;
    }
    let h = img.h;
    for k in ((x0 / 0.5).ceil() as i64)..=((x1 / 0.5).floor() as i64) {
        let col = ((k as f64 * 0.5 - x0) * scale).round() as i64;
        if (0..img.w as i64).contains(&col) {
            let a = if k % 2 == 0 { 0.45 } else { 0.25 };
            for row in 0..h {
                img.blend(col as usize, row, [120, 120, 140], a);
            }
        }
    }
}

fn line(img: &mut Image, a: (f64, f64), b: (f64, f64), c: [u8; 3]) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let x = a.0 + t * (b.0 - a.0);
        let y = a.1 + t * (b.1 - a.1);
        img.set(x.round() as i64, y.round() as i64, c);
        img.set(x.round() as i64, y.round() as i64 + 1, c);
    }
}

fn map_view(
    terrain: &Terrain,
    geom: &Geometry,
    cfg: &LaunchConfig,
    xr: (f64, f64),
    yr: (f64, f64),
) -> (Image, PreviewInfo) {
    let w = 1400usize;
    let scale = w as f64 / (xr.1 - xr.0);
    let h = (((yr.1 - yr.0) * scale).round() as usize).clamp(50, 2000);
    let mut zmin = f64::INFINITY;
    let mut zmax = f64::NEG_INFINITY;
    let mut zs = vec![0.0; w * h];
    for row in 0..h {
        for col in 0..w {
            let x = xr.0 + (col as f64 + 0.5) / scale;
            let y = yr.1 - (row as f64 + 0.5) / scale;
            let z = terrain.height(x, y);
            zs[row * w + col] = z;
            zmin = zmin.min(z);
            zmax = zmax.max(z);
        }
    }
    let span = (zmax - zmin).max(1e-6);
    let mut img = Image::new(w, h, [0, 0, 0]);
    // Light from the north-west, 45° up.
    let light = rapier3d::glamx::DVec3::new(-1.0, 1.0, 1.4).normalize();
    for row in 0..h {
        for col in 0..w {
            let x = xr.0 + (col as f64 + 0.5) / scale;
            let y = yr.1 - (row as f64 + 0.5) / scale;
            let n = terrain.normal(x, y);
            let shade = 0.45 + 0.55 * n.dot(light).max(0.0);
            let c = ramp((zs[row * w + col] - zmin) / span);
            img.px[row * w + col] = c.map(|v| (v * shade).clamp(0.0, 255.0) as u8);
        }
    }
    grid_lines(&mut img, xr.0, xr.1, scale, true);
    for k in ((yr.0 / 0.5).ceil() as i64)..=((yr.1 / 0.5).floor() as i64) {
        let row = ((yr.1 - k as f64 * 0.5) * scale).round() as i64;
        if (0..h as i64).contains(&row) {
            let a = if k % 2 == 0 { 0.45 } else { 0.25 };
            for col in 0..w {
                img.blend(col, row as usize, [120, 120, 140], a);
            }
        }
    }
    // Friction patches, outlined.
    for p in &cfg.terrain.friction_patches {
        // Clamped just outside the image: a patch may reach far beyond the terrain.
        let px = |x: f64| ((x - xr.0) * scale).clamp(-2.0, w as f64 + 2.0);
        let py = |y: f64| ((yr.1 - y) * scale).clamp(-2.0, h as f64 + 2.0);
        let c = [
            (px(p.x_m[0]), py(p.y_m[0])),
            (px(p.x_m[1]), py(p.y_m[0])),
            (px(p.x_m[1]), py(p.y_m[1])),
            (px(p.x_m[0]), py(p.y_m[1])),
        ];
        for k in 0..4 {
            line(&mut img, c[k], c[(k + 1) % 4], PATCH);
        }
    }
    // The rover's wheels at the start, seen from above.
    let yaw = cfg.sim.start_yaw_deg.to_radians();
    let [sx, sy] = cfg.sim.start_xy_m;
    let (c, s) = (yaw.cos(), yaw.sin());
    for a in &geom.axle {
        let x = sx + a.x * c - a.y * s;
        let y = sy + a.x * s + a.y * c;
        let px = (x - xr.0) * scale;
        let py = (yr.1 - y) * scale;
        let (hx, hy) = (geom.radius * scale, 0.5 * geom.width * scale);
        let corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
            .map(|(u, v)| (px + u * c - v * s, py - (u * s + v * c)));
        for k in 0..4 {
            line(&mut img, corners[k], corners[(k + 1) % 4], [220, 30, 30]);
        }
    }
    let info = PreviewInfo {
        width: w as u32,
        height: h as u32,
        profile: false,
        x_range: xr,
        v_range: yr,
        z_range: (zmin, zmax),
    };
    (img, info)
}
