//! Distribution of the correction torque by normal force: the paper's equation (7).

use shm_types::WHEELS;

/// Smallest mean normal force (N) that still defines a distribution.
const MIN_MEAN_NORMAL_N: f64 = 1e-6;

/// Whether normal forces define a distribution: all finite, none negative, positive mean.
pub fn normals_usable(normals: &[f64; WHEELS]) -> bool {
    normals.iter().all(|n| n.is_finite() && *n >= 0.0)
        && normals.iter().sum::<f64>() / WHEELS as f64 > MIN_MEAN_NORMAL_N
}

/// `Mw_i = (N_i / N_m) · Mc` (equation (7)), N_m the mean normal force: rolling resistance is
/// proportional to the normal force, so is each wheel's share of the correction. The shares sum
/// to `WHEELS · Mc`, so Mc is the correction of the average wheel.
///
/// Unusable normals ([`normals_usable`] false, e.g. the optimiser is stale or returned negative
/// forces) split `Mc` equally (`Mw_i = Mc`). A non-finite `mc` gives zeros.
pub fn distribute(mc: f64, normals: &[f64; WHEELS]) -> [f64; WHEELS] {
    if !mc.is_finite() {
        return [0.0; WHEELS];
    }
    if !normals_usable(normals) {
        return [mc; WHEELS];
    }
    let n_m = normals.iter().sum::<f64>() / WHEELS as f64;
    normals.map(|n| n / n_m * mc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_equation_7_exactly() {
        let normals = [14.0, 9.5, 11.25, 8.0, 12.5, 17.0];
        let mc = 0.37;
        let mw = distribute(mc, &normals);
        let n_m = (14.0 + 9.5 + 11.25 + 8.0 + 12.5 + 17.0) / 6.0;
        for i in 0..WHEELS {
            assert_eq!(mw[i], normals[i] / n_m * mc, "wheel {i}");
        }
        let total: f64 = mw.iter().sum();
        assert!((total - 6.0 * mc).abs() < 1e-12);
        // Equal normals: equal shares; a wheel that carries twice the load gets twice the share.
        assert_eq!(distribute(0.5, &[10.0; WHEELS]), [0.5; WHEELS]);
        let mw = distribute(1.0, &[20.0, 10.0, 10.0, 10.0, 10.0, 10.0]);
        assert!((mw[0] - 2.0 * mw[1]).abs() < 1e-15);
        // A wheel in the air gets nothing.
        let mw = distribute(1.0, &[0.0, 12.0, 12.0, 12.0, 12.0, 12.0]);
        assert_eq!(mw[0], 0.0);
    }

    #[test]
    fn unusable_normals_split_equally() {
        for bad in [
            [f64::NAN, 1.0, 1.0, 1.0, 1.0, 1.0],
            [-1.0, 5.0, 5.0, 5.0, 5.0, 5.0],
            [0.0; WHEELS],
            [f64::INFINITY, 1.0, 1.0, 1.0, 1.0, 1.0],
        ] {
            assert_eq!(distribute(0.3, &bad), [0.3; WHEELS], "{bad:?}");
        }
        assert_eq!(distribute(f64::NAN, &[10.0; WHEELS]), [0.0; WHEELS]);
    }
}
