//! Small fixed-size vector helpers for the body-frame geometry (no heap, no nalgebra types in
//! the hot path).

/// A body-frame vector (x forward, y left, z up).
pub type V3 = [f64; 3];

pub use shm_types::GRAVITY;

pub(crate) fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn scale(s: f64, a: V3) -> V3 {
    [s * a[0], s * a[1], s * a[2]]
}

pub(crate) fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// y component of `a × b` (the moment about a pin joint whose axis is the body y axis).
pub(crate) fn cross_y(a: V3, b: V3) -> f64 {
    a[2] * b[0] - a[0] * b[2]
}

/// Rotates `v` "nose up" by `a` radians about +y: the front end (+x) rises for `a > 0`.
///
/// `rot_up(a, v) = (v.x cos a − v.z sin a, v.y, v.x sin a + v.z cos a)`. This is a rotation by
/// `−a` about +y in the right-handed sense, which is why a positive moment about +y (which turns
/// x towards −z) pushes a front wheel *down*.
pub fn rot_up(a: f64, v: V3) -> V3 {
    let (s, c) = a.sin_cos();
    [v[0] * c - v[2] * s, v[1], v[0] * s + v[2] * c]
}

/// Gravity in the body frame for roll `r` (left side up positive) and pitch `p` (nose up
/// positive): `g_B = −g·(sin p, sin r cos p, cos r cos p)`.
pub fn gravity_body(roll: f64, pitch: f64) -> V3 {
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    [-GRAVITY * sp, -GRAVITY * sr * cp, -GRAVITY * cr * cp]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rot_up_raises_the_front() {
        let v = rot_up(0.3, [1.0, 0.0, 0.0]);
        assert!(v[2] > 0.0);
        assert!((v[0] - 0.3f64.cos()).abs() < 1e-15);
    }

    #[test]
    fn gravity_has_magnitude_g() {
        let g = gravity_body(0.2, -0.4);
        let n = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        assert!((n - GRAVITY).abs() < 1e-12);
        assert!(
            gravity_body(0.2, 0.0)[1] < 0.0,
            "left side up: gravity towards -y"
        );
        assert!(
            gravity_body(0.0, 0.2)[0] < 0.0,
            "nose up: gravity towards -x"
        );
    }

    #[test]
    fn cross_y_matches_cross() {
        let a = [0.3, -0.2, 0.7];
        let b = [-1.1, 0.4, 0.25];
        assert!((cross(a, b)[1] - cross_y(a, b)).abs() < 1e-15);
    }
}
