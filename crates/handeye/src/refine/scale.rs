//! The pose refinement of [`super::poses`] with the camera's length scale as a 13th unknown
//! (`scale="estimate"`: monocular cameras, structure from motion, a target of unknown size).
//!
//! The camera translations are known up to one factor: `metric = s x given`, the convention of
//! `andreff_scale` (Andreff, Horaud, Espiau 2001). The parameter is `sigma = ln s` (`s > 0` for
//! every value, and a relative step), and each pose's camera view enters the residual of
//! [`super::poses`] with its translation multiplied by `s`: `C_i(s) = (R_Ci, s t_Ci)`. The
//! residual stays in the robot's (metric) unit, and its Jacobian in `sigma` is that of the
//! translation residual `s t_C - t_P`, namely `s t_C`. X and Y keep their parametrisation and
//! the covariance of all 13 parameters is `(J^T W J)^-1` as in [`super::lm`]; the covariance of
//! X and Y reported is its 12 x 12 block, the marginal that includes the scale's uncertainty.

use super::lm::{fit, Problem};
use super::poses::{apply, residual_and_jacobian, robot_noise_jacobian};
use super::{RefineOptions, Refinement};
use crate::error::{Error, Result};
use crate::motion::Setup;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix6, SVector, Translation3, Vector6};

/// `C` with its translation multiplied by `s`: a camera view brought to the robot's unit.
pub fn scaled_view(c: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(c.translation.vector * s), c.rotation)
}

/// The residual of one pose pair at `(x, y, ln s)` and its 6 x 13 Jacobian (columns: X's
/// rotation and translation, Y's rotation and translation, then `ln s`).
pub fn scaled_residual_and_jacobian(
    m: &Isometry3<f64>,
    c: &Isometry3<f64>,
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
    log_scale: f64,
) -> (Vector6<f64>, DMatrix<f64>) {
    let s = log_scale.exp();
    let (r, j) = residual_and_jacobian(m, &scaled_view(c, s), x, y);
    let mut jac = DMatrix::zeros(6, 13);
    jac.view_mut((0, 0), (6, 12)).copy_from(&j);
    // d(s t_C - t_P) / d ln s = s t_C; the rotation residual does not depend on s.
    jac.view_mut((3, 12), (3, 1)).copy_from(&(c.translation.vector * s));
    (r, jac)
}

struct ScaledPoseProblem<'a> {
    poses: &'a [(Isometry3<f64>, Isometry3<f64>)],
    setup: Setup,
    length: f64,
}

/// X, Y and `ln s`.
type State = (Isometry3<f64>, Isometry3<f64>, f64);

impl Problem for ScaledPoseProblem<'_> {
    type State = State;
    fn params(&self) -> usize {
        13
    }
    fn len(&self) -> usize {
        self.poses.len()
    }
    fn residual(&self, s: &State, i: usize) -> Vector6<f64> {
        self.residual_and_jacobian(s, i).0
    }
    fn residual_and_jacobian(&self, (x, y, l): &State, i: usize) -> (Vector6<f64>, DMatrix<f64>) {
        let (m, c) = &self.poses[i];
        scaled_residual_and_jacobian(m, c, x, y, *l)
    }
    fn apply(&self, (x, y, l): &State, d: &DVector<f64>) -> State {
        let (x, y) = apply(x, y, &SVector::<f64, 12>::from_column_slice(&d.as_slice()[..12]));
        (x, y, l + d[12])
    }
    fn step_size(&self, d: &DVector<f64>) -> f64 {
        let n = |k: usize| d.rows(k, 3).norm();
        // ln s is relative: a step of 1e-3 moves every translation by 0.1%, like 1 mrad.
        n(0) + n(6) + (n(3) + n(9)) / self.length + d[12].abs()
    }
    fn robot_rotation_spread(&self, (x, y, l): &State, i: usize) -> Matrix6<f64> {
        let (m, c) = &self.poses[i];
        let g = robot_noise_jacobian(m, &scaled_view(c, l.exp()), x, y, self.setup).fixed_columns::<3>(0).into_owned();
        g * g.transpose()
    }
    fn length(&self) -> f64 {
        self.length
    }
    fn camera_groups(&self) -> &'static [[bool; 6]] {
        &super::lm::POSE_GROUPS
    }
}

/// The scale found by [`refine_scaled`]: `ln s` relative to the camera poses it was given and its
/// standard deviation (from the same widened covariance as X's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogScale {
    /// `ln s`: the given camera translations times `exp(value)` are metric.
    pub value: f64,
    /// One sigma of `ln s` (the relative sigma of `s`).
    pub sigma: f64,
}

/// Levenberg-Marquardt on X, Y and the camera's scale from `(x0, y0, s = 1)` over the pose pairs
/// of `setup` (camera translations in any unit whose factor to the robot's is near 1: the caller
/// brings them close first). Returns the refinement, whose X, Y, residuals and covariance are in
/// the robot's unit with the camera translations multiplied by `s`, and `ln s`.
///
/// Errors: as [`super::refine`]; a singular information matrix is [`Error::DegenerateMotion`]
/// (the caller, who knows X alone is determined, names the scale).
pub fn refine_scaled(
    poses: &[(Isometry3<f64>, Isometry3<f64>)],
    setup: Setup,
    x0: &Isometry3<f64>,
    y0: &Isometry3<f64>,
    options: &RefineOptions,
) -> Result<(Refinement, LogScale)> {
    let length = super::poses::checked_length(poses, options)?;
    let problem = ScaledPoseProblem { poses, setup, length };
    let mut fit = fit(&problem, (*x0, *y0, 0.0), options)?;
    let (x, y, log_scale) = fit.state;
    let variance = fit.covariance[(12, 12)];
    if !(log_scale.is_finite() && variance.is_finite() && variance >= 0.0) {
        return Err(Error::DegenerateMotion { reason: "the camera's scale is undetermined".into() });
    }
    // The marginal covariance of X and Y: the block of the full inverse, so it includes the
    // scale's uncertainty (their correlation with it).
    fit.covariance = fit.covariance.view((0, 0), (12, 12)).into_owned();
    fit.misfit.truncate(4);
    let s = log_scale.exp();
    let residuals: Vec<(f64, f64)> = poses
        .iter()
        .map(|(m, c)| {
            let (r, _) = residual_and_jacobian(m, &scaled_view(c, s), &x, &y);
            (r.fixed_rows::<3>(0).norm(), r.fixed_rows::<3>(3).norm())
        })
        .collect();
    let refinement = Refinement::from_fit(x, Some(y), fit, options.loss, residuals, length * s);
    Ok((refinement, LogScale { value: log_scale, sigma: variance.sqrt() }))
}
