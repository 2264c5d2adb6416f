//! Maximum-likelihood refinement of X and Y over the absolute poses, with covariance.
//!
//! Each pose pair `(M_i, C_i)` with `M_i X C_i = Y` (see [`crate::motion::robot_world_pairs`])
//! predicts the camera's view of the target, `C_i' = X^-1 M_i^-1 Y`. The camera pose `C_i` is what
//! carries the measurement noise (a target pose from images), so the residual is taken in the
//! camera frame, as a rotation on the left and a translation:
//! `r_i = log(R_Ci R_Ci'^T)`, `e_i = t_Ci - t_Ci'`. Unlike residuals over relative motions, where
//! every pose enters N-1 motions, these are independent per pose, so `(J^T W J)^-1` is the
//! covariance of the estimate (Gauss-Newton / Levenberg-Marquardt, Nocedal and Wright ch. 10).
//!
//! Parameters: `R_X <- R_X exp([w_x])`, `t_X <- t_X + v_x`, the same for Y (12 in all). The
//! rotation and translation noise levels are estimated from the residuals (two variances), and
//! the weights `1 / sigma^2` follow them.

use crate::error::{Error, Result};
use crate::geometry::quat::skew;
use crate::geometry::rotation::{so3_exp, so3_log};
use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};

/// 12 parameters: `w_x, v_x, w_y, v_y`.
type Vector12 = SVector<f64, 12>;
type Matrix12 = SMatrix<f64, 12, 12>;
type Jacobian = SMatrix<f64, 6, 12>;

/// Settings of [`refine`].
#[derive(Debug, Clone, PartialEq)]
pub struct RefineOptions {
    /// Iteration cap of Levenberg-Marquardt.
    pub max_iterations: usize,
    /// Stop when the step's norm (radians and units of the mean camera distance) is below this.
    pub tolerance: f64,
}

impl Default for RefineOptions {
    fn default() -> Self {
        Self { max_iterations: 50, tolerance: 1e-12 }
    }
}

/// The refined X and Y with their uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    /// Refined X.
    pub x: Isometry3<f64>,
    /// Refined Y.
    pub y: Isometry3<f64>,
    /// 12 x 12 covariance of `(w_x, v_x, w_y, v_y)`: rotations in radians as right perturbations
    /// (`R <- R exp([w])`, so in the frame X or Y maps from), translations in the data's units in
    /// the frame X or Y maps to.
    pub covariance: SMatrix<f64, 12, 12>,
    /// Estimated noise of the camera poses: rotation (radians), translation (the data's units).
    pub sigma: (f64, f64),
    /// Iterations run.
    pub iterations: usize,
    /// Residuals per pose: rotation angle (radians) and translation distance.
    pub residuals: Vec<(f64, f64)>,
}

impl Refinement {
    /// The 6 x 6 covariance of X alone, `(w_x, v_x)`.
    pub fn covariance_x(&self) -> SMatrix<f64, 6, 6> {
        self.covariance.fixed_view::<6, 6>(0, 0).into_owned()
    }
}

/// `J_r^-1(phi)`, the inverse right Jacobian of SO(3): `log(exp(phi) exp(d)) = phi + J_r^-1 d`.
pub fn right_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let k = skew(phi);
    if theta < 1e-6 {
        return Matrix3::identity() + 0.5 * k + k * k / 12.0;
    }
    let coef = 1.0 / (theta * theta) - (1.0 + theta.cos()) / (2.0 * theta * theta.sin());
    Matrix3::identity() + 0.5 * k + coef * k * k
}

/// The camera pose that `x` and `y` predict for the pair `(m, _)`: `X^-1 M^-1 Y`.
fn predicted(m: &Isometry3<f64>, x: &Isometry3<f64>, y: &Isometry3<f64>) -> Isometry3<f64> {
    x.inverse() * m.inverse() * y
}

/// The residual of one pose pair against the camera pose `p` that X and Y predict for it:
/// `(log(R_C R_P^T), t_C - t_P)`, in the camera frame.
fn residual(c: &Isometry3<f64>, p: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (so3_log(&(c.rotation * p.rotation.inverse())), c.translation.vector - p.translation.vector)
}

/// The 6-vector residual of one pose (rotation first) and its 6 x 12 Jacobian.
pub fn residual_and_jacobian(
    m: &Isometry3<f64>,
    c: &Isometry3<f64>,
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
) -> (SVector<f64, 6>, Jacobian) {
    let p = predicted(m, x, y);
    let r_p = p.rotation.to_rotation_matrix().into_inner();
    let r_x = x.rotation.to_rotation_matrix().into_inner();
    let r_m = m.rotation.to_rotation_matrix().into_inner();
    let (r, e) = residual(c, &p);
    let jr = right_jacobian_inverse(&r);
    let mut jac = Jacobian::zeros();
    // R_C' <- exp(-w_x) R_C', so log(R_C R_C'^T exp(w_x)) = r + J_r^-1 w_x.
    jac.fixed_view_mut::<3, 3>(0, 0).copy_from(&jr);
    // R_C' <- R_C' exp(w_y), so log(R_C R_C'^T exp(-R_C' w_y)) = r - J_r^-1 R_C' w_y.
    jac.fixed_view_mut::<3, 3>(0, 6).copy_from(&(-jr * r_p));
    // t_C' = R_X^T (R_M^T (t_Y - t_M) - t_X): w_x turns it by exp(-w_x), v_x and v_y shift it.
    jac.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-skew(&p.translation.vector)));
    jac.fixed_view_mut::<3, 3>(3, 3).copy_from(&r_x.transpose());
    jac.fixed_view_mut::<3, 3>(3, 9).copy_from(&(-(r_x.transpose() * r_m.transpose())));
    let mut res = SVector::<f64, 6>::zeros();
    res.fixed_rows_mut::<3>(0).copy_from(&r);
    res.fixed_rows_mut::<3>(3).copy_from(&e);
    (res, jac)
}

/// Applies a parameter step to `(x, y)`.
pub fn apply(x: &Isometry3<f64>, y: &Isometry3<f64>, d: &Vector12) -> (Isometry3<f64>, Isometry3<f64>) {
    let step = |t: &Isometry3<f64>, w: Vector3<f64>, v: Vector3<f64>| {
        Isometry3::from_parts(Translation3::from(t.translation.vector + v), t.rotation * so3_exp(&w))
    };
    (
        step(x, d.fixed_rows::<3>(0).into_owned(), d.fixed_rows::<3>(3).into_owned()),
        step(y, d.fixed_rows::<3>(6).into_owned(), d.fixed_rows::<3>(9).into_owned()),
    )
}

/// Weighted normal equations `J^T W J`, `J^T W r` and the two sums of squares.
fn normal_equations(
    poses: &[(Isometry3<f64>, Isometry3<f64>)],
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
    weights: (f64, f64),
) -> (Matrix12, Vector12, f64, f64) {
    let mut h = Matrix12::zeros();
    let mut g = Vector12::zeros();
    let (mut ss_rot, mut ss_trans) = (0.0, 0.0);
    for (m, c) in poses {
        let (res, jac) = residual_and_jacobian(m, c, x, y);
        let w = SVector::<f64, 6>::from_fn(|i, _| if i < 3 { weights.0 } else { weights.1 });
        let wj = Jacobian::from_fn(|i, j| w[i] * jac[(i, j)]);
        h += jac.transpose() * wj;
        g += wj.transpose() * res;
        ss_rot += res.fixed_rows::<3>(0).norm_squared();
        ss_trans += res.fixed_rows::<3>(3).norm_squared();
    }
    (h, g, ss_rot, ss_trans)
}

fn cost(poses: &[(Isometry3<f64>, Isometry3<f64>)], x: &Isometry3<f64>, y: &Isometry3<f64>, w: (f64, f64)) -> f64 {
    poses
        .iter()
        .map(|(m, c)| {
            let (r, e) = residual(c, &predicted(m, x, y));
            w.0 * r.norm_squared() + w.1 * e.norm_squared()
        })
        .sum()
}

/// `Y` as the chordal mean of `M_i X C_i`: the start of the refinement for a given X.
pub fn mean_y(poses: &[(Isometry3<f64>, Isometry3<f64>)], x: &Isometry3<f64>) -> Isometry3<f64> {
    let mut rot = Matrix3::zeros();
    let mut t = Vector3::zeros();
    for (m, c) in poses {
        let p = m * x * c;
        rot += p.rotation.to_rotation_matrix().into_inner();
        t += p.translation.vector;
    }
    let n = poses.len().max(1) as f64;
    let r = crate::geometry::rotation::nearest_rotation(&rot);
    let q = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
    Isometry3::from_parts(Translation3::from(t / n), q)
}

/// Levenberg-Marquardt on X and Y from `(x0, y0)` over the pose pairs, with the noise levels
/// estimated from the residuals (twice: with unit weights scaled to the data, then with the
/// estimated variances), and the covariance `(J^T W J)^-1` at the end.
///
/// Errors: [`Error::InsufficientData`] below three poses; [`Error::DegenerateMotion`] when
/// `J^T W J` is singular (the poses cannot determine X and Y).
pub fn refine(
    poses: &[(Isometry3<f64>, Isometry3<f64>)],
    x0: &Isometry3<f64>,
    y0: &Isometry3<f64>,
    options: &RefineOptions,
) -> Result<Refinement> {
    let n = poses.len();
    if n < 3 {
        return Err(Error::InsufficientData {
            need: 3,
            got: n,
            what: "pose pairs for the refinement".into(),
            remedy: "record at least three robot/camera pose pairs".into(),
        });
    }
    // Start with rotation and translation weighed by the data's scale: 1 rad against the mean
    // camera distance.
    let length = poses.iter().map(|(_, c)| c.translation.vector.norm()).sum::<f64>() / n as f64;
    let length = if length.is_finite() && length > 0.0 { length } else { 1.0 };
    let mut weights = (1.0, 1.0 / (length * length));
    let (mut x, mut y) = (*x0, *y0);
    let mut iterations = 0;
    let dof = (6 * n).saturating_sub(12).max(1) as f64;
    for _round in 0..3 {
        let mut lambda = 1e-6;
        for _ in 0..options.max_iterations {
            iterations += 1;
            let (h, g, _, _) = normal_equations(poses, &x, &y, weights);
            let current = cost(poses, &x, &y, weights);
            let mut accepted = false;
            let mut step_norm = 0.0;
            for _ in 0..20 {
                let damped = h + Matrix12::from_diagonal(&h.diagonal()) * lambda;
                let Some(chol) = damped.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let d = -chol.solve(&g);
                let (nx, ny) = apply(&x, &y, &d);
                if cost(poses, &nx, &ny, weights) <= current {
                    x = nx;
                    y = ny;
                    lambda = (lambda * 0.1).max(1e-12);
                    accepted = true;
                    step_norm = d.fixed_rows::<3>(0).norm()
                        + d.fixed_rows::<3>(6).norm()
                        + (d.fixed_rows::<3>(3).norm() + d.fixed_rows::<3>(9).norm()) / length;
                    break;
                }
                lambda *= 10.0;
            }
            if !accepted || step_norm < options.tolerance {
                break;
            }
        }
        // Re-estimate the two noise variances from the residuals (3 components each; the 12
        // parameters shared out in proportion).
        let (_, _, ss_rot, ss_trans) = normal_equations(poses, &x, &y, weights);
        // Floors far below any real noise keep the weights finite on exact data.
        let var_rot = (ss_rot / (dof / 2.0)).max(1e-24);
        let var_trans = (ss_trans / (dof / 2.0)).max(1e-24 * length * length);
        weights = (1.0 / var_rot, 1.0 / var_trans);
    }
    let (h, _, _, _) = normal_equations(poses, &x, &y, weights);
    let singular = || Error::DegenerateMotion {
        reason: "the poses cannot determine X and Y jointly (the refinement's information matrix is singular); \
                 record rotations about at least two different axes"
            .into(),
    };
    if !h.iter().all(|v| v.is_finite()) {
        return Err(singular());
    }
    let eig = nalgebra::SymmetricEigen::try_new(h, f64::EPSILON, 1000).ok_or_else(singular)?;
    let (lo, hi) = eig.eigenvalues.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if !(lo.is_finite() && lo > hi * 1e-12) {
        return Err(singular());
    }
    let covariance = h.try_inverse().ok_or_else(|| Error::DegenerateMotion {
        reason: "the refinement's information matrix could not be inverted".into(),
    })?;
    let residuals = poses
        .iter()
        .map(|(m, c)| {
            let (r, e) = residual(c, &predicted(m, &x, &y));
            (r.norm(), e.norm())
        })
        .collect();
    Ok(Refinement {
        x,
        y,
        covariance,
        sigma: (weights.0.recip().sqrt(), weights.1.recip().sqrt()),
        iterations,
        residuals,
    })
}
