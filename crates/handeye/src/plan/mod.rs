//! The next best pose: which robot poses to record next so that X is determined fastest (after
//! Yang, Rebello, Waslander 2023, "Next-Best-View Selection for Robot Eye-in-Hand Calibration",
//! arXiv 2303.06766, which picks the view of largest expected information gain).
//!
//! For a candidate robot pose, X and Y predict the camera pose it would see
//! (`C = X^-1 M^-1 Y`, [`PoseModel::predicted_camera`]), and the refinement's Jacobian there with
//! the noise model's weight gives the information the measurement would add, `J^T W J` (12 x 12,
//! over X and Y). Adding it to the current information `H = P^-1` predicts the covariance after
//! the pose, `(H + J^T W J)^-1`, before the robot moves.
//!
//! Whose covariance: the one of the estimator that will run. Below 12 poses the refinement
//! weighs every pose with one rotation and one translation variance (and no robot noise) unless
//! the data reject that shape (refine/lm.rs, its likelihood-ratio test), while
//! real camera poses are several times worse along the optical axis than across it and the
//! robot's noise grows with the lever arm (docs/design REAL_DATA.md). Those weights `W` are not the
//! inverse of the poses' true covariance `S`, so the estimate's covariance is the sandwich
//! `A^-1 B A^-1`, `A = sum J^T W J`, `B = sum J^T W S W J` (the covariance of weighted least
//! squares under mis-specified weights; e.g. Seber & Wild 2003, "Nonlinear Regression", 2.1.4),
//! not `A^-1`. The planner predicts the sandwich: `W` from the model's noise (the weights
//! calibrate uses), `S` from the planning noise ([`PlanningNoise`]): the model's own
//! (`Calibration`, the default of the bindings), or, with `Typical`, a prior of the typical shape
//! ([`typical_noise`]) scaled to the misfit the model measured until the data identify the shape
//! (a stated noise, or the per-axis model: from 12 poses, or from 8 where the data show the
//! shape). With `S = W^-1` the sandwich is `A^-1`, the information form. In
//! benchmarks/next_pose.py neither chooses better overall (`Typical`: lower translation error of
//! X, higher rotation error, under anisotropic noise); `Typical`'s sigmas match calibrate's
//! scatter below 12 poses better.
//!
//! Criterion: D-optimality on X alone (Ds-optimality, Y being a nuisance): the candidate that most
//! reduces `log det` of X's 6 x 6 block of the predicted covariance, i.e. shrinks the volume of
//! its uncertainty ellipsoid most. Unlike the trace (A-optimality), the determinant does not
//! depend on the units: changing metres to millimetres multiplies every candidate's determinant
//! by the same factor, so rotation and translation need no exchange rate. `k` poses are chosen
//! greedily, each with the information of those chosen before it.

pub mod spread;
pub use spread::{suggest_spread, SpreadSuggestion};

use crate::calibrate::{absolute_poses, CalibrateOptions};
use crate::entry::calibrate;
use crate::error::{Error, Location, Result};
use crate::geometry::rotation::so3_exp;
use crate::information::{chain_robot, pose_term, spd_inverse, Matrix12, PoseModel};
use crate::motion::Setup;
use crate::refine::NoiseModel;
use crate::rng::Rng;
use nalgebra::{Isometry3, Matrix4, Matrix6, Translation3, Vector3};

/// The poses [`suggest`] picks, best first, and what it predicts for each.
#[derive(Debug, Clone, PartialEq)]
pub struct Suggestion {
    /// Indices into the candidates, best first.
    pub indices: Vec<usize>,
    /// X's 6 x 6 covariance (`(w_x, v_x)`, as [`PoseModel::covariance_x`]) predicted after each
    /// suggested pose is added, in order.
    pub predicted_covariance_x: Vec<Matrix6<f64>>,
    /// The reduction of `log det` of X's covariance each pose brings, in order (nats; `exp` of
    /// half of it is the factor by which the uncertainty ellipsoid's volume shrinks).
    pub gains: Vec<f64>,
    /// X's covariance now, before any suggested pose (the model's).
    pub current_covariance_x: Matrix6<f64>,
    /// X's covariance now as the planner predicts it (the sandwich over the recorded poses with
    /// the planning noise), the start of `predicted_covariance_x` and `gains`.
    pub planned_covariance_x: Matrix6<f64>,
}

/// The typical noise of real poses the planner assumes until the data identify its shape
/// (REAL_DATA.md, "Noise is not what the simulations assume"): camera tilts 0.05 deg, rotation
/// about the optical axis 0.02 deg, translation 0.2 mm across and 1.0 mm along the optical axis
/// (PnP's depth error is several times its lateral error), robot 0.02 deg and 0.2 mm (industrial
/// arms: a few hundredths of a degree, a few tenths of a mm). Metres and radians. Only its shape
/// steers the choice: [`suggest`] scales it to the misfit the model measured.
pub fn typical_noise() -> NoiseModel {
    let (deg, mm) = (1f64.to_radians(), 1e-3);
    NoiseModel {
        camera_rotation: (((2.0 * 0.05f64.powi(2) + 0.02f64.powi(2)) / 3.0).sqrt()) * deg,
        camera_translation: (((2.0 * 0.2f64.powi(2) + 1.0f64.powi(2)) / 3.0).sqrt()) * mm,
        camera_axes: [0.05 * deg, 0.05 * deg, 0.02 * deg, 0.2 * mm, 0.2 * mm, 1.0 * mm],
        robot_rotation: 0.02 * deg,
        robot_translation: 0.2 * mm,
        estimated: false,
        chi2_per_dof: 1.0,
    }
}

/// Whether the model's noise says the data identified its shape: stated, or estimated per axis
/// (the refinement's per-axis model; below 12 poses it has one rotation and one translation
/// variance, the same on every axis, unless the data rejected that shape).
fn noise_shape_known(noise: &NoiseModel) -> bool {
    let a = &noise.camera_axes;
    let same = |v: &[f64]| v.iter().all(|x| (x - v[0]).abs() <= 1e-9 * v[0].abs().max(f64::MIN_POSITIVE));
    !(noise.estimated && same(&a[..3]) && same(&a[3..]))
}

/// One pose's share of the sandwich: `(J^T W J, J^T W S W J)`, `W` the model's weight and `S`
/// the planning noise's covariance, at the camera pose the model predicts for it; `None` when a
/// covariance is singular.
fn sandwich_terms(
    model: &PoseModel,
    planning: &NoiseModel,
    base_t_flange: &Isometry3<f64>,
) -> Option<(Matrix12, Matrix12)> {
    let m = chain_robot(base_t_flange, model.setup);
    let c = model.predicted_camera(base_t_flange);
    let weighted = pose_term(&m, &c, &model.x, &model.y, model.setup, &model.noise);
    let truth = pose_term(&m, &c, &model.x, &model.y, model.setup, planning);
    let w = weighted.covariance.cholesky()?.inverse();
    let wj = w * weighted.jacobian;
    Some((weighted.jacobian.transpose() * wj, wj.transpose() * truth.covariance * wj))
}

/// Which noise the planner takes the poses to have while their shape is not identified.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanningNoise {
    /// [`typical_noise`]'s shape at the measured level: the sandwich of the module documentation.
    Typical,
    /// The calibration's own noise model (`S = W^-1`): the information form `A^-1`.
    Calibration,
}

impl std::str::FromStr for PlanningNoise {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "typical" => Ok(Self::Typical),
            "calibration" => Ok(Self::Calibration),
            other => Err(Error::invalid(
                Location::whole("planning_noise"),
                format!("is {other:?}"),
                "use \"typical\" (typical anisotropic pose noise until the data identify it) or \"calibration\" \
                 (the calibration's noise model)",
            )),
        }
    }
}

/// The planning noise of the module documentation for `model` with the poses `recorded`:
/// the model's own noise when its shape is known or `choice` says so, else [`typical_noise`]
/// scaled so that the recorded poses' weighted misfit under it, `mean tr(W S)`, is 6 per pose, as
/// under the model.
pub fn planning_noise(model: &PoseModel, recorded: &[Isometry3<f64>], choice: PlanningNoise) -> NoiseModel {
    if choice == PlanningNoise::Calibration || noise_shape_known(&model.noise) {
        return model.noise;
    }
    let prior = typical_noise();
    let traces: Vec<f64> = recorded
        .iter()
        .filter_map(|b| {
            let m = chain_robot(b, model.setup);
            let c = model.predicted_camera(b);
            let weighted = pose_term(&m, &c, &model.x, &model.y, model.setup, &model.noise);
            let truth = pose_term(&m, &c, &model.x, &model.y, model.setup, &prior);
            let w = weighted.covariance.cholesky()?.inverse();
            Some((w * truth.covariance).trace())
        })
        .filter(|t| t.is_finite() && *t > 0.0)
        .collect();
    if traces.is_empty() {
        return prior;
    }
    let scale = (6.0 * traces.len() as f64 / traces.iter().sum::<f64>()).sqrt();
    NoiseModel {
        camera_rotation: prior.camera_rotation * scale,
        camera_translation: prior.camera_translation * scale,
        camera_axes: prior.camera_axes.map(|v| v * scale),
        robot_rotation: prior.robot_rotation * scale,
        robot_translation: prior.robot_translation * scale,
        ..prior
    }
}

/// The model to plan from: the calibration of the poses so far (`base_T_flange`,
/// `camera_T_target`, 4x4 row-major, metres) with `options`, and its refinement's X, Y,
/// covariance and noise model.
///
/// Errors: those of [`crate::calibrate`] (bad poses, data that cannot determine X yet).
pub fn model_from_poses(
    base_t_flange: &[Matrix4<f64>],
    camera_t_target: &[Matrix4<f64>],
    setup: Setup,
    options: &CalibrateOptions,
) -> Result<PoseModel> {
    let cal = calibrate(base_t_flange, camera_t_target, setup, options)?;
    let (robot, camera) = absolute_poses(base_t_flange, camera_t_target, options.rotation_tolerance)?;
    PoseModel::from_calibration(&cal, &robot, &camera)
}

/// X's block of the sandwich `A^-1 B A^-1`, or `None` when `A` is not positive definite.
fn covariance_x(a: &Matrix12, b: &Matrix12) -> Option<Matrix6<f64>> {
    let ai = spd_inverse(a)?;
    Some((ai * b * ai).fixed_view::<6, 6>(0, 0).into_owned())
}

/// `log det` of a covariance, or `None` when it is not positive definite.
fn log_det(p: &Matrix6<f64>) -> Option<f64> {
    let chol = ((p + p.transpose()) * 0.5).cholesky()?;
    Some(2.0 * chol.l().diagonal().iter().map(|d| d.ln()).sum::<f64>())
}

/// Refuses `k = 0` and an `allowed` mask whose length is not the candidates' (shared by
/// [`suggest`] and [`suggest_spread`]).
fn check_request(k: usize, candidates: usize, allowed: Option<&[bool]>) -> Result<()> {
    if k == 0 {
        return Err(Error::invalid(Location::whole("k"), "is 0", "ask for at least one pose"));
    }
    match allowed {
        Some(a) if a.len() != candidates => Err(Error::ShapeMismatch {
            location: Location::whole("allowed"),
            expected: format!("one flag per candidate ({candidates})"),
            got: format!("{} flags", a.len()),
            remedy: "pass a boolean mask as long as the candidates".into(),
        }),
        _ => Ok(()),
    }
}

/// Picks `k` of `candidates` (robot poses `base_T_flange`) greedily by the criterion of the
/// module documentation, from `model` and the robot poses `recorded` it was estimated from
/// (`base_T_flange`, all of them; they carry the sandwich's recorded part), with the planning
/// noise `choice` ([`planning_noise`]); `allowed[j] = false` leaves candidate j out (e.g. it
/// would not see the target).
///
/// Errors: [`Error::InvalidInput`] for `k = 0`, fewer usable candidates than `k`, a length of
/// `allowed` other than the candidates', or recorded poses that do not determine X and Y.
pub fn suggest(
    model: &PoseModel,
    recorded: &[Isometry3<f64>],
    candidates: &[Isometry3<f64>],
    k: usize,
    allowed: Option<&[bool]>,
    choice: PlanningNoise,
) -> Result<Suggestion> {
    check_request(k, candidates.len(), allowed)?;
    let undetermined = || {
        Error::invalid(
            Location::whole("recorded"),
            "the recorded poses do not determine X and Y (their information is singular)",
            "calibrate on poses that determine X first (at least three, rotating about two axes) and pass their \
             robot poses",
        )
    };
    let planning = planning_noise(model, recorded, choice);
    let (mut a, mut b) = (Matrix12::zeros(), Matrix12::zeros());
    for pose in recorded {
        if let Some((ai, bi)) = sandwich_terms(model, &planning, pose) {
            a += ai;
            b += bi;
        }
    }
    let planned_covariance_x = covariance_x(&a, &b).ok_or_else(undetermined)?;
    let mut current = log_det(&planned_covariance_x).ok_or_else(undetermined)?;
    let terms: Vec<Option<(Matrix12, Matrix12)>> = candidates
        .iter()
        .enumerate()
        .map(|(j, c)| if allowed.is_none_or(|m| m[j]) { sandwich_terms(model, &planning, c) } else { None })
        .collect();
    let usable = terms.iter().filter(|t| t.is_some()).count();
    if usable < k {
        return Err(Error::invalid(
            Location::whole("candidates"),
            format!("{usable} of the {} candidates are usable, fewer than k = {k}", candidates.len()),
            "give more candidate poses (e.g. from candidate_poses), relax the visibility filter, or ask for fewer",
        ));
    }
    let mut chosen = vec![false; candidates.len()];
    let mut out = Suggestion {
        indices: Vec::with_capacity(k),
        predicted_covariance_x: Vec::with_capacity(k),
        gains: Vec::with_capacity(k),
        current_covariance_x: model.covariance_x(),
        planned_covariance_x,
    };
    for _ in 0..k {
        let best = terms
            .iter()
            .enumerate()
            .filter(|(j, _)| !chosen[*j])
            .filter_map(|(j, t)| {
                let (ai, bi) = t.as_ref()?;
                let p = covariance_x(&(a + ai), &(b + bi))?;
                Some((j, log_det(&p)?, p))
            })
            .min_by(|x, y| x.1.total_cmp(&y.1));
        let Some((j, value, p)) = best else { break };
        chosen[j] = true;
        if let Some((ai, bi)) = &terms[j] {
            a += ai;
            b += bi;
        }
        out.indices.push(j);
        out.predicted_covariance_x.push(p);
        out.gains.push(current - value);
        current = value;
    }
    Ok(out)
}

/// `count` robot poses around `start` (`base_T_flange`), seeded: each rotated about an axis of
/// the flange frame drawn uniformly, by an angle drawn uniformly from 0 to `max_rotation`, and
/// shifted in the base frame uniformly within `+-max_translation` per axis: the region
/// easy_handeye's fixed pattern samples (+-25 deg, +-10 cm by default), with its angles spread
/// as the pattern spreads them (none, half and full angle), for [`suggest`] to choose from.
///
/// With a `pivot` (a point in the flange frame, metres), each rotation turns the flange about that
/// point instead of its origin: with the pivot on the target (eye-in-hand: where the camera looks
/// at it; eye-to-hand: the target's centre on the flange) the target stays in view.
///
/// Errors: [`Error::InvalidInput`] for a non-finite or negative range, a rotation range over
/// 180 deg, a non-finite pivot, or no poses asked for.
pub fn candidate_poses(
    start: &Isometry3<f64>,
    max_rotation: f64,
    max_translation: f64,
    count: usize,
    seed: u64,
    pivot: Option<Vector3<f64>>,
) -> Result<Vec<Isometry3<f64>>> {
    if !(max_rotation.is_finite() && (0.0..=std::f64::consts::PI).contains(&max_rotation)) {
        return Err(Error::invalid(
            Location::whole("rotation_deg"),
            format!("is {} deg", max_rotation.to_degrees()),
            "give a rotation range from 0 to 180 degrees, e.g. 25",
        ));
    }
    if !(max_translation.is_finite() && max_translation >= 0.0) {
        return Err(Error::invalid(
            Location::whole("translation_mm"),
            format!("is {} mm", max_translation * 1e3),
            "give a non-negative translation range, e.g. 100",
        ));
    }
    if count == 0 {
        return Err(Error::invalid(Location::whole("count"), "is 0", "ask for at least one candidate, e.g. 500"));
    }
    if pivot.is_some_and(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(Error::invalid(
            Location::whole("pivot"),
            "contains NaN or infinity",
            "give a point in the flange frame in metres, or None",
        ));
    }
    let pivot = pivot.unwrap_or_else(Vector3::zeros);
    let mut rng = Rng::new(seed);
    Ok((0..count)
        .map(|_| {
            let axis = loop {
                let v = rng.normal_vector(1.0);
                if v.norm() > 1e-9 {
                    break v.normalize();
                }
            };
            let angle = max_rotation * rng.uniform();
            let shift = Vector3::from_fn(|_, _| (2.0 * rng.uniform() - 1.0) * max_translation);
            // Turning about the pivot p (flange frame): the flange moves by (I - R) p in its frame.
            let turn = so3_exp(&(axis * angle));
            let moved = start.rotation * (pivot - turn * pivot);
            Isometry3::from_parts(Translation3::from(start.translation.vector + moved + shift), start.rotation * turn)
        })
        .collect())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn noise(estimated: bool) -> NoiseModel {
        NoiseModel {
            camera_rotation: 1e-3,
            camera_translation: 1e-3,
            camera_axes: [1e-3; 6],
            robot_rotation: 0.0,
            robot_translation: 0.0,
            estimated,
            chi2_per_dof: 1.0,
        }
    }

    /// A model of three recorded poses rotating about two axes, and their robot poses.
    fn model(seed: u64, setup: Setup, estimated: bool) -> (PoseModel, Vec<Isometry3<f64>>) {
        let mut rng = Rng::new(seed);
        let (x, y) = (rng.isometry(0.1), rng.isometry(0.5));
        let mut m = PoseModel {
            setup,
            x,
            y,
            covariance: Matrix12::identity(),
            noise: noise(estimated),
            noise_dof: f64::INFINITY,
        };
        let start = rng.isometry(0.5);
        let recorded: Vec<_> = [Vector3::zeros(), Vector3::new(0.4, 0.0, 0.0), Vector3::new(0.0, 0.4, 0.0)]
            .iter()
            .map(|w| Isometry3::from_parts(start.translation, start.rotation * so3_exp(w)))
            .collect();
        let h: Matrix12 = recorded.iter().map(|b| m.candidate_information(b).unwrap()).sum();
        m.covariance = spd_inverse(&h).unwrap();
        (m, recorded)
    }

    fn sandwich_log_det(m: &PoseModel, planning: &NoiseModel, poses: &[Isometry3<f64>]) -> f64 {
        let (a, b) = poses
            .iter()
            .map(|p| sandwich_terms(m, planning, p).unwrap())
            .fold((Matrix12::zeros(), Matrix12::zeros()), |(a, b), (ai, bi)| (a + ai, b + bi));
        log_det(&covariance_x(&a, &b).unwrap()).unwrap()
    }

    #[test]
    fn the_greedy_choice_is_the_brute_force_best_single_pose() {
        for setup in [Setup::EyeInHand, Setup::EyeToHand] {
            for estimated in [false, true] {
                let (m, rec) = model(4, setup, estimated);
                let cands = candidate_poses(&m.x, 0.5, 0.1, 60, 9, None).unwrap();
                let s = suggest(&m, &rec, &cands, 3, None, PlanningNoise::Typical).unwrap();
                let planning = planning_noise(&m, &rec, PlanningNoise::Typical);
                let with = |j: usize| {
                    let mut poses = rec.clone();
                    poses.push(cands[j]);
                    sandwich_log_det(&m, &planning, &poses)
                };
                let best = (0..cands.len()).min_by(|&a, &b| with(a).total_cmp(&with(b))).unwrap();
                assert_eq!(s.indices[0], best);
                assert!((s.gains[0] - (sandwich_log_det(&m, &planning, &rec) - with(best))).abs() < 1e-9);
                assert!(s.gains.iter().all(|g| *g > 0.0), "{:?}", s.gains);
            }
        }
    }

    #[test]
    fn with_the_noise_stated_the_prediction_is_the_information_form() {
        // W = S^-1: the sandwich A^-1 (A) A^-1 is the inverse information, the model's covariance.
        let (m, rec) = model(6, Setup::EyeInHand, false);
        assert_eq!(planning_noise(&m, &rec, PlanningNoise::Typical), m.noise);
        let cands = candidate_poses(&m.x, 0.5, 0.1, 40, 2, None).unwrap();
        let s = suggest(&m, &rec, &cands, 2, None, PlanningNoise::Typical).unwrap();
        assert!((s.planned_covariance_x - m.covariance_x()).norm() < 1e-9 * m.covariance_x().norm());
        let h = spd_inverse(&m.covariance).unwrap()
            + m.candidate_information(&cands[s.indices[0]]).unwrap()
            + m.candidate_information(&cands[s.indices[1]]).unwrap();
        let p = spd_inverse(&h).unwrap().fixed_view::<6, 6>(0, 0).into_owned();
        assert!((s.predicted_covariance_x[1] - p).norm() < 1e-9 * p.norm());
    }

    #[test]
    fn an_estimated_isotropic_noise_plans_with_the_typical_shape_at_the_measured_level() {
        let (m, rec) = model(7, Setup::EyeToHand, true);
        let p = planning_noise(&m, &rec, PlanningNoise::Typical);
        let t = typical_noise();
        // The typical shape (depth five times lateral) ...
        let ratio = p.camera_axes[5] / p.camera_axes[3];
        assert!((ratio - t.camera_axes[5] / t.camera_axes[3]).abs() < 1e-12);
        // ... scaled so that the weighted misfit is 6 per pose, as under the model.
        let mean: f64 = rec
            .iter()
            .map(|b| {
                let c = m.predicted_camera(b);
                let mm = chain_robot(b, m.setup);
                let w = pose_term(&mm, &c, &m.x, &m.y, m.setup, &m.noise).covariance.try_inverse().unwrap();
                (w * pose_term(&mm, &c, &m.x, &m.y, m.setup, &p).covariance).trace()
            })
            .sum::<f64>()
            / rec.len() as f64;
        assert!((mean - 6.0).abs() < 1e-9, "{mean}");
        // Asked for, or per-axis estimated (the detailed model), the noise is the calibration's.
        assert_eq!(planning_noise(&m, &rec, PlanningNoise::Calibration), m.noise);
        let mut detailed = m.clone();
        detailed.noise.camera_axes[5] = 3e-3;
        assert_eq!(planning_noise(&detailed, &rec, PlanningNoise::Typical), detailed.noise);
        // Without recorded poses there is nothing to plan from.
        let cands = candidate_poses(&m.x, 0.5, 0.1, 10, 2, None).unwrap();
        let e = suggest(&m, &[], &cands, 1, None, PlanningNoise::Typical).unwrap_err().to_string();
        assert!(e.contains("do not determine X and Y"), "{e}");
    }

    #[test]
    fn excluded_candidates_are_never_chosen_and_too_few_is_an_error() {
        let (m, rec) = model(5, Setup::EyeInHand, true);
        let cands = candidate_poses(&m.x, 0.5, 0.1, 10, 1, None).unwrap();
        let mut allowed = vec![false; 10];
        allowed[3] = true;
        allowed[7] = true;
        let s = suggest(&m, &rec, &cands, 2, Some(&allowed), PlanningNoise::Typical).unwrap();
        let mut got = s.indices.clone();
        got.sort();
        assert_eq!(got, vec![3, 7]);
        let e = suggest(&m, &rec, &cands, 3, Some(&allowed), PlanningNoise::Typical).unwrap_err().to_string();
        assert!(e.contains("2 of the 10 candidates are usable, fewer than k = 3"), "{e}");
    }

    #[test]
    fn candidates_stay_within_their_ranges() {
        let start = Rng::new(3).isometry(0.5);
        let cands = candidate_poses(&start, 25f64.to_radians(), 0.1, 500, 2, None).unwrap();
        for c in &cands {
            let d = start.inverse() * c;
            assert!(d.rotation.angle() <= 25f64.to_radians() + 1e-12);
            let shift = c.translation.vector - start.translation.vector;
            assert!(shift.amax() <= 0.1 + 1e-12);
        }
        // About a pivot without shifts, the pivot stays where it was.
        let p = Vector3::new(0.0, 0.02, 0.5);
        for c in candidate_poses(&start, 0.6, 0.0, 50, 3, Some(p)).unwrap() {
            assert!((c * nalgebra::Point3::from(p) - start * nalgebra::Point3::from(p)).norm() < 1e-12);
        }
        assert!(candidate_poses(&start, 4.0, 0.1, 5, 0, None).is_err());
        assert!(candidate_poses(&start, 0.4, f64::NAN, 5, 0, None).is_err());
        assert!(candidate_poses(&start, 0.4, 0.1, 5, 0, Some(Vector3::new(f64::NAN, 0.0, 0.0))).is_err());
    }
}
