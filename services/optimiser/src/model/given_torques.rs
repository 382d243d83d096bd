//! The model evaluated at given torques: the normal forces the quasi-static equations give when
//! the motor torques are fixed (by the brakes, a baseline's command, or the optimiser's own).

use super::{COL_L_FRONT, COL_L_REAR, ModelError, RoverModel, RoverState, col_n, col_t};
use shm_types::{WHEELS, Wheel};

impl RoverModel {
    /// The model's normal forces for `state` with the motor torques held at `torques`: the nine
    /// force and moment equations (whole rover, bogies, fork) with `T_i = M_i / R`, solved for the
    /// six normal and two lateral forces by least squares, each row scaled by its whole norm. Exact
    /// when the torques balance the state; otherwise (the true state is not quite the estimated
    /// one the torques were solved for) the imbalance stays in the force residual, mostly the x
    /// force along the slope, instead of moving the normal forces.
    pub fn normals_for_torques(
        &self,
        state: &RoverState,
        torques: &[f64; WHEELS],
    ) -> Result<[f64; WHEELS], ModelError> {
        const ROWS: usize = 9;
        const COLS: usize = WHEELS + 2;
        let mm = self.build(state)?;
        let radius = self.radius;
        let cols: [usize; COLS] = std::array::from_fn(|j| match j {
            j if j < WHEELS => col_n(Wheel::ALL[j]),
            6 => COL_L_FRONT,
            _ => COL_L_REAR,
        });
        let mut a = [[0.0; COLS]; ROWS];
        let mut b = [0.0; ROWS];
        for r in 0..ROWS {
            let mut rhs = mm.r[r];
            for w in Wheel::ALL {
                rhs -= mm.m[r][col_t(w)] * torques[w.index()] / radius;
            }
            let row: [f64; COLS] = std::array::from_fn(|j| mm.m[r][cols[j]]);
            // Scaled by the whole row (tractions included), not by its normal/lateral part alone:
            // the x-force row hardly involves the normal forces at small contact angles, and
            // scaling it up would let its (torque-balance) residual move them.
            let scale = mm.m[r].iter().map(|x| x * x).sum::<f64>().sqrt();
            let s = if scale > 0.0 { 1.0 / scale } else { 1.0 };
            a[r] = row.map(|x| x * s);
            b[r] = rhs * s;
        }
        // Normal equations (AᵀA) x = Aᵀb, Gaussian elimination with partial pivoting.
        let mut n = [[0.0; COLS + 1]; COLS];
        for i in 0..COLS {
            for j in 0..COLS {
                n[i][j] = (0..ROWS).map(|r| a[r][i] * a[r][j]).sum();
            }
            n[i][COLS] = (0..ROWS).map(|r| a[r][i] * b[r]).sum();
        }
        for c in 0..COLS {
            let p = (c..COLS)
                .max_by(|&x, &y| n[x][c].abs().total_cmp(&n[y][c].abs()))
                .unwrap_or(c);
            n.swap(c, p);
            let d = n[c][c];
            if d.abs() < 1e-12 {
                return Ok([f64::NAN; WHEELS]);
            }
            for r in 0..COLS {
                if r != c {
                    let f = n[r][c] / d;
                    let pivot = n[c];
                    for (x, p) in n[r][c..].iter_mut().zip(&pivot[c..]) {
                        *x -= f * p;
                    }
                }
            }
        }
        Ok(std::array::from_fn(|i| n[i][COLS] / n[i][i]))
    }
}

#[cfg(test)]
mod tests {
    use crate::{Optimiser, RoverState};
    use rover_config::LaunchConfig;
    use shm_types::WHEELS;

    #[test]
    fn the_model_evaluated_at_the_optimal_torques_gives_the_optimal_normal_forces() {
        let cfg = LaunchConfig::default();
        let mut opt = Optimiser::from_config(&cfg);
        for state in [
            RoverState::plane(0.0, 0.2),
            RoverState::plane(0.3, -0.1),
            RoverState::from_degrees([10.0, 0.0, 5.0, 0.0, -5.0, 0.0], [3.0, -2.0], 4.0, 2.0, 8.0),
        ] {
            let sol = opt.solve(&state);
            let n = opt
                .model()
                .normals_for_torques(&state, &sol.torques)
                .unwrap();
            for i in 0..WHEELS {
                assert!(
                    (n[i] - sol.normal[i]).abs() < 1e-6,
                    "{state:?}: {n:?} vs {:?}",
                    sol.normal
                );
            }
            // Torques that do not quite balance the state (here: 2% more on every wheel) move
            // the normal forces only by their own small effect, not through the residual.
            let more = sol.torques.map(|m| 1.02 * m);
            let n = opt.model().normals_for_torques(&state, &more).unwrap();
            for i in 0..WHEELS {
                assert!(
                    (n[i] - sol.normal[i]).abs() < 0.5,
                    "{state:?}: {n:?} vs {:?}",
                    sol.normal
                );
            }
        }
    }
}
