//! Refinement of X over relative motions `A_k X = X B_k`.
//!
//! Residual per motion, rotation and translation of `A X` against `X B`:
//! `r_k = log(R_A R_X R_B^T R_X^T)`, `e_k = (R_A t_X + t_A) - (R_X t_B + t_X)` (Park and Martin
//! 1994's two parts of the motion equation, seed 000 eqs. 8-9 in rotation-matrix form), weighted
//! by the inverse of its covariance `a P_rot + c P_trans + b G_k G_k^T`, where G carries the
//! noise of A (the robot motion) through the lever arm `t_X`.
//!
//! Parameters: `R_X <- R_X exp([w])`, `t_X <- t_X + v` (6).

use super::lm::{fit, Problem};
use super::{right_jacobian_inverse, RefineOptions, Refinement};
use crate::error::{Error, Result};
use crate::geometry::quat::skew;
use crate::geometry::rotation::{so3_exp, so3_log};
use crate::motion::Motion;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Matrix6, SMatrix, SVector, Translation3, Vector3};

fn residual(a: &Isometry3<f64>, b: &Isometry3<f64>, x: &Isometry3<f64>) -> SVector<f64, 6> {
    let r = so3_log(&(a.rotation * x.rotation * b.rotation.inverse() * x.rotation.inverse()));
    let e = (a.rotation * x.translation.vector + a.translation.vector)
        - (x.rotation * b.translation.vector + x.translation.vector);
    SVector::<f64, 6>::new(r.x, r.y, r.z, e.x, e.y, e.z)
}

/// The residual of one motion and its 6 x 6 Jacobian with respect to `(w, v)`.
pub fn motion_residual_and_jacobian(
    a: &Isometry3<f64>,
    b: &Isometry3<f64>,
    x: &Isometry3<f64>,
) -> (SVector<f64, 6>, SMatrix<f64, 6, 6>) {
    let res = residual(a, b, x);
    let r_x = x.rotation.to_rotation_matrix().into_inner();
    let r_a = a.rotation.to_rotation_matrix().into_inner();
    let r_b = b.rotation.to_rotation_matrix().into_inner();
    let jr = right_jacobian_inverse(&res.fixed_rows::<3>(0).into_owned());
    let mut jac = SMatrix::<f64, 6, 6>::zeros();
    // exp(w) R_B^T exp(-w) = R_B^T exp((R_B - I) w) to first order, moved to the right of E.
    jac.fixed_view_mut::<3, 3>(0, 0).copy_from(&(jr * r_x * (r_b - Matrix3::identity())));
    // -R_X exp(w) t_B = -R_X t_B + R_X [t_B] w.
    jac.fixed_view_mut::<3, 3>(3, 0).copy_from(&(r_x * skew(&b.translation.vector)));
    jac.fixed_view_mut::<3, 3>(3, 3).copy_from(&(r_a - Matrix3::identity()));
    (res, jac)
}

/// First-order change of the residual for a right perturbation `(alpha, rho)` of A
/// (`R_A <- R_A exp(alpha)`, `t_A <- t_A + R_A rho`).
pub(crate) fn robot_noise_jacobian(a: &Isometry3<f64>, b: &Isometry3<f64>, x: &Isometry3<f64>) -> Matrix6<f64> {
    let res = residual(a, b, x);
    let r_a = a.rotation.to_rotation_matrix().into_inner();
    // exp(R_A alpha) on the left of E: J_l^-1(r) = J_r^-1(r)^T.
    let jl = right_jacobian_inverse(&res.fixed_rows::<3>(0).into_owned()).transpose();
    let mut g = Matrix6::zeros();
    g.fixed_view_mut::<3, 3>(0, 0).copy_from(&(jl * r_a));
    g.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-r_a * skew(&x.translation.vector)));
    g.fixed_view_mut::<3, 3>(3, 3).copy_from(&r_a);
    g
}

fn apply(x: &Isometry3<f64>, d: &DVector<f64>) -> Isometry3<f64> {
    let w = Vector3::new(d[0], d[1], d[2]);
    let v = Vector3::new(d[3], d[4], d[5]);
    Isometry3::from_parts(Translation3::from(x.translation.vector + v), x.rotation * so3_exp(&w))
}

struct MotionProblem<'a> {
    motions: &'a [Motion],
    length: f64,
}

impl Problem for MotionProblem<'_> {
    type State = Isometry3<f64>;
    fn params(&self) -> usize {
        6
    }
    fn len(&self) -> usize {
        self.motions.len()
    }
    fn residual(&self, x: &Isometry3<f64>, i: usize) -> SVector<f64, 6> {
        residual(&self.motions[i].a, &self.motions[i].b, x)
    }
    fn residual_and_jacobian(&self, x: &Isometry3<f64>, i: usize) -> (SVector<f64, 6>, DMatrix<f64>) {
        let (r, j) = motion_residual_and_jacobian(&self.motions[i].a, &self.motions[i].b, x);
        (r, DMatrix::from_column_slice(6, 6, j.as_slice()))
    }
    fn apply(&self, x: &Isometry3<f64>, d: &DVector<f64>) -> Isometry3<f64> {
        apply(x, d)
    }
    fn step_size(&self, d: &DVector<f64>) -> f64 {
        d.rows(0, 3).norm() + d.rows(3, 3).norm() / self.length
    }
    fn robot_rotation_spread(&self, x: &Isometry3<f64>, i: usize) -> Matrix6<f64> {
        let g = robot_noise_jacobian(&self.motions[i].a, &self.motions[i].b, x).fixed_columns::<3>(0).into_owned();
        g * g.transpose()
    }
    fn length(&self) -> f64 {
        self.length
    }
    fn camera_groups(&self) -> &'static [[bool; 6]] {
        &super::lm::MOTION_GROUPS
    }
}

/// Levenberg-Marquardt on X over the motions from `x0`. The covariance assumes independent
/// motions (true for motions given directly, not for motions formed from shared poses).
///
/// Errors: [`Error::InsufficientData`] below two motions; [`Error::DegenerateMotion`] when the
/// information matrix is singular; bad options: `InvalidInput`.
pub fn refine_motions(motions: &[Motion], x0: &Isometry3<f64>, options: &RefineOptions) -> Result<Refinement> {
    options.validate()?;
    if motions.len() < 2 {
        return Err(Error::InsufficientData {
            need: 2,
            got: motions.len(),
            what: "motions for the refinement".into(),
            remedy: "give at least two motions with different rotation axes".into(),
        });
    }
    let length = motions.iter().map(|m| m.a.translation.vector.norm()).sum::<f64>() / motions.len() as f64;
    let length = if length.is_finite() && length > 0.0 { length } else { 1.0 };
    let fit = fit(&MotionProblem { motions, length }, *x0, options)?;
    let x = fit.state;
    let residuals: Vec<(f64, f64)> = motions
        .iter()
        .map(|m| {
            let r = residual(&m.a, &m.b, &x);
            (r.fixed_rows::<3>(0).norm(), r.fixed_rows::<3>(3).norm())
        })
        .collect();
    Ok(Refinement::from_fit(x, None, fit, options.loss, residuals, length))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_noise_jacobian_matches_finite_differences() {
        let mut rng = crate::sim::Rng::new(3);
        let (a, b, x) = (rng.isometry(0.4), rng.isometry(0.3), rng.isometry(0.2));
        let g = robot_noise_jacobian(&a, &b, &x);
        let h = 1e-7;
        for k in 0..6 {
            let shift = |s: f64| {
                let mut d = Vector3::zeros();
                let mut t = Vector3::zeros();
                if k < 3 {
                    d[k] = s;
                } else {
                    t[k - 3] = s;
                }
                let moved = Isometry3::from_parts(
                    Translation3::from(a.translation.vector + a.rotation * t),
                    a.rotation * so3_exp(&d),
                );
                residual(&moved, &b, &x)
            };
            let numeric = (shift(h) - shift(-h)) / (2.0 * h);
            assert!((numeric - g.column(k)).norm() < 1e-6, "column {k}: {numeric} vs {}", g.column(k));
        }
    }
}
