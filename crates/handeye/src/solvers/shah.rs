//! Shah, "Solving the robot-world/hand-eye calibration problem using the Kronecker product",
//! J. Mechanisms and Robotics 5(3), 031007, 2013.
//!
//! For `A_i X = Y B_i`: `R_A R_X R_B^T = R_Y`, i.e. `(R_A (x) R_B) vec R_X = vec R_Y` (row-major
//! vec). Summed over the poses, `K = sum R_A (x) R_B` maps `vec R_X` to `n vec R_Y` and back, so
//! they are its leading right and left singular vectors (Shah's eqs. 9-12), each then projected
//! onto SO(3). The translations solve `R_A t_X - t_Y = R_Y t_B - t_A` by least squares (eq. 14).

use super::{RobotWorldSolver, Solution};
use crate::error::{Error, Result};
use crate::geometry::rotation::nearest_rotation;
use crate::geometry::se3::isometry;
use nalgebra::{Isometry3, Matrix3, Rotation3, SMatrix, SVector, UnitQuaternion, Vector3};

/// The method; stateless.
#[derive(Debug, Clone, Copy, Default)]
pub struct Shah;

fn to_rotation(m: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(nearest_rotation(m)))
}

/// Least-squares `(t_X, t_Y)` of `R_A t_X - t_Y = R_Y t_B - t_A` for known rotations.
pub fn translations(
    pairs: &[(Isometry3<f64>, Isometry3<f64>)],
    r_y: &UnitQuaternion<f64>,
) -> Result<(Vector3<f64>, Vector3<f64>)> {
    let mut normal = SMatrix::<f64, 6, 6>::zeros();
    let mut rhs = SVector::<f64, 6>::zeros();
    for (a, b) in pairs {
        let mut c = SMatrix::<f64, 3, 6>::zeros();
        c.fixed_view_mut::<3, 3>(0, 0).copy_from(&a.rotation.to_rotation_matrix().into_inner());
        c.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-Matrix3::identity()));
        let d = r_y * b.translation.vector - a.translation.vector;
        normal += c.tr_mul(&c);
        rhs += c.tr_mul(&d);
    }
    let t = normal.cholesky().map(|ch| ch.solve(&rhs)).ok_or_else(|| Error::DegenerateMotion {
        reason: "the translations of X and Y are undetermined: the robot rotations do not vary enough".into(),
    })?;
    Ok((Vector3::new(t[0], t[1], t[2]), Vector3::new(t[3], t[4], t[5])))
}

impl RobotWorldSolver for Shah {
    fn solve(&self, pairs: &[(Isometry3<f64>, Isometry3<f64>)]) -> Result<Solution> {
        let mut k = SMatrix::<f64, 9, 9>::zeros();
        for (a, b) in pairs {
            let ra = a.rotation.to_rotation_matrix().into_inner();
            let rb = b.rotation.to_rotation_matrix().into_inner();
            for i in 0..3 {
                for j in 0..3 {
                    let mut blk = k.fixed_view_mut::<3, 3>(3 * i, 3 * j);
                    blk += rb * ra[(i, j)];
                }
            }
        }
        let svd = k.svd(true, true);
        let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
            return Err(Error::internal("the Shah SVD did not converge"));
        };
        let mut order: Vec<usize> = (0..9).collect();
        order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
        let top = order[0];
        let (s1, s2) = (svd.singular_values[order[0]], svd.singular_values[order[1]]);
        // A repeated leading singular value: several rotation pairs fit the rotations equally well
        // (e.g. half turns about perpendicular axes), and Shah's rotations-first solve cannot use
        // the translations to choose.
        if s1.is_nan() || s1 <= 0.0 || s2 > s1 * (1.0 - 1e-6) {
            return Err(Error::DegenerateMotion {
                reason: "the robot rotations admit more than one rotation of X and Y (the leading singular \
                         value of Shah's Kronecker sum is repeated, e.g. half turns about perpendicular axes); \
                         record motions with other rotation angles, or use daniilidis, which also uses the \
                         translations"
                    .into(),
            });
        }
        let x_block = Matrix3::from_row_slice(v_t.row(top).transpose().as_slice());
        let y_block = Matrix3::from_row_slice(u.column(top).as_slice());
        // The singular pair is defined up to a common sign; rotations have positive determinant.
        let s = x_block.determinant().signum();
        let (r_x, r_y) = (to_rotation(&(x_block * s)), to_rotation(&(y_block * s)));
        let (t_x, t_y) = translations(pairs, &r_y)?;
        Ok(Solution { y: Some(isometry(r_y, t_y)), ..Solution::closed_form(isometry(r_x, t_x)) })
    }
}
