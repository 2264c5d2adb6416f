//! Camera poses whose errors accumulate along the path: visual odometry, SLAM, any camera pose
//! integrated from relative motions. Each step adds its own error, so pose `i` carries the sum of
//! the steps before it (a random walk), and the absolute-pose model of [`super::poses`], which
//! takes every pose's error as independent, weighs the late poses as if they were as good as the
//! early ones.
//!
//! - **Test.** In time order, the chain residuals `r_i` of the pose refinement are independent
//!   when the poses' errors are, and a random walk when they accumulate. Von Neumann's ratio
//!   (1941) of the mean squared successive difference to the variance,
//!   `eta = [sum |r_(i+1) - r_i|^2 / (N - 1)] / [sum |r_i - mean r|^2 / N]`, is 2 for independent
//!   residuals, `2 (1 - rho)` for residuals correlated `rho` from one pose to the next, and near
//!   `6 / N` for a random walk. [`SerialRatios::accumulating`] asks for a strong signal: the
//!   rotation block below 0.6 (`rho > 0.7`) and the product of both below 1.5, on at least
//!   [`MIN_POSES`] poses. Stations recorded with smooth robot errors stay above it (the shared
//!   recordings' ratios: `python benchmarks/real_heldout.py`).
//! - **Estimate.** The errors of the steps between successive poses are independent under that
//!   model, so the maximum-likelihood X comes from the steps alone: `A_k X = X B_k` with
//!   `A_k = M_(k+1)^-1 M_k` and `B_k = C_(k+1) C_k^-1` (from `M X C = Y`), refined as the motion
//!   refinement of [`super::motions`] does (seed 000 eqs. 8-9), with the camera's scale as a 7th
//!   parameter when it is unknown (`B_k`'s translation is linear in it). Y, which the steps do not
//!   see, is the chordal mean of `M_i X C_i`. The covariance is X's (and the scale's); the white
//!   robot noise makes successive steps' errors negatively correlated, which the independent-steps
//!   covariance ignores, so it errs on the wide side.

use super::lm::{fit, Problem};
use super::motions::{motion_residual_and_jacobian, robot_noise_jacobian};
use super::poses::pose_residual;
use super::scale::{scaled_view, LogScale};
use super::{mean_y, RefineOptions, Refinement};
use crate::error::{Error, Location, Result};
use crate::geometry::rotation::so3_exp;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix6, SVector, Translation3, Vector3};

/// How the camera poses' errors are modelled by the refinement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraErrors {
    /// Independent per pose unless the residuals show that they accumulate ([`SerialRatios`]).
    Auto,
    /// Independent per pose (a target seen in each image).
    Independent,
    /// Accumulating along the path (odometry): X from the steps between successive poses.
    Accumulating,
}

impl CameraErrors {
    /// Names as the bindings accept them.
    pub const NAMES: [&'static str; 3] = ["auto", "independent", "accumulating"];

    /// The name of a setting.
    pub fn as_str(self) -> &'static str {
        match self {
            CameraErrors::Auto => "auto",
            CameraErrors::Independent => "independent",
            CameraErrors::Accumulating => "accumulating",
        }
    }

    /// The setting of a name; the error lists the names.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "auto" => Ok(CameraErrors::Auto),
            "independent" => Ok(CameraErrors::Independent),
            "accumulating" => Ok(CameraErrors::Accumulating),
            _ => Err(Error::invalid(
                Location::whole("camera_errors"),
                format!("unknown setting {name:?}"),
                "use 'auto' (the default), 'independent' (a target seen in every image) or 'accumulating' (camera \
                 poses from visual odometry or SLAM)",
            )),
        }
    }
}

/// Fewest poses for the automatic test: below, a ratio rests on too few differences.
pub const MIN_POSES: usize = 20;
/// One block's ratio below this (`rho > 0.7` from one pose to the next)...
const STRONG: f64 = 0.6;
/// ...and the product of both blocks' below this, for the errors to count as accumulating.
const JOINT: f64 = 1.5;

/// Von Neumann's ratio of the chain residuals in time order, per block (see the module text):
/// 2 for independent residuals, small when they accumulate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SerialRatios {
    /// Of the rotation residuals.
    pub rotation: f64,
    /// Of the translation residuals.
    pub translation: f64,
}

impl SerialRatios {
    /// Whether the residuals accumulate beyond doubt (finite ratios only). The rotation block must
    /// show it: a camera scale that drifts along the path (monocular SLAM) leaves the translation
    /// residuals smooth while the rotations stay independent, and the steps do not model that.
    pub fn accumulating(&self) -> bool {
        let (r, t) = (self.rotation, self.translation);
        r.is_finite() && t.is_finite() && r < STRONG && r * t < JOINT
    }
}

/// The ratios of the pose residuals `(log(R_C R_P^T), t_C - t_P)` of `poses` (time order) at
/// `(x, y)`; `None` below three poses or when a block has no spread.
pub fn serial_ratios(
    poses: &[(Isometry3<f64>, Isometry3<f64>)],
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
) -> Option<SerialRatios> {
    if poses.len() < 3 {
        return None;
    }
    let residuals: Vec<SVector<f64, 6>> = poses.iter().map(|(m, c)| pose_residual(m, c, x, y)).collect();
    let n = residuals.len() as f64;
    let mean = residuals.iter().sum::<SVector<f64, 6>>() / n;
    let ratio = |k: usize| {
        let block = |v: &SVector<f64, 6>| v.fixed_rows::<3>(k).into_owned();
        let spread = residuals.iter().map(|r| (block(r) - block(&mean)).norm_squared()).sum::<f64>() / n;
        let steps = residuals.windows(2).map(|w| (block(&w[1]) - block(&w[0])).norm_squared()).sum::<f64>() / (n - 1.0);
        (spread > 0.0 && spread.is_finite()).then(|| steps / spread)
    };
    Some(SerialRatios { rotation: ratio(0)?, translation: ratio(3)? })
}

/// The steps between successive pose pairs `(M_k, C_k)`, `(M_(k+1), C_(k+1))`: `A_k X = X B_k`.
fn steps(poses: &[(Isometry3<f64>, Isometry3<f64>)]) -> Vec<(Isometry3<f64>, Isometry3<f64>)> {
    poses.windows(2).map(|w| (w[1].0.inverse() * w[0].0, w[1].1 * w[0].1.inverse())).collect()
}

/// X over the steps, with `ln s` as a 7th parameter when `scaled`.
struct StepProblem<'a> {
    steps: &'a [(Isometry3<f64>, Isometry3<f64>)],
    scaled: bool,
    length: f64,
}

type State = (Isometry3<f64>, f64);

impl StepProblem<'_> {
    fn camera_step(&self, k: usize, log_scale: f64) -> Isometry3<f64> {
        scaled_view(&self.steps[k].1, log_scale.exp())
    }
}

impl Problem for StepProblem<'_> {
    type State = State;
    fn params(&self) -> usize {
        6 + usize::from(self.scaled)
    }
    fn len(&self) -> usize {
        self.steps.len()
    }
    fn residual(&self, s: &State, i: usize) -> SVector<f64, 6> {
        self.residual_and_jacobian(s, i).0
    }
    fn residual_and_jacobian(&self, (x, l): &State, i: usize) -> (SVector<f64, 6>, DMatrix<f64>) {
        let b = self.camera_step(i, *l);
        let (mut r, j) = motion_residual_and_jacobian(&self.steps[i].0, &b, x);
        let mut jac = DMatrix::zeros(6, self.params());
        jac.view_mut((0, 0), (6, 6)).copy_from(&j);
        if self.scaled {
            // The translation residual in the camera's unit, e' = e / s with
            // e = (R_A t_X + t_A) - (R_X s t_B + t_X): the camera's noise then does not shrink with
            // s. In the robot's unit the fit would shrink s to shrink it (errors in variables: the
            // steps' translations are short against their noise, so the scale came out 10% low on
            // KinHEC's monocular vo_drift sequences). d e' / d ln s = -R_X t_B - e'.
            let inv = (-*l).exp();
            let mut trans = r.fixed_rows_mut::<3>(3);
            trans *= inv;
            let mut rows = jac.view_mut((3, 0), (3, 6));
            rows *= inv;
            let column = -(x.rotation * b.translation.vector) * inv - r.fixed_rows::<3>(3);
            jac.view_mut((3, 6), (3, 1)).copy_from(&column);
        }
        (r, jac)
    }
    fn apply(&self, (x, l): &State, d: &DVector<f64>) -> State {
        let w = Vector3::new(d[0], d[1], d[2]);
        let v = Vector3::new(d[3], d[4], d[5]);
        let x = Isometry3::from_parts(Translation3::from(x.translation.vector + v), x.rotation * so3_exp(&w));
        (x, if self.scaled { l + d[6] } else { *l })
    }
    fn step_size(&self, d: &DVector<f64>) -> f64 {
        let scale = if self.scaled { d[6].abs() } else { 0.0 };
        d.rows(0, 3).norm() + d.rows(3, 3).norm() / self.length + scale
    }
    fn robot_rotation_spread(&self, (x, l): &State, i: usize) -> Matrix6<f64> {
        let mut g =
            robot_noise_jacobian(&self.steps[i].0, &self.camera_step(i, *l), x).fixed_columns::<3>(0).into_owned();
        if self.scaled {
            // The translation residual is in the camera's unit (see residual_and_jacobian).
            let mut rows = g.fixed_rows_mut::<3>(3);
            rows *= (-*l).exp();
        }
        g * g.transpose()
    }
    fn length(&self) -> f64 {
        self.length
    }
    fn camera_groups(&self) -> &'static [[bool; 6]] {
        &super::lm::MOTION_GROUPS
    }
}

/// X (and, with `scaled`, the camera's scale relative to the poses given) over the steps between
/// successive pose pairs of `poses` (time order), from `x0`; Y the chordal mean of `M_i X C_i`.
/// The refinement's residuals and weights are per pose (a pose's weight the smaller of its
/// steps'), its covariance X's 6 x 6 (the marginal, with the scale's uncertainty in it), `length`
/// the camera's mean distance to the target as for the pose refinement.
///
/// Errors: [`Error::InsufficientData`] below three poses; [`Error::DegenerateMotion`] when the steps
/// cannot determine X (or the scale); bad options: `InvalidInput`.
pub fn refine_steps(
    poses: &[(Isometry3<f64>, Isometry3<f64>)],
    x0: &Isometry3<f64>,
    scaled: bool,
    options: &RefineOptions,
) -> Result<(Refinement, Option<LogScale>)> {
    let length = super::poses::checked_length(poses, options)?;
    let steps = steps(poses);
    let problem = StepProblem { steps: &steps, scaled, length };
    let mut fit = fit(&problem, (*x0, 0.0), options)?;
    let (x, log_scale) = fit.state;
    let scale = if scaled {
        let variance = fit.covariance[(6, 6)];
        if !(log_scale.is_finite() && variance.is_finite() && variance >= 0.0) {
            return Err(Error::DegenerateMotion { reason: "the camera's scale is undetermined".into() });
        }
        fit.covariance = fit.covariance.view((0, 0), (6, 6)).into_owned();
        fit.misfit.truncate(2);
        Some(LogScale { value: log_scale, sigma: variance.sqrt() })
    } else {
        None
    };
    let s = log_scale.exp();
    let metric: Vec<_> = poses.iter().map(|(m, c)| (*m, scaled_view(c, s))).collect();
    let y = mean_y(&metric, &x);
    let residuals: Vec<(f64, f64)> = metric
        .iter()
        .map(|(m, c)| {
            let r = pose_residual(m, c, &x, &y);
            (r.fixed_rows::<3>(0).norm(), r.fixed_rows::<3>(3).norm())
        })
        .collect();
    let step_weights = std::mem::take(&mut fit.weights);
    let weight = |i: usize| {
        let before = i.checked_sub(1).and_then(|k| step_weights.get(k));
        before.into_iter().chain(step_weights.get(i)).copied().fold(1.0_f64, f64::min)
    };
    fit.weights = (0..poses.len()).map(weight).collect();
    let mut refinement = Refinement::from_fit(x, Some(y), fit, options.loss, residuals, length * s);
    refinement.camera_errors = CameraErrors::Accumulating;
    Ok((refinement, scale))
}

/// The pose refinement `refined` of the poses `refined.indices` among `all` (time order; with
/// `log_scale`, the camera translations of `all` times `exp(log_scale)` are those it fitted)
/// under the camera error model of `options`: as it is for independent errors, or, when they
/// accumulate (stated, or found by [`SerialRatios::accumulating`] on at least [`MIN_POSES`] poses),
/// replaced by [`refine_steps`] from its X (below [`MIN_POSES`] poses nothing is tested: the
/// ratios need more). Then the poses are judged by their steps instead of
/// by the robust pipeline's verdict, which took the late poses of a drifting path for bad ones
/// ([`judged_by_steps`]), and X is refitted once on the poses that verdict keeps. The ratios are
/// recorded where tested; `indices` name the poses of the answer.
pub fn under_camera_errors(
    mut refined: Refinement,
    all: &[(Isometry3<f64>, Isometry3<f64>)],
    log_scale: Option<LogScale>,
    options: &RefineOptions,
) -> Result<(Refinement, Option<LogScale>)> {
    let stated = options.camera_errors == CameraErrors::Accumulating;
    if options.camera_errors == CameraErrors::Independent || (!stated && refined.indices.len() < MIN_POSES) {
        return Ok((refined, log_scale));
    }
    let s = log_scale.map_or(1.0, |l| l.value.exp());
    let kept: Vec<_> =
        refined.indices.iter().filter_map(|&i| all.get(i)).map(|(m, c)| (*m, scaled_view(c, s))).collect();
    let serial = refined.y.and_then(|y| serial_ratios(&kept, &refined.x, &y));
    let accumulate = stated || serial.is_some_and(|r| r.accumulating());
    if !accumulate {
        refined.serial = serial;
        return Ok((refined, log_scale));
    }
    let scaled = log_scale.is_some();
    let on = |indices: &[usize]| -> Result<(Refinement, Option<LogScale>)> {
        let poses: Vec<_> = indices.iter().filter_map(|&i| all.get(i).copied()).collect();
        let (mut steps, scale) = refine_steps(&poses, &refined.x, scaled, options)?;
        steps.indices = indices.to_vec();
        steps.serial = serial;
        Ok((steps, scale))
    };
    let first = on(&refined.indices)?;
    let verdict = judged_by_steps(&first.0, all, first.1.map_or(0.0, |l| l.value));
    if verdict == refined.indices || verdict.len() < 3 {
        return Ok(first);
    }
    on(&verdict)
}

/// Whether `poses` (time order) show accumulating camera errors before anything is refined:
/// Daniilidis' solve on the steps between successive poses, Y the chordal mean of `M_i X C_i`,
/// and [`SerialRatios::accumulating`] on their residuals, from [`MIN_POSES`] poses. The
/// calibration reads it after the robust stage's rival-group refusal, which a drifting path trips,
/// to decide whether to run again without it.
pub fn accumulating_at_first_sight(poses: &[(Isometry3<f64>, Isometry3<f64>)]) -> bool {
    if poses.len() < MIN_POSES {
        return false;
    }
    let motions: Vec<crate::motion::Motion> = steps(poses)
        .into_iter()
        .enumerate()
        .map(|(k, (a, b))| crate::motion::Motion { a, b, from: k, to: k + 1 })
        .collect();
    let Ok(solution) = crate::solvers::solve(crate::solvers::Method::Daniilidis, &motions, &Default::default()) else {
        return false;
    };
    let y = mean_y(poses, &solution.x);
    serial_ratios(poses, &solution.x, &y).is_some_and(|r| r.accumulating())
}

/// Below this probability of the chi-square (6 dof) a step's Mahalanobis distance counts as
/// disagreeing.
const STEP_AGREEMENT: f64 = 0.999;

/// The poses of `all` (time order) that the step refinement `fit` keeps: a bad pose spoils both
/// of its steps, a jump of the odometry only one, so a pose is set aside when every step it makes
/// with its neighbours disagrees (Mahalanobis distance against the fit's noise model beyond the
/// chi-square quantile of [`STEP_AGREEMENT`]); one pass, over the steps between successive poses.
fn judged_by_steps(fit: &Refinement, all: &[(Isometry3<f64>, Isometry3<f64>)], log_scale: f64) -> Vec<usize> {
    let limit = super::reprojection::chi2_6_quantile(STEP_AGREEMENT);
    let s = log_scale.exp();
    let agrees: Vec<bool> = steps(all)
        .iter()
        .map(|(a, b)| {
            let b = scaled_view(b, s);
            let (r, _) = motion_residual_and_jacobian(a, &b, &fit.x);
            let cov = super::pose_covariance(&fit.noise, &robot_noise_jacobian(a, &b, &fit.x));
            cov.cholesky().is_some_and(|c| r.dot(&c.solve(&r)) <= limit)
        })
        .collect();
    (0..all.len())
        .filter(|&i| {
            let before = i.checked_sub(1).and_then(|k| agrees.get(k));
            let after = agrees.get(i);
            before.into_iter().chain(after).any(|&a| a)
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    use crate::sim::perturb;

    #[test]
    fn the_steps_satisfy_ax_equals_xb() {
        let mut rng = crate::sim::Rng::new(5);
        let (x, y) = (rng.isometry(0.1), rng.isometry(0.8));
        let poses: Vec<_> = (0..4)
            .map(|_| {
                let m = rng.isometry(0.8);
                (m, x.inverse() * m.inverse() * y)
            })
            .collect();
        for (a, b) in steps(&poses) {
            let gap = (a * x).to_homogeneous() - (x * b).to_homogeneous();
            assert!(gap.abs().max() < 1e-12, "A X - X B = {gap}");
        }
    }

    #[test]
    fn independent_residuals_give_ratios_near_two_and_a_walk_far_below() {
        let mut rng = crate::sim::Rng::new(11);
        let (x, y) = (rng.isometry(0.3), rng.isometry(0.5));
        let n = 200;
        // A smooth path, as a recording's keyframes are.
        let mut at = rng.isometry(0.5);
        let robot: Vec<_> = (0..n)
            .map(|_| {
                at = perturb(&at, &mut rng, 0.05, 0.02);
                at
            })
            .collect();
        let truth = |m: &Isometry3<f64>| x.inverse() * m.inverse() * y;
        let independent: Vec<_> = robot.iter().map(|m| (*m, perturb(&truth(m), &mut rng, 1e-3, 1e-3))).collect();
        let mut walk = Isometry3::identity();
        let accumulated: Vec<_> = robot
            .iter()
            .map(|m| {
                walk = perturb(&walk, &mut rng, 1e-3, 1e-3);
                (*m, walk * truth(m))
            })
            .collect();
        let white = serial_ratios(&independent, &x, &y).unwrap();
        let drift = serial_ratios(&accumulated, &x, &y).unwrap();
        for v in [white.rotation, white.translation] {
            assert!((1.6..2.4).contains(&v), "independent: {white:?}");
        }
        assert!(!white.accumulating());
        for v in [drift.rotation, drift.translation] {
            assert!(v < 0.2, "random walk: {drift:?}");
        }
        assert!(drift.accumulating());
    }

    #[test]
    fn smooth_translations_alone_are_not_taken_for_accumulating_errors() {
        // A drifting monocular scale: the translations smooth, the rotations independent.
        assert!(!SerialRatios { rotation: 2.0, translation: 0.05 }.accumulating());
        assert!(SerialRatios { rotation: 0.3, translation: 2.0 }.accumulating());
        assert!(!SerialRatios { rotation: 0.5, translation: 3.5 }.accumulating());
    }
}
