//! Li, Wang and Wu, "Simultaneous robot-world and hand-eye calibration using dual-quaternions and
//! Kronecker product", Int. J. Physical Sciences 5(10), 2010 (the Kronecker formulation, eq. 19).
//!
//! For `A_i X = Y B_i`, with row-major vec (`vec(A M) = (A (x) I) vec M`,
//! `vec(M B) = (I (x) B^T) vec M`), all four unknowns `z = (vec R_X, vec R_Y, t_X, t_Y)` solve
//! one linear system, twelve rows per pose:
//!
//! ```text
//! [ R_A (x) I_3   -I_3 (x) R_B^T    0     0   ] z = [  0  ]
//! [     0         -I_3 (x) t_B^T   R_A  -I_3  ]     [ -t_A]
//! ```
//!
//! solved by least squares in the caller's units (as the paper and OpenCV: the weight of the
//! translation rows against the rotation rows depends on them); the rotation blocks are then
//! projected onto SO(3) and the translations kept, as OpenCV does.

use super::{RobotWorldSolver, Solution};
use crate::error::{Error, Result};
use crate::geometry::rotation::nearest_rotation;
use crate::geometry::se3::isometry;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Rotation3, SMatrix, UnitQuaternion, Vector3};

/// The method; stateless.
#[derive(Debug, Clone, Copy, Default)]
pub struct Li;

fn rotation(block: &[f64]) -> Result<UnitQuaternion<f64>> {
    let m = Matrix3::from_row_slice(block);
    let det = m.determinant();
    if !det.is_finite() || det.abs() < 1e-12 {
        return Err(Error::DegenerateMotion { reason: "a rotation block of the Li system is singular".into() });
    }
    let r = nearest_rotation(&(m * det.signum()));
    Ok(UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)))
}

/// Solves the stacked system by Householder QR (not its normal equations, which would square the
/// condition number: in millimetres that cost the exact-data answer 1e-8), refusing one that is
/// singular to rounding by its singular values. The solve itself is not taken from nalgebra's SVD:
/// on some well-conditioned systems (condition number about 20) its least-squares solution moved
/// by 2e-4 under input changes of one rounding unit, so that Li's X missed exact data by 1e-4 deg.
fn solve_stacked(k: DMatrix<f64>, b: DVector<f64>) -> Result<DVector<f64>> {
    let singular = || Error::DegenerateMotion {
        reason: "the Li system is singular to rounding: the robot rotations do not vary enough, or the \
                 flange positions do not (then the translation scale of the linear system is free), or the \
                 translations are very large against the rotations (give them in metres); shah, which \
                 solves the rotations first, needs none of this"
            .into(),
    };
    let sv = k.singular_values();
    let largest = sv.iter().copied().fold(0.0, f64::max);
    if !sv.iter().all(|&s| s > largest * 1e-12) {
        return Err(singular());
    }
    let (q, r) = k.qr().unpack();
    let z = r.solve_upper_triangular(&(q.tr_mul(&b))).ok_or_else(singular)?;
    if z.iter().all(|v| v.is_finite()) {
        Ok(z)
    } else {
        Err(singular())
    }
}

impl RobotWorldSolver for Li {
    fn solve(&self, pairs: &[(Isometry3<f64>, Isometry3<f64>)]) -> Result<Solution> {
        let mut stacked = DMatrix::<f64>::zeros(12 * pairs.len(), 24);
        let mut rhs = DVector::<f64>::zeros(12 * pairs.len());
        for (row, (a, b)) in pairs.iter().enumerate() {
            let ra = a.rotation.to_rotation_matrix().into_inner();
            let rb = b.rotation.to_rotation_matrix().into_inner();
            let tb = b.translation.vector;
            let mut k = SMatrix::<f64, 12, 24>::zeros();
            for i in 0..3 {
                for j in 0..3 {
                    for p in 0..3 {
                        k[(3 * i + p, 3 * j + p)] += ra[(i, j)]; // R_A (x) I_3
                        k[(3 * i + p, 9 + 3 * i + j)] -= rb[(j, p)]; // -(I_3 (x) R_B^T)
                    }
                    k[(9 + i, 9 + 3 * i + j)] = -tb[j]; // -(I_3 (x) t_B^T)
                    k[(9 + i, 18 + j)] = ra[(i, j)];
                }
                k[(9 + i, 21 + i)] = -1.0;
            }
            stacked.view_mut((12 * row, 0), (12, 24)).copy_from(&k);
            rhs.rows_mut(12 * row + 9, 3).copy_from(&(-a.translation.vector));
        }
        let z = solve_stacked(stacked, rhs)?;
        let r_x = rotation(&z.as_slice()[0..9])?;
        let r_y = rotation(&z.as_slice()[9..18])?;
        let x = isometry(r_x, Vector3::new(z[18], z[19], z[20]));
        let y = isometry(r_y, Vector3::new(z[21], z[22], z[23]));
        Ok(Solution { y: Some(y), ..Solution::closed_form(x) })
    }
}
