//! The translation step shared by the rotation-first methods (Tsai and Lenz 1989, eq. 15; Park and
//! Martin 1994; Horaud and Dornaika 1995; Chou and Kamel 1991): with `R_X` known, the translation
//! part of `A X = X B`, `R_A t_X + t_A = R_X t_B + t_X`, is linear in `t_X`:
//! `(R_A - I) t_X = R_X t_B - t_A`, solved by least squares over all motions.

use crate::error::{Error, Result};
use crate::motion::Motion;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Least-squares `t_X` for the rotation `r_x` (normal equations; their 3x3 matrix is positive
/// definite exactly when the rotation axes are not all parallel, which the caller has checked).
pub fn translation_least_squares(motions: &[Motion], r_x: &UnitQuaternion<f64>) -> Result<Vector3<f64>> {
    let mut normal = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for m in motions {
        let c = m.a.rotation.to_rotation_matrix().into_inner() - Matrix3::identity();
        let d = r_x * m.b.translation.vector - m.a.translation.vector;
        normal += c.transpose() * c;
        rhs += c.transpose() * d;
    }
    normal.cholesky().map(|ch| ch.solve(&rhs)).ok_or_else(|| Error::DegenerateMotion {
        reason: "the translation is undetermined: the rotation axes of the robot motions are parallel".into(),
    })
}
