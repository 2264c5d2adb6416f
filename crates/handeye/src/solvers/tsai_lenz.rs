//! Tsai and Lenz, "A new technique for fully autonomous and efficient 3D robotics hand/eye
//! calibration", IEEE Trans. Robotics and Automation 5(3), 1989.
//!
//! With the modified Rodrigues vectors `P = 2 sin(theta/2) n` of `R_A` and `R_B`, the rotation of
//! X satisfies `[P_A + P_B]x P' = P_B - P_A` (eq. 12), linear in `P' = P_X / sqrt(4 - |P_X|^2)`;
//! then `P_X = 2 P' / sqrt(1 + |P'|^2)` (eq. 14) and the translation follows (eq. 15). The
//! Rodrigues vectors are taken from the sign-aligned quaternion pairs (`P = 2 vec(q)`), so that
//! `P_A` and `P_B` of one motion always belong together.

use super::translation::translation_least_squares;
use super::{solve_with_signs, Solution, SolveOptions, Solver};
use crate::error::{Error, Result};
use crate::geometry::quat::skew;
use crate::geometry::se3::isometry;
use crate::geometry::DualQuat;
use crate::motion::Motion;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// The method; stateless.
#[derive(Debug, Clone, Copy, Default)]
pub struct TsaiLenz;

fn rotation(pairs: &[(DualQuat, DualQuat)]) -> Result<UnitQuaternion<f64>> {
    let mut normal = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for (a, b) in pairs {
        let (pa, pb) = (a.real.imag() * 2.0, b.real.imag() * 2.0);
        let s = skew(&(pa + pb));
        normal += s.transpose() * s;
        rhs += s.transpose() * (pb - pa);
    }
    let near_half_turn = || Error::DegenerateMotion {
        reason: "tsai_lenz cannot represent this X: its parameter P' = tan(theta/2) n diverges as the \
                 rotation of X nears 180 deg (or the rotation axes are parallel); use another method, \
                 e.g. daniilidis"
            .into(),
    };
    let p_prime = normal.cholesky().map(|ch| ch.solve(&rhs)).ok_or_else(near_half_turn)?;
    // |P'| = tan(theta/2): beyond 1e6 (theta within 2e-6 rad of pi) rounding dominates.
    if !p_prime.iter().all(|v| v.is_finite()) || p_prime.norm() > 1e6 {
        return Err(near_half_turn());
    }
    let p_x = p_prime * (2.0 / (1.0 + p_prime.norm_squared()).sqrt()); // eq. (14)
    let v = p_x * 0.5; // sin(theta/2) n
    let w = (1.0 - v.norm_squared()).max(0.0).sqrt();
    Ok(UnitQuaternion::from_quaternion(Quaternion::new(w, v.x, v.y, v.z)))
}

impl Solver for TsaiLenz {
    fn solve(&self, motions: &[Motion], _options: &SolveOptions) -> Result<Solution> {
        let x = |r: &UnitQuaternion<f64>| Ok(isometry(*r, translation_least_squares(motions, r)?));
        let r = solve_with_signs(motions, super::length_scale(motions), rotation, x)?;
        Ok(Solution::closed_form(x(&r)?))
    }
}
