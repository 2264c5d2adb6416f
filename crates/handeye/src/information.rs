//! What one pose pair says about X and Y under the refinement's noise model: its residual, its
//! Jacobian with respect to `(w_x, v_x, w_y, v_y)` and its covariance, as the pose refinement
//! weighs it ([`crate::refine::poses`]). The streaming calibrator folds poses in with it and tests
//! new ones against it ([`crate::stream`]); the planner scores candidate poses with it
//! ([`crate::plan`]).

use crate::calibration::Calibration;
use crate::error::{Error, Result};
use crate::motion::{robot_world_pairs, Setup};
use crate::refine::{
    mean_y, pose_covariance, refine, residual_and_jacobian, robot_noise_jacobian, NoiseModel, RefineOptions, Refinement,
};
use nalgebra::{Isometry3, Matrix3, Matrix6, SMatrix, SVector, Vector3};

/// 12 x 12: the parameters of X and Y together.
pub type Matrix12 = SMatrix<f64, 12, 12>;
/// 12-vector of parameters or gradients.
pub type Vector12 = SVector<f64, 12>;

/// One pose pair's term of the refinement's cost at given X and Y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseTerm {
    /// Residual `(log(R_C R_C'^T), t_C - t_C')` in the camera frame, rotation first.
    pub residual: SVector<f64, 6>,
    /// Its Jacobian with respect to `(w_x, v_x, w_y, v_y)`.
    pub jacobian: SMatrix<f64, 6, 12>,
    /// Its covariance under the noise model: camera noise plus the robot's through the chain.
    pub covariance: Matrix6<f64>,
}

impl PoseTerm {
    /// The information `J^T Sigma^-1 J` this pose adds, or `None` when its covariance is singular.
    pub fn information(&self) -> Option<Matrix12> {
        let w = self.covariance.cholesky()?.inverse();
        Some(self.jacobian.transpose() * w * self.jacobian)
    }
}

/// The term of the chain pair `(m, c)` (`M_i X C_i = Y`, see
/// [`crate::motion::robot_world_pairs`]) at `x`, `y` under `noise`.
pub fn pose_term(
    m: &Isometry3<f64>,
    c: &Isometry3<f64>,
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
    setup: Setup,
    noise: &NoiseModel,
) -> PoseTerm {
    let (residual, jacobian) = residual_and_jacobian(m, c, x, y);
    let covariance = pose_covariance(noise, &robot_noise_jacobian(m, c, x, y, setup));
    PoseTerm { residual, jacobian, covariance }
}

/// `M_i` of the chain for a robot pose: `base_T_flange` eye-in-hand, its inverse eye-to-hand.
pub fn chain_robot(base_t_flange: &Isometry3<f64>, setup: Setup) -> Isometry3<f64> {
    match setup {
        Setup::EyeInHand => *base_t_flange,
        Setup::EyeToHand => base_t_flange.inverse(),
    }
}

/// The camera pose `camera_T_target = X^-1 M^-1 Y` that X and Y predict for the chain's `m`.
pub fn predicted_camera(m: &Isometry3<f64>, x: &Isometry3<f64>, y: &Isometry3<f64>) -> Isometry3<f64> {
    x.inverse() * m.inverse() * y
}

/// X and Y as estimated, their joint covariance and the noise model behind it: what the
/// streaming calibrator keeps up to date and what the planner plans from.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseModel {
    /// The setup (which chain `M_i X C_i = Y` the poses follow).
    pub setup: Setup,
    /// X (`flange_T_camera` eye-in-hand, `base_T_camera` eye-to-hand).
    pub x: Isometry3<f64>,
    /// Y (`base_T_target` eye-in-hand, `flange_T_target` eye-to-hand).
    pub y: Isometry3<f64>,
    /// Covariance of `(w_x, v_x, w_y, v_y)`, as [`Refinement::covariance`].
    pub covariance: Matrix12,
    /// The noise model of the poses.
    pub noise: NoiseModel,
    /// Degrees of freedom behind the estimated noise ([`Refinement::noise_dof`]; infinite when
    /// the noise was stated).
    pub noise_dof: f64,
}

impl PoseModel {
    /// The model a pose refinement gives.
    ///
    /// Errors: [`Error::DegenerateMotion`] when the refinement has no Y or no 12 x 12 covariance
    /// (it was a refinement over motions, which carries no target pose).
    pub fn from_refinement(setup: Setup, r: &Refinement) -> Result<Self> {
        if r.camera_errors == crate::refine::CameraErrors::Accumulating {
            return Err(Error::DegenerateMotion {
                reason: "the camera errors accumulate along the path (odometry): X came from the steps between poses, \
                         and planning or streaming needs the model of independent pose errors; calibrate with \
                         refine={\"camera_errors\": \"independent\"} if the poses are from a target seen in each image"
                    .into(),
            });
        }
        let (Some(y), true) = (r.y, r.covariance.shape() == (12, 12)) else {
            return Err(Error::DegenerateMotion {
                reason: "the refinement is over motions, not poses: it gives no target pose to plan or stream with"
                    .into(),
            });
        };
        let covariance = Matrix12::from_fn(|i, j| r.covariance[(i, j)]);
        Ok(Self { setup, x: r.x, y, covariance, noise: r.noise, noise_dof: r.noise_dof })
    }

    /// The model of a calibration of the absolute poses `base_t_flange`, `camera_t_target`: its
    /// refinement's, or, when it was calibrated without one, that of a default refinement over the
    /// poses it kept, from its X.
    ///
    /// Errors: those of [`refine`]; [`Error::DegenerateMotion`] for a calibration without a setup
    /// (from motions).
    pub fn from_calibration(
        cal: &Calibration,
        base_t_flange: &[Isometry3<f64>],
        camera_t_target: &[Isometry3<f64>],
    ) -> Result<Self> {
        let Some(setup) = cal.setup else {
            return Err(Error::DegenerateMotion {
                reason: "a calibration from relative motions has no target pose to plan or stream with; calibrate \
                         from absolute poses"
                    .into(),
            });
        };
        if let Some(r) = &cal.refinement {
            return Self::from_refinement(setup, r);
        }
        let keep = |i: usize| cal.robust.as_ref().is_none_or(|r| r.pose_inliers.get(i).copied().unwrap_or(true));
        let all = robot_world_pairs(base_t_flange, camera_t_target, setup);
        let pairs: Vec<_> = all.iter().enumerate().filter(|(i, _)| keep(*i)).map(|(_, p)| *p).collect();
        let y0 = cal.solution.y.unwrap_or_else(|| mean_y(&pairs, &cal.x));
        Self::from_refinement(setup, &refine(&pairs, setup, &cal.x, &y0, &RefineOptions::default())?)
    }

    /// The term of a measured pose pair (`base_T_flange`, `camera_T_target`).
    pub fn term(&self, base_t_flange: &Isometry3<f64>, camera_t_target: &Isometry3<f64>) -> PoseTerm {
        let m = chain_robot(base_t_flange, self.setup);
        pose_term(&m, camera_t_target, &self.x, &self.y, self.setup, &self.noise)
    }

    /// The camera pose X and Y predict for a robot pose.
    pub fn predicted_camera(&self, base_t_flange: &Isometry3<f64>) -> Isometry3<f64> {
        predicted_camera(&chain_robot(base_t_flange, self.setup), &self.x, &self.y)
    }

    /// The residual of a chain pair (`m` as [`chain_robot`] gives it, `c` measured) against what X
    /// and Y predict, and the residual's covariance: the pose noise (times Student's predictive
    /// factor for an estimated noise, [`crate::refine::predictive_factor`]) plus X's and Y's
    /// covariance carried through the chain. For a pose not in the fit, `r^T S^-1 r` averages 6:
    /// the test of a pose against the others, and the spread of a held-out prediction.
    pub fn prediction(&self, m: &Isometry3<f64>, c: &Isometry3<f64>) -> (SVector<f64, 6>, Matrix6<f64>) {
        let term = pose_term(m, c, &self.x, &self.y, self.setup, &self.noise);
        let spread = term.jacobian * self.covariance * term.jacobian.transpose();
        (term.residual, term.covariance * crate::refine::predictive_factor(self.noise_dof) + spread)
    }

    /// The camera pose X and Y predict for a robot pose, and the covariance of a measured camera
    /// pose's residual against it (rotation `log(R_measured R_predicted^T)`, then the translation
    /// difference; camera frame), as [`PoseModel::prediction`].
    pub fn predict(&self, base_t_flange: &Isometry3<f64>) -> (Isometry3<f64>, Matrix6<f64>) {
        let m = chain_robot(base_t_flange, self.setup);
        let c = predicted_camera(&m, &self.x, &self.y);
        (c, self.prediction(&m, &c).1)
    }

    /// The information a new pose at `base_t_flange` would add, evaluated at the camera pose the
    /// model predicts for it (`None` when its covariance is singular).
    pub fn candidate_information(&self, base_t_flange: &Isometry3<f64>) -> Option<Matrix12> {
        self.term(base_t_flange, &self.predicted_camera(base_t_flange)).information()
    }

    /// The 6 x 6 covariance of X, `(w_x, v_x)`.
    pub fn covariance_x(&self) -> Matrix6<f64> {
        self.covariance.fixed_view::<6, 6>(0, 0).into_owned()
    }
}

/// One sigma and unit direction of the least determined rotation and translation of a 6 x 6
/// covariance of X (`(w, v)`), from the largest eigenvalues of its diagonal blocks.
pub fn worst_directions(covariance_x: &Matrix6<f64>) -> ((f64, Vector3<f64>), (f64, Vector3<f64>)) {
    // Bounded iterations: a non-finite covariance gives an infinite sigma, never a hang.
    let worst = |c: Matrix3<f64>| match nalgebra::SymmetricEigen::try_new(c, f64::EPSILON, 1000) {
        Some(eig) if eig.eigenvalues.iter().all(|v| v.is_finite()) => {
            let k = eig.eigenvalues.imax();
            (eig.eigenvalues[k].max(0.0).sqrt(), eig.eigenvectors.column(k).into_owned())
        }
        _ => (f64::INFINITY, Vector3::x()),
    };
    (
        worst(covariance_x.fixed_view::<3, 3>(0, 0).into_owned()),
        worst(covariance_x.fixed_view::<3, 3>(3, 3).into_owned()),
    )
}

/// Inverse of a symmetric positive definite matrix, or `None` when it is not.
pub fn spd_inverse<const D: usize>(m: &SMatrix<f64, D, D>) -> Option<SMatrix<f64, D, D>> {
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let sym = (m + m.transpose()) * 0.5;
    Some(sym.cholesky()?.inverse())
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;
    use crate::sim::Rng;

    fn noise() -> NoiseModel {
        NoiseModel {
            camera_rotation: 1e-3,
            camera_translation: 1e-3,
            camera_axes: [1e-3, 1e-3, 4e-4, 3e-4, 3e-4, 2e-3],
            robot_rotation: 2e-4,
            robot_translation: 1e-4,
            estimated: false,
            chi2_per_dof: 1.0,
        }
    }

    #[test]
    fn the_covariance_is_what_a_monte_carlo_of_the_noise_model_gives() {
        // Draw camera and robot perturbations as the model states them and compare the residual's
        // sample covariance with pose_covariance.
        let mut rng = Rng::new(5);
        let (x, y, b) = (rng.isometry(0.1), rng.isometry(0.5), rng.isometry(0.5));
        let setup = Setup::EyeInHand;
        let n = noise();
        let m = chain_robot(&b, setup);
        let c0 = predicted_camera(&m, &x, &y);
        let predicted = pose_covariance(&n, &robot_noise_jacobian(&m, &c0, &x, &y, setup));
        let draws = 20_000;
        let mut sample = Matrix6::zeros();
        for _ in 0..draws {
            let cam = nalgebra::Vector6::from_fn(|k, _| rng.normal() * n.camera_axes[k]);
            let c = Isometry3::from_parts(
                nalgebra::Translation3::from(c0.translation.vector + cam.fixed_rows::<3>(3)),
                crate::geometry::rotation::so3_exp(&cam.fixed_rows::<3>(0).into_owned()) * c0.rotation,
            );
            let phi = rng.normal_vector(n.robot_rotation);
            let rho = rng.normal_vector(n.robot_translation);
            let noisy_b = b * Isometry3::from_parts(rho.into(), crate::geometry::rotation::so3_exp(&phi));
            let r = residual_and_jacobian(&chain_robot(&noisy_b, setup), &c, &x, &y).0;
            sample += r * r.transpose();
        }
        sample /= draws as f64;
        for i in 0..6 {
            let s = (predicted[(i, i)]).sqrt();
            assert!(((sample[(i, i)]).sqrt() / s - 1.0).abs() < 0.03, "axis {i}: {sample} vs {predicted}");
        }
    }

    #[test]
    fn a_predicted_pose_has_zero_residual_and_positive_information() {
        let mut rng = Rng::new(8);
        let (x, y, b) = (rng.isometry(0.1), rng.isometry(0.5), rng.isometry(0.5));
        for setup in [Setup::EyeInHand, Setup::EyeToHand] {
            let m = chain_robot(&b, setup);
            let c = predicted_camera(&m, &x, &y);
            let term = pose_term(&m, &c, &x, &y, setup, &noise());
            assert!(term.residual.norm() < 1e-12);
            let info = term.information().expect("a positive definite covariance");
            // One pose determines 6 of the 12 parameters: rank 6, positive semi-definite.
            let eig = info.symmetric_eigenvalues();
            assert_eq!(eig.iter().filter(|&&v| v > 1e-6 * eig.max()).count(), 6);
            assert!(eig.min() > -1e-6 * eig.max());
        }
    }
}
