//! Chou and Kamel, "Finding the position and orientation of a sensor on a robot manipulator using
//! quaternions", IJRR 10(3), 1991.
//!
//! The vector part of `q_A q_X - q_X q_B = 0` for a congruent pair (`a_0 = b_0`) is
//! `x_0 (a - b) + [a + b]x x_v = 0` (three homogeneous equations per motion in `q_X`, wxyz);
//! stacked, `q_X` is the right singular vector of the smallest singular value, here the
//! eigenvector of the smallest eigenvalue of the 4x4 normal matrix. The scalar-part equation,
//! which the congruence makes redundant, is left out (unlike Horaud and Dornaika).
//! Translation as Tsai and Lenz.

use super::translation::translation_least_squares;
use super::{solve_with_signs, Solution, SolveOptions, Solver};
use crate::error::{Error, Result};
use crate::geometry::quat::{from_vec4_wxyz, skew};
use crate::geometry::se3::isometry;
use crate::geometry::DualQuat;
use crate::motion::Motion;
use nalgebra::{Matrix4, SMatrix, SymmetricEigen, UnitQuaternion};

/// The method; stateless.
#[derive(Debug, Clone, Copy, Default)]
pub struct ChouKamel;

fn rotation(pairs: &[(DualQuat, DualQuat)]) -> Result<UnitQuaternion<f64>> {
    let mut normal = Matrix4::zeros();
    for (qa, qb) in pairs {
        let (a, b) = (qa.real.imag(), qb.real.imag());
        let mut p = SMatrix::<f64, 3, 4>::zeros();
        p.fixed_view_mut::<3, 1>(0, 0).copy_from(&(a - b));
        p.fixed_view_mut::<3, 3>(0, 1).copy_from(&skew(&(a + b)));
        normal += p.tr_mul(&p);
    }
    let eig = SymmetricEigen::new(normal);
    let smallest = (0..4)
        .min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))
        .ok_or_else(|| Error::internal("the Chou-Kamel eigenproblem did not converge"))?;
    Ok(UnitQuaternion::from_quaternion(from_vec4_wxyz(&eig.eigenvectors.column(smallest).into_owned())))
}

impl Solver for ChouKamel {
    fn solve(&self, motions: &[Motion], _options: &SolveOptions) -> Result<Solution> {
        let x = |r: &UnitQuaternion<f64>| Ok(isometry(*r, translation_least_squares(motions, r)?));
        let r = solve_with_signs(motions, super::length_scale(motions), rotation, x)?;
        Ok(Solution::closed_form(x(&r)?))
    }
}
