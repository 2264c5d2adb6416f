//! Andreff, Horaud and Espiau, "On-line hand-eye calibration", 3DIM 1999, and "Robot hand-eye
//! calibration using structure-from-motion", IJRR 20(3), 2001 (sec. 3, the linear formulation).
//!
//! With row-major `vec` (`vec(A M B) = (A (x) B^T) vec(M)`), `A X = X B` becomes one linear
//! system in `z = (vec R_X, t_X)` (their eq. 10, twelve rows per motion):
//!
//! ```text
//! [ I_9 - R_A (x) R_B      0      ] [vec R_X]   [ 0  ]
//! [ I_3 (x) t_B^T      I_3 - R_A  ] [  t_X  ] = [ t_A]
//! ```
//!
//! The rotation rows are homogeneous, so in the joint solve `vec R_X` comes out scaled by whatever
//! scale the camera translations `t_B` carry. That is the structure-from-motion case,
//! `andreff_scale`, which returns the scale `cbrt(det R')` of the solved block with the metric
//! `t_X` of the same solve. `andreff` (metric camera) takes the same joint solve and projects the
//! block onto SO(3), as OpenCV does; the translation rows carry rotation information too (an
//! earlier version that took the rotation from the homogeneous rows alone was worse in rotation
//! than OpenCV's ANDREFF on its test protocol). Robot and camera translations are measured in units of their
//! own mean lengths, so that the weight of translation rows against rotation rows depends neither
//! on the caller's units nor on the unknown camera scale. Where the joint system is singular
//! because the robot translations carry no scale (pure rotations about the flange origin),
//! `andreff` takes the rotation from the homogeneous rows alone and fits the translation with it,
//! and `andreff_scale` reports that the scale is undetermined.

use super::translation::translation_least_squares;
use super::{Solution, SolveOptions, Solver};
use crate::error::{Error, Result};
use crate::geometry::rotation::nearest_rotation;
use crate::geometry::se3::isometry;
use crate::motion::Motion;
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, UnitQuaternion, Vector3};

/// The method; `free_scale` selects `andreff_scale`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Andreff {
    /// Treat the camera translation scale as unknown and return it.
    pub free_scale: bool,
}

/// The twelve rows of one motion: `(matrix, right-hand side)`, with the robot translations
/// divided by `lengths.0` and the camera translations by `lengths.1`.
pub fn motion_rows(m: &Motion, lengths: (f64, f64)) -> (SMatrix<f64, 12, 12>, SVector<f64, 12>) {
    let ra = m.a.rotation.to_rotation_matrix().into_inner();
    let rb = m.b.rotation.to_rotation_matrix().into_inner();
    let tb = m.b.translation.vector / lengths.1;
    let mut k = SMatrix::<f64, 12, 12>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            for p in 0..3 {
                for q in 0..3 {
                    // (R_A (x) R_B)[(3i + p), (3j + q)] = R_A[i, j] R_B[p, q]
                    k[(3 * i + p, 3 * j + q)] = -ra[(i, j)] * rb[(p, q)];
                }
            }
        }
    }
    for d in 0..9 {
        k[(d, d)] += 1.0;
    }
    for i in 0..3 {
        for q in 0..3 {
            k[(9 + i, 3 * i + q)] = tb[q]; // I_3 (x) t_B^T
            k[(9 + i, 9 + q)] = -ra[(i, q)];
        }
        k[(9 + i, 9 + i)] += 1.0; // I_3 - R_A
    }
    let mut rhs = SVector::<f64, 12>::zeros();
    rhs.fixed_rows_mut::<3>(9).copy_from(&(m.a.translation.vector / lengths.0));
    (k, rhs)
}

/// The normal equations of the stacked system, and those of its nine rotation rows alone, with
/// robot and camera translations each in units of their own mean length, so that the weight of
/// the translation rows against the rotation rows depends neither on the caller's units nor on
/// the unknown camera scale.
fn normal_equations(
    motions: &[Motion],
    lengths: (f64, f64),
) -> (SMatrix<f64, 12, 12>, SVector<f64, 12>, SMatrix<f64, 9, 9>) {
    let mut normal = SMatrix::<f64, 12, 12>::zeros();
    let mut rhs = SVector::<f64, 12>::zeros();
    let mut rotation = SMatrix::<f64, 9, 9>::zeros();
    for m in motions {
        let (k, b) = motion_rows(m, lengths);
        normal += k.tr_mul(&k);
        rhs += k.tr_mul(&b);
        let rows = k.fixed_view::<9, 9>(0, 0);
        rotation += rows.tr_mul(&rows);
    }
    (normal, rhs, rotation)
}

/// The rotation block from the homogeneous rotation rows alone (Andreff et al. 2001, sec. 3.1):
/// the eigenvector of the smallest eigenvalue of their 9x9 normal matrix, in the null space of
/// `I_9 - R_A (x) R_B` for every motion. It needs no translation, so it also works where the joint
/// system is singular because the robot translations carry no scale.
fn rotation_rows_only(rotation_normal: &SMatrix<f64, 9, 9>) -> Result<SVector<f64, 12>> {
    let eig = nalgebra::SymmetricEigen::new(*rotation_normal);
    let k = (0..9)
        .min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))
        .ok_or_else(|| Error::internal("the Andreff eigenproblem did not converge"))?;
    let mut z = SVector::<f64, 12>::zeros();
    z.fixed_rows_mut::<9>(0).copy_from(&eig.eigenvectors.column(k));
    Ok(z)
}

/// The solved 3x3 block, its scale `cbrt(det)` and its nearest rotation.
fn rotation_and_scale(z: &SVector<f64, 12>) -> Result<(UnitQuaternion<f64>, f64)> {
    let block = Matrix3::from_row_slice(&z.as_slice()[..9]);
    let det = block.determinant();
    if !det.is_finite() || det.abs() < 1e-12 {
        return Err(Error::DegenerateMotion { reason: "the Andreff rotation block is singular".into() });
    }
    // The block's sign is fixed by the translation rows in the joint solve and free for the
    // homogeneous rows alone; either way a rotation has positive determinant, so the block is
    // signed by its determinant (andreff_scale then checks that the scale came out positive).
    let r = nearest_rotation(&(block * det.signum()));
    Ok((UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)), det.cbrt()))
}

/// Solves the joint system for `andreff_scale`; refuses when it is singular to rounding.
fn joint_solution(normal: &SMatrix<f64, 12, 12>, rhs: &SVector<f64, 12>) -> Result<SVector<f64, 12>> {
    let eig = nalgebra::SymmetricEigen::new(*normal);
    let largest = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    if !eig.eigenvalues.iter().all(|&l| l > largest * 1e-13) {
        return Err(Error::DegenerateMotion {
            reason: "the camera translation scale is undetermined: the robot motions carry no translation \
                     that the camera's could be compared with (e.g. pure rotations about the flange origin); \
                     record motions that also translate the flange"
                .into(),
        });
    }
    let projected = eig.eigenvectors.transpose() * rhs;
    let scaled = projected.component_div(&eig.eigenvalues);
    Ok(eig.eigenvectors * scaled)
}

impl Solver for Andreff {
    fn solve(&self, motions: &[Motion], _options: &SolveOptions) -> Result<Solution> {
        let robot_length = super::length_scale(motions);
        let camera_mean =
            motions.iter().map(|m| m.b.translation.vector.norm()).sum::<f64>() / motions.len().max(1) as f64;
        let camera_length = if camera_mean.is_finite() && camera_mean > 0.0 { camera_mean } else { 1.0 };
        let (normal, rhs, rotation_normal) = normal_equations(motions, (robot_length, camera_length));
        if self.free_scale {
            let z = joint_solution(&normal, &rhs)?;
            let (r, block_scale) = rotation_and_scale(&z)?;
            // The block is vec(R) s L_cam / L_robot for the true scale s (metric = s x given).
            let scale = block_scale * robot_length / camera_length;
            if scale <= 0.0 {
                return Err(Error::DegenerateMotion {
                    reason: "the camera translation scale came out negative: the data are inconsistent".into(),
                });
            }
            let t = Vector3::new(z[9], z[10], z[11]) * robot_length;
            return Ok(Solution { scale: Some(scale), ..Solution::closed_form(isometry(r, t)) });
        }
        match joint_solution(&normal, &rhs) {
            Ok(z) => {
                let (r, _) = rotation_and_scale(&z)?;
                Ok(Solution::closed_form(isometry(r, Vector3::new(z[9], z[10], z[11]) * robot_length)))
            }
            // Singular joint system (no robot translation to carry a scale): the rotation needs
            // none, and with the scale known the translation follows from it.
            Err(_) => {
                let (r, _) = rotation_and_scale(&rotation_rows_only(&rotation_normal)?)?;
                Ok(Solution::closed_form(isometry(r, translation_least_squares(motions, &r)?)))
            }
        }
    }
}
