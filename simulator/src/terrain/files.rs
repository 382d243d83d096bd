//! Terrain files: the `profile` and `heightmap` CSV loaders and the limits they enforce, so a
//! bad or oversized file is refused with its line before anything is built.

use std::path::Path;

use super::HeightGrid;
use crate::error::SimError;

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

/// Reads a terrain file: a regular file of at most [`MAX_FILE_BYTES`] (a FIFO or a device is
/// refused at once).
pub(super) fn read_limited(path: &Path) -> Result<String, SimError> {
    rover_config::input::read_text(path, MAX_FILE_BYTES).map_err(|source| SimError::Read {
        file: path.to_path_buf(),
        source,
    })
}

/// Lines that carry data: 1-based line number and trimmed text; blank lines and `#` comments
/// are skipped, and so is a UTF-8 byte-order mark before the first line (spreadsheets write one).
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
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
