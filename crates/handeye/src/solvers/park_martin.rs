//! Park and Martin, "Robot sensor calibration: solving AX = XB on the Euclidean group", IEEE
//! Trans. Robotics and Automation 10(5), 1994.
//!
//! With `alpha = log R_A` and `beta = log R_B`, `alpha = R_X beta` for every motion; the least
//! squares rotation is `R_X = (M^T M)^(-1/2) M^T` with `M = sum beta alpha^T` (their eq. 15), the
//! orthogonal polar factor of `M^T`. It is computed by SVD (`M^T = U S V^T`, `R_X = U D V^T` with
//! `D = diag(1, 1, det(U V^T))`), which equals the paper's formula when `M` is non-singular and
//! also works with exactly two motions, where `M` has rank 2. Translation as Tsai and Lenz.

use super::translation::translation_least_squares;
use super::{solve_with_signs, Solution, SolveOptions, Solver};
use crate::error::{Error, Result};
use crate::geometry::se3::isometry;
use crate::geometry::DualQuat;
use crate::motion::Motion;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// The method; stateless.
#[derive(Debug, Clone, Copy, Default)]
pub struct ParkMartin;

/// `log R` from a unit quaternion with `w >= 0` would lose the pair's sign near 180 deg; taking it
/// from the signed quaternion keeps `alpha` and `beta` of one motion consistent.
fn log_vector(q: &nalgebra::Quaternion<f64>) -> Vector3<f64> {
    let v = q.imag();
    let s = v.norm();
    if s < 1e-300 {
        return Vector3::zeros();
    }
    v * (2.0 * s.atan2(q.w) / s)
}

fn rotation(pairs: &[(DualQuat, DualQuat)]) -> Result<UnitQuaternion<f64>> {
    let mut m_t = Matrix3::zeros(); // M^T = sum alpha beta^T
    for (a, b) in pairs {
        m_t += log_vector(&a.real) * log_vector(&b.real).transpose();
    }
    let svd = m_t.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(Error::internal("the Park-Martin SVD did not converge"));
    };
    let mut d = Matrix3::identity();
    d[(2, 2)] = (u * v_t).determinant().signum();
    Ok(UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(u * d * v_t)))
}

impl Solver for ParkMartin {
    fn solve(&self, motions: &[Motion], _options: &SolveOptions) -> Result<Solution> {
        let x = |r: &UnitQuaternion<f64>| Ok(isometry(*r, translation_least_squares(motions, r)?));
        let r = solve_with_signs(motions, super::length_scale(motions), rotation, x)?;
        Ok(Solution::closed_form(x(&r)?))
    }
}
