//! Chou and Kamel, "Finding the position and orientation of a sensor on a robot manipulator using
//! quaternions", IJRR 10(3), 1991.
//!
//! For a congruent pair (`a_0 = b_0`, equal rotation angles) `q_A q_X - q_X q_B = 0` is linear and
//! homogeneous in `q_X` (wxyz): `G q_X = 0` with the antisymmetric 4x4
//!
//! ```text
//! G = [ 0        -(a - b)^T ]
//!     [ a - b    [a + b]x   ]
//! ```
//!
//! (scalar row `-(a - b) . x_v = 0`, vector rows `x_0 (a - b) + [a + b]x x_v = 0`), `a`, `b` the
//! vector parts of the sign-aligned unit quaternions. Stacked over the motions, `q_X` is the right
//! singular vector of the smallest singular value, here the eigenvector of the smallest
//! eigenvalue of the 4x4 normal matrix `sum G^T G`. Translation as Tsai and Lenz.
//!
//! Two choices (docs/methods.md; OpenCV's HORAUD, the nearest method, has this `G` with
//! `a_0 - b_0` kept on its diagonal):
//! - the scalar row is kept. An earlier version left it out as redundant on exact data; with noise
//!   it is not, and without it the rotation was 1.1x to 1.24x HORAUD's error on the rigs of
//!   benchmarks/classical_parity.py;
//! - `a` and `b` keep their length `sin(theta/2)`, so that a motion weighs by how well its
//!   rotation fixes its axis; dividing the common `sin(theta/2)` out (unit axes, as the
//!   congruence allows) would weigh small, noisy motions like large ones.

use super::translation::translation_least_squares;
use super::{solve_with_signs, Solution, SolveOptions, Solver};
use crate::error::{Error, Result};
use crate::geometry::quat::{from_vec4_wxyz, skew};
use crate::geometry::se3::isometry;
use crate::geometry::DualQuat;
use crate::motion::Motion;
use nalgebra::{Matrix4, SymmetricEigen, UnitQuaternion};

/// The method; stateless.
#[derive(Debug, Clone, Copy, Default)]
pub struct ChouKamel;

fn rotation(pairs: &[(DualQuat, DualQuat)]) -> Result<UnitQuaternion<f64>> {
    let mut normal = Matrix4::zeros();
    for (qa, qb) in pairs {
        let (a, b) = (qa.real.imag(), qb.real.imag());
        let mut g = Matrix4::zeros();
        g.fixed_view_mut::<1, 3>(0, 1).copy_from(&(b - a).transpose());
        g.fixed_view_mut::<3, 1>(1, 0).copy_from(&(a - b));
        g.fixed_view_mut::<3, 3>(1, 1).copy_from(&skew(&(a + b)));
        normal += g.tr_mul(&g);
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
