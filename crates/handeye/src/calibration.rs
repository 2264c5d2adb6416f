//! The result of a calibration: X (and Y), the motions and poses it came from, and what the
//! robust pipeline and the refinement found. Below the pipeline (crate::calibrate), so that the
//! findings and the bindings read results without depending on how they were computed.

use crate::diagnostics::Observability;
use crate::motion::{Motion, Setup};
use crate::refine::reprojection::PixelFit;
use crate::refine::Refinement;
use crate::residuals::{pose_residuals, scaled_motion_residuals, Residuals};
use crate::robust::RobustReport;
use crate::solvers::{Method, Solution};
use nalgebra::Isometry3;

/// The camera's length scale found with `scale="estimate"`: the given camera translations times
/// `value` are in the robot's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleEstimate {
    /// `metric = value x given`.
    pub value: f64,
    /// One sigma of `value`, from the refinement's covariance; `None` without a refinement.
    pub sigma: Option<f64>,
}

/// A calibration result.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// `flange_T_camera` (eye-in-hand), `base_T_camera` (eye-to-hand), or X of `A X = X B`.
    pub x: Isometry3<f64>,
    /// The setup, when calibrated from absolute poses.
    pub setup: Option<Setup>,
    /// The method used.
    pub method: Method,
    /// The solver's own output (iterations, trace).
    pub solution: Solution,
    /// The relative motions formed from the poses (for robot-world methods too: they are what
    /// the observability check and the singular values are about). With the robust pipeline
    /// too: every motion formed, outliers included (see [`RobustReport::motion_inliers`]); for a
    /// long recording that is the sample of [`crate::robust::sample`]
    /// ([`RobustReport::partners`]), so that they stay linear in the poses.
    pub motions: Vec<Motion>,
    /// The absolute pairs `(M_i, C_i)` of `M_i X C_i = Y`, for robot-world methods; else empty.
    pub poses: Vec<(Isometry3<f64>, Isometry3<f64>)>,
    /// Rotation-axis coverage of the motions.
    pub observability: Observability,
    /// What the robust pipeline selected and rejected, when it ran.
    pub robust: Option<RobustReport>,
    /// The maximum-likelihood refinement and its covariance, when asked for; `x` is then its X.
    /// For a calibration from the pixels ([`crate::pixels::calibrate_pixels`]), the pixel
    /// refinement's (X, Y and their covariance).
    pub refinement: Option<Refinement>,
    /// The pixel refinement's details (intrinsics, noise, per image), for a calibration from the
    /// pixels.
    pub pixels: Option<PixelFit>,
    /// The camera's length scale when it was estimated (`scale="estimate"`,
    /// [`crate::scaled`]); `motions` and `poses` then hold the camera translations times it.
    /// (`andreff_scale`'s own scale is `solution.scale`, its motions as given.)
    pub scale: Option<ScaleEstimate>,
}

impl Calibration {
    /// Per-motion residuals of `A X = X B`, computed on request (most callers only want X).
    /// They are defined alike for every method, robot-world ones included; with a camera scale
    /// (`andreff_scale`), the camera motions are first brought to metres with it.
    pub fn residuals(&self) -> Residuals {
        scaled_motion_residuals(&self.motions, &self.x, self.solution.scale.unwrap_or(1.0))
    }

    /// Per-pose residuals of `M_i X C_i = Y` (the fixed transform each pose predicts, against Y),
    /// for robot-world methods (which return Y).
    pub fn pose_residuals(&self) -> Option<Residuals> {
        self.solution.y.map(|y| pose_residuals(&self.poses, &self.x, &y))
    }

    /// Per pose, whether the final answer used it: the pixel refinement's verdict on each robot
    /// pose when it ran, else the robust pipeline's; `None` when nothing was set aside by design.
    pub fn pose_inliers(&self) -> Option<Vec<bool>> {
        match (&self.pixels, &self.robust) {
            (Some(p), _) => Some(p.views.iter().map(|v| v.used).collect()),
            (None, Some(r)) => Some(r.pose_inliers.clone()),
            (None, None) => None,
        }
    }

    /// `(from, to)` pose indices of each motion used.
    pub fn motion_pairs(&self) -> Vec<(usize, usize)> {
        self.motions.iter().map(|m| (m.from, m.to)).collect()
    }
}
