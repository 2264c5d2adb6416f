//! Horaud and Dornaika, "Hand-eye calibration", IJRR 14(3), 1995, sec. 3 (rotation by
//! quaternions, closed form).
//!
//! `q_A q_X = q_X q_B` is `(L(q_A) - R(q_B)) q_X = 0` (their `Q(v') - W(v)`, Appendix A, in
//! Hamilton wxyz form); `q_X` is the unit eigenvector of the smallest eigenvalue of
//! `sum (L(q_A) - R(q_B))^T (L(q_A) - R(q_B))`. Translation as Tsai and Lenz.

use super::translation::translation_least_squares;
use super::{solve_with_signs, Solution, SolveOptions, Solver};
use crate::error::{Error, Result};
use crate::geometry::quat::{from_vec4_wxyz, left_matrix_wxyz, right_matrix_wxyz};
use crate::geometry::se3::isometry;
use crate::geometry::DualQuat;
use crate::motion::Motion;
use nalgebra::{Matrix4, SymmetricEigen, UnitQuaternion};

/// The method; stateless.
#[derive(Debug, Clone, Copy, Default)]
pub struct HoraudDornaika;

fn rotation(pairs: &[(DualQuat, DualQuat)]) -> Result<UnitQuaternion<f64>> {
    let mut a = Matrix4::zeros();
    for (qa, qb) in pairs {
        let m = left_matrix_wxyz(&qa.real) - right_matrix_wxyz(&qb.real);
        a += m.tr_mul(&m);
    }
    let eig = SymmetricEigen::new(a);
    let smallest = (0..4)
        .min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))
        .ok_or_else(|| Error::internal("the Horaud-Dornaika eigenproblem did not converge"))?;
    let q = from_vec4_wxyz(&eig.eigenvectors.column(smallest).into_owned());
    Ok(UnitQuaternion::from_quaternion(q))
}

impl Solver for HoraudDornaika {
    fn solve(&self, motions: &[Motion], _options: &SolveOptions) -> Result<Solution> {
        let x = |r: &UnitQuaternion<f64>| Ok(isometry(*r, translation_least_squares(motions, r)?));
        let r = solve_with_signs(motions, super::length_scale(motions), rotation, x)?;
        Ok(Solution::closed_form(x(&r)?))
    }
}
