//! Maximum-likelihood refinement of X and Y over the absolute poses.
//!
//! Each pose pair `(M_i, C_i)` with `M_i X C_i = Y` (see [`crate::motion::robot_world_pairs`])
//! predicts the camera's view of the target, `C_i' = X^-1 M_i^-1 Y`. The residual is taken in the
//! camera frame, as a rotation on the left and a translation: `r_i = log(R_Ci R_Ci'^T)`,
//! `e_i = t_Ci - t_Ci'`. Unlike residuals over relative motions, where every pose enters N-1
//! motions, these are independent per pose, so `(J^T W J)^-1` is the covariance of the estimate.
//!
//! Robot pose noise reaches the residual through the chain: a flange-frame perturbation `delta`
//! of `base_T_flange` moves the predicted camera pose by `Q^-1 delta^(+-1) Q` (`Q = X` eye-in-hand,
//! `Q = M_i X` eye-to-hand), so its rotation part also shifts the translation residual by its
//! lever arm. Each pose's residual covariance is `Sigma_cam + G_i Sigma_robot G_i^T`
//! ([`robot_noise_jacobian`]); the weights are its inverse ("effective variance", errors in both
//! the robot and the camera poses).
//!
//! Parameters: `R_X <- R_X exp([w_x])`, `t_X <- t_X + v_x`, the same for Y (12 in all).

use super::lm::{fit, PoseBlocks, Problem};
use super::{right_jacobian_inverse, NoiseModel, RefineOptions, Refinement};
use crate::error::{Error, Result};
use crate::geometry::quat::skew;
use crate::geometry::rotation::{so3_exp, so3_log};
use crate::motion::Setup;
use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix3, Matrix6, SMatrix, SVector, Translation3, UnitQuaternion, Vector3,
};

/// 12 parameters: `w_x, v_x, w_y, v_y`.
type Vector12 = SVector<f64, 12>;
type Jacobian = SMatrix<f64, 6, 12>;

/// The camera pose that `x` and `y` predict for the pair `(m, _)`: `X^-1 M^-1 Y`.
fn predicted(m: &Isometry3<f64>, x: &Isometry3<f64>, y: &Isometry3<f64>) -> Isometry3<f64> {
    // (M X)^-1 Y: one inverse, not two.
    (m * x).inverse() * y
}

/// The residual of one pose pair against the camera pose `p` that X and Y predict for it:
/// `(log(R_C R_P^T), t_C - t_P)`, in the camera frame.
fn residual(c: &Isometry3<f64>, p: &Isometry3<f64>) -> SVector<f64, 6> {
    let r = so3_log(&(c.rotation * p.rotation.inverse()));
    let e = c.translation.vector - p.translation.vector;
    // Element by element: from_iterator goes through nalgebra's generic (and slow) path.
    SVector::<f64, 6>::new(r.x, r.y, r.z, e.x, e.y, e.z)
}

/// The 6-vector residual of one pose pair `(m, c)` at `(x, y)`: `(log(R_C R_P^T), t_C - t_P)`
/// against the camera pose they predict, in the camera frame.
pub(crate) fn pose_residual(
    m: &Isometry3<f64>,
    c: &Isometry3<f64>,
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
) -> SVector<f64, 6> {
    residual(c, &predicted(m, x, y))
}

/// The 6-vector residual of one pose (rotation first) and its 6 x 12 Jacobian.
pub fn residual_and_jacobian(
    m: &Isometry3<f64>,
    c: &Isometry3<f64>,
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
) -> (SVector<f64, 6>, Jacobian) {
    let (res, blocks) = residual_and_blocks(m, c, x, y);
    (res, blocks.jacobian())
}

/// The residual and the five non-zero 3 x 3 blocks of its Jacobian ([`PoseBlocks`]).
pub(crate) fn residual_and_blocks(
    m: &Isometry3<f64>,
    c: &Isometry3<f64>,
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
) -> (SVector<f64, 6>, PoseBlocks) {
    let p = predicted(m, x, y);
    let r_p = p.rotation.to_rotation_matrix().into_inner();
    let r_x = x.rotation.to_rotation_matrix().into_inner();
    let r_m = m.rotation.to_rotation_matrix().into_inner();
    let res = residual(c, &p);
    let jr = right_jacobian_inverse(&res.fixed_rows::<3>(0).into_owned());
    let blocks = PoseBlocks {
        // R_C' <- exp(-w_x) R_C', so log(R_C R_C'^T exp(w_x)) = r + J_r^-1 w_x.
        rot_wx: jr,
        // R_C' <- R_C' exp(w_y), so log(R_C R_C'^T exp(-R_C' w_y)) = r - J_r^-1 R_C' w_y.
        rot_wy: -jr * r_p,
        // t_C' = R_X^T (R_M^T (t_Y - t_M) - t_X): w_x turns it by exp(-w_x), v_x and v_y shift it.
        trans_wx: -skew(&p.translation.vector),
        trans_vx: r_x.transpose(),
        trans_vy: -(r_x.transpose() * r_m.transpose()),
    };
    (res, blocks)
}

/// `G`: the first-order change of the residual for a flange-frame perturbation `(phi, rho)` of
/// the robot pose, `base_T_flange <- base_T_flange (exp(phi), rho)` (6 x 6, rotation first).
///
/// The predicted camera pose moves on the left by `eps = Q^-1 D Q` with `Q = X`, `D = delta^-1`
/// eye-in-hand and `Q = M X`, `D = delta` eye-to-hand; `eps`'s twist is `Ad(Q^-1)` of D's, and the
/// residual changes by `(-J_r^-1 w_eps, [t_C'] w_eps - v_eps)`.
pub fn robot_noise_jacobian(
    m: &Isometry3<f64>,
    c: &Isometry3<f64>,
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
    setup: Setup,
) -> Matrix6<f64> {
    let p = predicted(m, x, y);
    let (q, sign) = match setup {
        Setup::EyeInHand => (*x, -1.0),
        Setup::EyeToHand => (m * x, 1.0),
    };
    let rq_t = q.rotation.to_rotation_matrix().into_inner().transpose();
    // Ad(Q^-1): (w, v) -> (R_Q^T w, R_Q^T (v + w x t_Q)).
    let mut ad = Matrix6::zeros();
    ad.fixed_view_mut::<3, 3>(0, 0).copy_from(&rq_t);
    ad.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-rq_t * skew(&q.translation.vector)));
    ad.fixed_view_mut::<3, 3>(3, 3).copy_from(&rq_t);
    let jr = right_jacobian_inverse(&residual(c, &p).fixed_rows::<3>(0).into_owned());
    let mut h = Matrix6::zeros();
    h.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-jr));
    h.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&p.translation.vector));
    h.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-Matrix3::identity()));
    h * ad * sign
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

struct PoseProblem<'a> {
    poses: &'a [(Isometry3<f64>, Isometry3<f64>)],
    setup: Setup,
    length: f64,
}

impl Problem for PoseProblem<'_> {
    type State = (Isometry3<f64>, Isometry3<f64>);
    fn params(&self) -> usize {
        12
    }
    fn len(&self) -> usize {
        self.poses.len()
    }
    fn residual(&self, (x, y): &Self::State, i: usize) -> SVector<f64, 6> {
        let (m, c) = &self.poses[i];
        residual(c, &predicted(m, x, y))
    }
    fn residual_and_jacobian(&self, (x, y): &Self::State, i: usize) -> (SVector<f64, 6>, DMatrix<f64>) {
        let (m, c) = &self.poses[i];
        let (r, j) = residual_and_jacobian(m, c, x, y);
        (r, DMatrix::from_column_slice(6, 12, j.as_slice()))
    }
    fn residual_and_blocks(&self, (x, y): &Self::State, i: usize) -> Option<(SVector<f64, 6>, PoseBlocks)> {
        let (m, c) = &self.poses[i];
        Some(residual_and_blocks(m, c, x, y))
    }
    fn apply(&self, (x, y): &Self::State, d: &DVector<f64>) -> Self::State {
        apply(x, y, &Vector12::from_column_slice(d.as_slice()))
    }
    fn step_size(&self, d: &DVector<f64>) -> f64 {
        let n = |k: usize| d.rows(k, 3).norm();
        n(0) + n(6) + (n(3) + n(9)) / self.length
    }
    fn robot_rotation_spread(&self, (x, y): &Self::State, i: usize) -> Matrix6<f64> {
        let (m, c) = &self.poses[i];
        let g = robot_noise_jacobian(m, c, x, y, self.setup).fixed_columns::<3>(0).into_owned();
        g * g.transpose()
    }
    fn length(&self) -> f64 {
        self.length
    }
    fn camera_groups(&self) -> &'static [[bool; 6]] {
        &super::lm::POSE_GROUPS
    }
}

/// Checks the options and that there are three poses at least; returns the data's length scale,
/// the mean camera distance (rotation weighs against translation at it: 1 rad against it).
pub(crate) fn checked_length(poses: &[(Isometry3<f64>, Isometry3<f64>)], options: &RefineOptions) -> Result<f64> {
    options.validate()?;
    let n = poses.len();
    if n < 3 {
        return Err(Error::InsufficientData {
            need: 3,
            got: n,
            what: "pose pairs for the refinement".into(),
            remedy: "record at least three robot/camera pose pairs".into(),
        });
    }
    let length = poses.iter().map(|(_, c)| c.translation.vector.norm()).sum::<f64>() / n as f64;
    Ok(if length.is_finite() && length > 0.0 { length } else { 1.0 })
}

/// Levenberg-Marquardt on X and Y from `(x0, y0)` over the pose pairs of `setup`, with the loss
/// and noise model of `options`, and the covariance `(J^T W J)^-1` at the end.
///
/// Errors: [`Error::InsufficientData`] below three poses; [`Error::DegenerateMotion`] when
/// `J^T W J` is singular (the poses cannot determine X and Y); bad options: `InvalidInput`.
pub fn refine(
    poses: &[(Isometry3<f64>, Isometry3<f64>)],
    setup: Setup,
    x0: &Isometry3<f64>,
    y0: &Isometry3<f64>,
    options: &RefineOptions,
) -> Result<Refinement> {
    let length = checked_length(poses, options)?;
    let problem = PoseProblem { poses, setup, length };
    let fit = fit(&problem, (*x0, *y0), options)?;
    let (x, y) = fit.state;
    let residuals: Vec<(f64, f64)> = poses
        .iter()
        .map(|(m, c)| {
            let r = residual(c, &predicted(m, &x, &y));
            (r.fixed_rows::<3>(0).norm(), r.fixed_rows::<3>(3).norm())
        })
        .collect();
    Ok(Refinement::from_fit(x, Some(y), fit, options.loss, residuals, length))
}

/// The residual covariance the pose refinement assigns to a pose with robot-noise Jacobian `g`
/// ([`robot_noise_jacobian`]): the camera's per-axis variances, the robot's rotation variance
/// through the lever arm `G_rot G_rot^T`, and its translation variance on the translation block
/// (docs/methods.md, "Weights: both poses are noisy").
pub fn pose_covariance(noise: &NoiseModel, g: &Matrix6<f64>) -> Matrix6<f64> {
    let g_rot = g.fixed_columns::<3>(0).into_owned();
    let mut s = g_rot * g_rot.transpose() * noise.robot_rotation.powi(2);
    for k in 0..6 {
        s[(k, k)] += noise.camera_axes[k].powi(2);
    }
    for k in 3..6 {
        s[(k, k)] += noise.robot_translation.powi(2);
    }
    s
}

/// A new pose's noise against a noise level estimated with `nu` degrees of freedom: Student's
/// predictive variance is `nu / (nu - 2)` times the estimate's (1 when the noise was stated,
/// `nu` infinite; capped at 3 for `nu <= 3`, where the variance is barely finite).
pub fn predictive_factor(noise_dof: f64) -> f64 {
    if noise_dof.is_infinite() {
        1.0
    } else if noise_dof > 3.0 {
        noise_dof / (noise_dof - 2.0)
    } else {
        3.0
    }
}
