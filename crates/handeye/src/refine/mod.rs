//! Non-linear refinement of X with covariance: Levenberg-Marquardt on SE(3) (Nocedal and Wright
//! ch. 10), from a closed-form start.
//!
//! - [`refine`] works over the absolute poses, X and Y jointly (`M_i X C_i = Y`): the
//!   maximum-likelihood form when every pose carries independent noise ([`poses`]).
//! - [`refine_motions`] works over relative motions (`A_k X = X B_k`, weighted rotation and
//!   translation residuals, [`motions`]); its covariance holds when the motions are independent,
//!   as when they are given directly (`solve_axxb`), not when formed from shared poses.
//!
//! Both take a loss (squared, Huber or Cauchy on each observation's Mahalanobis distance) and
//! weights from stated pose noise, or from noise estimated from the residuals ([`NoiseModel`]).

pub mod drift;
mod lm;
pub mod motions;
pub mod poses;
pub mod quantile;
pub mod reprojection;
pub mod scale;

pub use drift::{refine_steps, serial_ratios, under_camera_errors, CameraErrors, SerialRatios};
pub use motions::{motion_residual_and_jacobian, refine_motions};
pub use poses::{
    apply, mean_y, pose_covariance, predictive_factor, refine, residual_and_jacobian, robot_noise_jacobian,
};

use crate::error::{Error, Location, Result};
use crate::geometry::quat::skew;
use nalgebra::{DMatrix, Isometry3, Matrix3, Matrix6, Vector3};

/// The loss on each observation's squared Mahalanobis distance `s = r^T W r` (6 components per
/// pose or motion).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Loss {
    /// `rho(s) = s`: least squares, the maximum-likelihood choice for Gaussian noise.
    Squared,
    /// `rho(s) = s` up to `k^2`, then `2 k sqrt(s) - k^2` (Huber 1964): linear growth beyond k.
    Huber,
    /// `rho(s) = k^2 ln(1 + s / k^2)` (Cauchy / Lorentzian): gross errors weigh almost nothing.
    Cauchy,
}

impl Loss {
    /// Names as the bindings accept them.
    pub const NAMES: [&'static str; 3] = ["squared", "huber", "cauchy"];

    /// `rho(s)` for scale `k`.
    pub fn rho(self, s: f64, k: f64) -> f64 {
        match self {
            Loss::Squared => s,
            Loss::Huber if s <= k * k => s,
            Loss::Huber => 2.0 * k * s.sqrt() - k * k,
            Loss::Cauchy => k * k * (s / (k * k)).ln_1p(),
        }
    }

    /// `rho'(s)`: the weight of the observation in iteratively reweighted least squares.
    pub fn weight(self, s: f64, k: f64) -> f64 {
        match self {
            Loss::Squared => 1.0,
            Loss::Huber if s <= k * k => 1.0,
            Loss::Huber => k / s.sqrt(),
            Loss::Cauchy => 1.0 / (1.0 + s / (k * k)),
        }
    }

    /// The loss for a name from [`Loss::NAMES`].
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "squared" => Ok(Loss::Squared),
            "huber" => Ok(Loss::Huber),
            "cauchy" => Ok(Loss::Cauchy),
            _ => Err(Error::invalid(
                Location::whole("loss"),
                format!("unknown loss {name:?}"),
                format!("use one of {}", Loss::NAMES.join(", ")),
            )),
        }
    }

    /// The name, as in [`Loss::NAMES`].
    pub fn as_str(self) -> &'static str {
        match self {
            Loss::Squared => "squared",
            Loss::Huber => "huber",
            Loss::Cauchy => "cauchy",
        }
    }
}

/// `sqrt(chi2_6(0.95))`: 95% of inlying observations (6 Gaussian components) have a Mahalanobis
/// distance below this, the default scale of the robust losses.
pub const DEFAULT_LOSS_SCALE: f64 = 3.548;

/// Settings of [`refine`] and [`refine_motions`].
#[derive(Debug, Clone, PartialEq)]
pub struct RefineOptions {
    /// Iteration cap of Levenberg-Marquardt (per re-weighting round).
    pub max_iterations: usize,
    /// Stop when the step's norm (radians plus translation over the data's length scale) is
    /// below this.
    pub tolerance: f64,
    /// Loss on each observation's Mahalanobis distance.
    pub loss: Loss,
    /// Scale `k` of the robust losses, in units of the Mahalanobis distance.
    pub loss_scale: f64,
    /// Stated noise of the camera poses (or of B): rotation (rad) and translation (m), one sigma
    /// per component; `None` estimates it from the residuals.
    pub camera_noise: Option<(f64, f64)>,
    /// Stated noise of the robot poses (or of A), as a perturbation in the flange frame;
    /// `None` estimates the rotation part from the residuals when the camera noise is estimated
    /// too (the translation part cannot be told from the camera's and is counted in the camera
    /// translation noise), and means zero when the camera noise is stated.
    pub robot_noise: Option<(f64, f64)>,
    /// Whether the camera poses' errors are independent or accumulate along the path (odometry);
    /// read by [`crate::calibrate`]'s pipeline over absolute poses ([`drift`]).
    pub camera_errors: CameraErrors,
}

impl Default for RefineOptions {
    fn default() -> Self {
        Self {
            max_iterations: 50,
            tolerance: 1e-12,
            loss: Loss::Squared,
            loss_scale: DEFAULT_LOSS_SCALE,
            camera_noise: None,
            robot_noise: None,
            camera_errors: CameraErrors::Auto,
        }
    }
}

impl RefineOptions {
    /// Checks every setting; the error names the bad one.
    pub fn validate(&self) -> Result<()> {
        if self.max_iterations == 0 {
            return Err(Error::invalid(Location::whole("max_iterations"), "must be at least 1", "use e.g. 50"));
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(Error::invalid(Location::whole("tolerance"), "must be a non-negative number", "use 1e-12"));
        }
        if !(0.1..=1e3).contains(&self.loss_scale) {
            return Err(Error::invalid(
                Location::whole("loss_scale"),
                "must be a Mahalanobis distance from 0.1 to 1000",
                "use e.g. 3.548 (95% of Gaussian inliers below it)",
            ));
        }
        for (name, noise) in [("camera_noise", self.camera_noise), ("robot_noise", self.robot_noise)] {
            if let Some((r, t)) = noise {
                let ok = |v: f64| v.is_finite() && v >= 0.0;
                if !(ok(r) && ok(t)) || (name == "camera_noise" && !(r > 0.0 && t > 0.0)) {
                    return Err(Error::invalid(
                        Location::whole(name),
                        format!("must be (rotation rad, translation m), finite and non-negative, got ({r}, {t})"),
                        "give one standard deviation per component, e.g. (1e-3, 1e-3); camera noise must be positive",
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The noise model the weights came from, as standard deviations: each residual's covariance is
/// the camera's (per axis, see `camera_axes`) plus the robot's rotation noise propagated through
/// the observation's lever arm `G_i` and its translation noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// Camera rotation noise (radians), RMS over the three axes.
    pub camera_rotation: f64,
    /// Camera translation noise (the data's units), RMS over the three axes; when estimated it
    /// includes the robot's translation noise, which the data cannot tell apart from it.
    pub camera_translation: f64,
    /// Per axis of the residual: rotation about x, y, z, then translation along x, y, z. Over
    /// poses these are the camera frame's axes (z the optical axis), estimated as across (x, y)
    /// and along (z); over motions one value for rotation and one for translation.
    pub camera_axes: [f64; 6],
    /// Robot rotation noise (radians), 0 when not modelled.
    pub robot_rotation: f64,
    /// Robot translation noise as stated (0 when estimated: counted in `camera_translation`).
    pub robot_translation: f64,
    /// Whether any part was estimated from the residuals.
    pub estimated: bool,
    /// Weighted sum of squared Mahalanobis distances over its degrees of freedom: near 1 when the
    /// model fits the residuals (always, when estimated); far above 1, the stated noise is too small.
    pub chi2_per_dof: f64,
}

/// The refined X (and Y, over absolute poses) with its uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    /// Refined X.
    pub x: Isometry3<f64>,
    /// Refined Y (absolute poses only).
    pub y: Option<Isometry3<f64>>,
    /// Covariance of the parameters `(w_x, v_x[, w_y, v_y])`: rotations in radians as right
    /// perturbations (`R <- R exp([w])`, in the frame X or Y maps from), translations in the
    /// data's units in the frame X or Y maps to. 12 x 12 over poses, 6 x 6 over motions.
    pub covariance: DMatrix<f64>,
    /// The noise model behind the weights.
    pub noise: NoiseModel,
    /// The loss used.
    pub loss: Loss,
    /// Iterations run (all rounds).
    pub iterations: usize,
    /// Whether Levenberg-Marquardt met its stopping rule before its iteration cap (in the last
    /// round); when not, the answer may be short of the optimum and is reported as such.
    pub converged: bool,
    /// Residuals per observation: rotation angle (radians) and translation distance.
    pub residuals: Vec<(f64, f64)>,
    /// Each observation's weight in the final fit (1 for least squares; below 1 where a robust
    /// loss discounted it), in the order of the observations refined.
    pub weights: Vec<f64>,
    /// The index, among the caller's poses or motions, of each observation refined (the robust
    /// pipeline may have left some out).
    pub indices: Vec<usize>,
    /// The data's length scale (mean camera-to-target distance over poses, mean robot
    /// translation over motions), the yardstick of "undetermined".
    pub length: f64,
    /// Satterthwaite's degrees of freedom of the least certain of X's six variances (how much the
    /// residuals say about the noise behind it); infinite when the noise was stated.
    pub noise_dof: f64,
    /// The factor the covariance was widened by because the noise was estimated from
    /// `noise_dof` degrees of freedom: `(t_nu(Phi(3)) / 3)^2`, so that 3 sigma keeps the
    /// coverage of a Gaussian 3 sigma (1 when stated, near 1 for many poses).
    pub small_sample_factor: f64,
    /// Per block of three parameters (X's rotation, X's translation, then Y's), the factor the
    /// sigma was widened by because the residuals spread more than the noise model says (the
    /// cluster-robust covariance against the model's, docs/methods.md), and, where a set of under
    /// 12 poses took the per-axis camera noise, to the simpler model's covariance; 1 where they
    /// agree.
    pub misfit: Vec<f64>,
    /// The camera error model the estimate rests on: [`CameraErrors::Independent`] (per pose), or
    /// [`CameraErrors::Accumulating`] (X from the steps between successive poses, [`drift`]).
    pub camera_errors: CameraErrors,
    /// Von Neumann's ratios of the pose residuals in time order, where the pipeline tested them.
    pub serial: Option<SerialRatios>,
}

impl Refinement {
    /// The refinement a fit gives, with X (and Y) taken from it and every observation numbered
    /// in order (the caller renumbers `indices` when it refined a subset).
    pub(crate) fn from_fit(
        x: Isometry3<f64>,
        y: Option<Isometry3<f64>>,
        fit: lm::Fit<impl Sized>,
        loss: Loss,
        residuals: Vec<(f64, f64)>,
        length: f64,
    ) -> Self {
        let indices = (0..residuals.len()).collect();
        Refinement {
            x,
            y,
            covariance: fit.covariance,
            noise: fit.noise,
            loss,
            iterations: fit.iterations,
            converged: fit.converged,
            residuals,
            weights: fit.weights,
            indices,
            length,
            noise_dof: fit.noise_dof,
            small_sample_factor: fit.small_sample_factor,
            misfit: fit.misfit,
            camera_errors: CameraErrors::Independent,
            serial: None,
        }
    }

    /// The 6 x 6 covariance of X alone, `(w_x, v_x)`.
    pub fn covariance_x(&self) -> Matrix6<f64> {
        Matrix6::from_fn(|i, j| self.covariance[(i, j)])
    }

    /// The least determined rotation of X: one sigma (radians) and its axis (the frame X maps
    /// from, i.e. the camera's).
    pub fn worst_rotation(&self) -> (f64, Vector3<f64>) {
        worst_direction(&self.covariance_x().fixed_view::<3, 3>(0, 0).into_owned())
    }

    /// The least determined translation of X: one sigma (the data's units) and its direction
    /// (the frame X maps to: flange eye-in-hand, base eye-to-hand).
    pub fn worst_translation(&self) -> (f64, Vector3<f64>) {
        worst_direction(&self.covariance_x().fixed_view::<3, 3>(3, 3).into_owned())
    }
}

/// Square root of the largest eigenvalue of a 3 x 3 covariance and its unit eigenvector.
fn worst_direction(c: &Matrix3<f64>) -> (f64, Vector3<f64>) {
    let Some(eig) = nalgebra::SymmetricEigen::try_new(*c, f64::EPSILON, 1000) else {
        return (f64::INFINITY, Vector3::x());
    };
    let k = (0..3).max_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j])).unwrap_or(0);
    (eig.eigenvalues[k].max(0.0).sqrt(), eig.eigenvectors.column(k).into_owned())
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
