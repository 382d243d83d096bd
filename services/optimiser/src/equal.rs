//! Equal torques by least squares: the published answer for degenerate states, where the model
//! has no unique equal-torque solution. The regular equal-torque solution is
//! `Problem::equal` (exact, on the reduced coordinates).

use crate::model::{COL_L_FRONT, COL_L_REAR, FORCE_EQUATIONS, Forces, ModelMatrices};
use nalgebra::{SMatrix, SVector};
use shm_types::WHEELS;

/// Minimum-norm least-squares solution of the 9 force equations with `T_i = τ` for all wheels
/// (unknowns N (6), L (2), τ). Zero forces if the matrices are not finite.
pub(crate) fn least_squares(mm: &ModelMatrices) -> Forces {
    let radius = mm.m[FORCE_EQUATIONS][WHEELS]; // wheel_front row: R·T_front − M_front
    let a = SMatrix::<f64, FORCE_EQUATIONS, 9>::from_fn(|i, j| match j {
        0..=5 => mm.m[i][j],
        6 => mm.m[i][COL_L_FRONT],
        7 => mm.m[i][COL_L_REAR],
        _ => (0..WHEELS).map(|k| mm.m[i][WHEELS + k]).sum(),
    });
    let b = SVector::<f64, FORCE_EQUATIONS>::from_fn(|i, _| mm.r[i]);
    if !a.iter().chain(b.iter()).all(|v| v.is_finite()) {
        return Forces::default();
    }
    let svd = a.svd(true, true);
    let smax = svd.singular_values.max();
    let Ok(x) = svd.solve(&b, smax * 1e-10) else {
        return Forces::default();
    };
    let tau = x[8];
    let radius = if radius.is_finite() && radius > 0.0 {
        radius
    } else {
        0.0
    };
    Forces {
        normal: std::array::from_fn(|i| x[i]),
        traction: [tau; WHEELS],
        lateral: [x[6], x[7]],
        torque: [tau * radius; WHEELS],
    }
}
