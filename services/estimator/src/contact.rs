//! Wheel–ground contact angle from the tactile wheel (paper, section II.B).

use shm_types::TACTILE_SENSORS;
use std::f64::consts::TAU;

/// Angle (rad) of tactile sensor `j` in the wheel's carrier frame: `2πj/16` from straight down,
/// positive towards the front.
pub fn sensor_angle(j: usize) -> f64 {
    TAU * j as f64 / TACTILE_SENSORS as f64
}

/// Sum of a wheel's tactile readings (fraction of full scale); non-finite and negative readings
/// count as 0.
pub fn tactile_load(readings: &[f32; TACTILE_SENSORS]) -> f64 {
    readings.iter().map(|&r| weight(r)).sum()
}

fn weight(r: f32) -> f64 {
    if r.is_finite() && r > 0.0 {
        f64::from(r)
    } else {
        0.0
    }
}

/// The contact angle in the carrier frame (rad, in (−π, π], from straight down, positive towards
/// the front): the circular mean of the sensor angles weighted by their readings,
/// `atan2(Σ r_j sin θ_j, Σ r_j cos θ_j)`.
///
/// `None` when the wheel touches nothing (reading sum below `threshold`), when a reading is not
/// finite, or when the readings balance out so that no direction is defined (e.g. two opposite
/// sensors equally loaded). A circular mean, unlike a plain mean of angles, is continuous across
/// the ±180° seam and across sensor 15 → sensor 0.
pub fn contact_angle(readings: &[f32; TACTILE_SENSORS], threshold: f64) -> Option<f64> {
    if readings.iter().any(|r| !r.is_finite()) {
        return None;
    }
    let (mut sum, mut s, mut c) = (0.0, 0.0, 0.0);
    for (j, &r) in readings.iter().enumerate() {
        let w = weight(r);
        let a = sensor_angle(j);
        sum += w;
        s += w * a.sin();
        c += w * a.cos();
    }
    if sum <= 0.0 || sum < threshold {
        return None;
    }
    if s.hypot(c) <= 1e-9 * sum {
        return None;
    }
    Some(s.atan2(c))
}

/// The load-weighted direction of noisy readings, `(Σ w sin θ, Σ w cos θ)`: each reading is
/// first reduced by `floor` (the noise level: unloaded sensors then weigh nothing), the circular
/// mean taken, and the sums taken again over the sensors within `half_width` (rad) of it only,
/// so isolated noise far from the contact cannot pull a lightly loaded wheel's angle around.
/// Two real contacts (ground and a step edge) up to `half_width` apart both stay in. `None` when
/// nothing is left above the floor or a reading is not finite.
pub fn robust_contact_vector(
    readings: &[f32; TACTILE_SENSORS],
    floor: f32,
    half_width: f64,
) -> Option<[f64; 2]> {
    let mut trimmed = readings.map(|r| {
        if r.is_finite() {
            (r - floor).max(0.0)
        } else {
            r
        }
    });
    let first = contact_angle(&trimmed, 0.0)?;
    for (j, r) in trimmed.iter_mut().enumerate() {
        let (ds, dc) = (sensor_angle(j) - first).sin_cos();
        // Angular distance via atan2 of the difference: continuous at ±π.
        if ds.atan2(dc).abs() > half_width {
            *r = 0.0;
        }
    }
    let (mut s, mut c) = (0.0, 0.0);
    for (j, &r) in trimmed.iter().enumerate() {
        let (sj, cj) = sensor_angle(j).sin_cos();
        s += f64::from(r) * sj;
        c += f64::from(r) * cj;
    }
    (s.hypot(c) > 0.0).then_some([s, c])
}

/// [`robust_contact_vector`]'s angle (rad, in (−π, π]).
pub fn robust_contact_angle(
    readings: &[f32; TACTILE_SENSORS],
    floor: f32,
    half_width: f64,
) -> Option<f64> {
    robust_contact_vector(readings, floor, half_width).map(|[s, c]| s.atan2(c))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const EPS: f64 = 1e-12;

    fn readings(pairs: &[(usize, f32)]) -> [f32; TACTILE_SENSORS] {
        let mut r = [0.0; TACTILE_SENSORS];
        for &(j, v) in pairs {
            r[j] = v;
        }
        r
    }

    #[test]
    fn single_sensor_gives_its_angle() {
        for j in 0..TACTILE_SENSORS {
            let a = contact_angle(&readings(&[(j, 0.5)]), 0.02).unwrap();
            let expect = if j <= 8 {
                sensor_angle(j)
            } else {
                sensor_angle(j) - TAU
            };
            assert!(
                (a - expect).abs() < EPS || (j == 8 && (a.abs() - PI).abs() < EPS),
                "{j}"
            );
        }
    }

    #[test]
    fn symmetric_readings_give_the_midpoint() {
        // Sensors 0 and 1 equal: exactly half way, π/16.
        let a = contact_angle(&readings(&[(0, 0.3), (1, 0.3)]), 0.02).unwrap();
        assert!((a - PI / 16.0).abs() < EPS);
        // 15, 0, 1 symmetric about straight down: exactly 0.
        let a = contact_angle(&readings(&[(15, 0.2), (0, 0.6), (1, 0.2)]), 0.02).unwrap();
        assert!(a.abs() < EPS);
        // Front half loaded symmetrically about sensor 4: exactly π/2 (a step edge in front).
        let a = contact_angle(&readings(&[(3, 0.1), (4, 0.4), (5, 0.1)]), 0.02).unwrap();
        assert!((a - PI / 2.0).abs() < EPS);
    }

    #[test]
    fn asymmetric_readings_give_the_weighted_circular_mean() {
        // Ground under the wheel (sensor 0) and a step edge in front (sensor 4), weighted 3:1.
        let a = contact_angle(&readings(&[(0, 0.6), (4, 0.2)]), 0.02).unwrap();
        let expect = (0.2f64).atan2(0.6); // sin/cos of 0 and π/2
        assert!((a - expect).abs() < 1e-7, "{a} vs {expect}");
        // Against an independent computation with f32 weights promoted exactly.
        let r = readings(&[(14, 0.05), (15, 0.3), (0, 0.5), (2, 0.1)]);
        let (mut s, mut c) = (0.0, 0.0);
        for (j, &w) in r.iter().enumerate() {
            let t = TAU * j as f64 / 16.0;
            s += f64::from(w) * t.sin();
            c += f64::from(w) * t.cos();
        }
        assert!((contact_angle(&r, 0.02).unwrap() - s.atan2(c)).abs() < EPS);
        assert!(
            contact_angle(&r, 0.02).unwrap() < 0.0,
            "pulled towards the rear"
        );
    }

    #[test]
    fn seam_at_180_degrees() {
        // Sensors 7 and 9 (157.5° and 202.5°): the mean is 180°, not 0° as a plain mean of
        // -157.5° and +157.5° would say.
        let a = contact_angle(&readings(&[(7, 0.4), (9, 0.4)]), 0.02).unwrap();
        assert!((a.abs() - PI).abs() < EPS);
        // Slightly more on 9: just past the seam, on the negative side.
        let a = contact_angle(&readings(&[(7, 0.3), (9, 0.5)]), 0.02).unwrap();
        assert!(a < -PI + 0.4 && a > -PI, "{a}");
        let a = contact_angle(&readings(&[(7, 0.5), (9, 0.3)]), 0.02).unwrap();
        assert!(a > PI - 0.4 && a < PI, "{a}");
    }

    #[test]
    fn robust_angle_ignores_far_noise_and_keeps_two_contacts() {
        // A light contact at sensor 1 with a noise spike at sensor 12 (90° behind).
        let mut r = readings(&[(0, 0.02), (1, 0.03), (2, 0.02), (12, 0.01)]);
        let plain = contact_angle(&r, 0.0).unwrap();
        let robust = robust_contact_angle(&r, 0.004, PI / 2.0).unwrap();
        assert!((robust - sensor_angle(1)).abs() < 1e-12, "{robust}");
        assert!((plain - sensor_angle(1)).abs() > 0.02);
        // Ground (sensor 0) and a step edge in front (sensor 3, 67.5°): both count.
        r = readings(&[(0, 0.3), (3, 0.3)]);
        let a = robust_contact_angle(&r, 0.004, PI / 2.0).unwrap();
        assert!((a - 3.0 * PI / 16.0).abs() < 1e-12);
        // Nothing above the floor.
        assert_eq!(
            robust_contact_angle(&[0.003; TACTILE_SENSORS], 0.004, PI / 2.0),
            None
        );
    }

    #[test]
    fn unloaded_balanced_or_bad_readings_give_none() {
        assert_eq!(contact_angle(&[0.0; TACTILE_SENSORS], 0.02), None);
        assert_eq!(contact_angle(&readings(&[(0, 0.01)]), 0.02), None);
        assert_eq!(contact_angle(&readings(&[(0, 0.3), (8, 0.3)]), 0.02), None);
        assert_eq!(contact_angle(&readings(&[(0, f32::NAN)]), 0.02), None);
        assert_eq!(contact_angle(&readings(&[(0, f32::INFINITY)]), 0.02), None);
        // Negative readings weigh nothing.
        let a = contact_angle(&readings(&[(2, 0.3), (3, -5.0)]), 0.02).unwrap();
        assert!((a - sensor_angle(2)).abs() < EPS);
        // A zero threshold still needs some load.
        assert_eq!(contact_angle(&[0.0; TACTILE_SENSORS], 0.0), None);
        assert!((tactile_load(&readings(&[(1, 0.25), (2, f32::NAN)])) - 0.25).abs() < EPS);
    }
}
