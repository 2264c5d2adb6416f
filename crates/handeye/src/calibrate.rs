//! The calibration pipeline: check the inputs, form motions, check that they can determine X,
//! solve, and measure the residuals.

pub use crate::calibration::Calibration;
use crate::diagnostics::{
    check_determined, check_determined_verified, check_observability, Alternative, Observability, ObservabilityOptions,
};
use crate::doctor::ConventionCheck;
use crate::error::{Error, Location, Result};
pub use crate::motion::CameraScale;
use crate::motion::DEFAULT_ROTATION_TOLERANCE;
use crate::motion::{
    motions_for_pairs, motions_from_pairs, motions_from_poses, poses_from_matrices, robot_world_pairs, Motion,
    PairSelection, Setup,
};
use crate::profile::stage;
use crate::refine::{
    mean_y, refine, refine_motions, refine_steps, under_camera_errors, CameraErrors, RefineOptions, Refinement,
};
use crate::robust::sample::{partners_for, sample_pairs};
use crate::robust::{calibrate_robust, RobustOptions};
use crate::solvers::{solve, solve_robot_world, Method, Solution, SolveOptions};
use nalgebra::{Isometry3, Matrix4};

/// Everything [`calibrate`] and [`solve_axxb`] can be told.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateOptions {
    /// The solver.
    pub method: Method,
    /// Which relative motions to form from absolute poses.
    pub pairs: PairSelection,
    /// Rotation blocks within this of orthonormal (`||R^T R - I||_F`) are projected onto SO(3).
    pub rotation_tolerance: f64,
    /// Degeneracy thresholds.
    pub observability: ObservabilityOptions,
    /// Solver options (warm start, iteration cap, tolerance).
    pub solve: SolveOptions,
    /// Run the robust pipeline of seed 001 (pre-selection, pair selection, RANSAC) with
    /// `method` as its inner solver; `None` solves on every motion.
    pub robust: Option<RobustOptions>,
    /// Refine X (and Y) over the absolute poses by maximum likelihood, with covariance
    /// ([`crate::refine`]); only for [`calibrate`] (absolute poses). `None`: no refinement.
    pub refine: Option<RefineOptions>,
    /// Check conventions, units and the target size before solving
    /// ([`crate::doctor::check_conventions`]), whatever the method; `false` for callers who know
    /// their data fit the stated convention.
    pub check: bool,
    /// Whether the camera translations are metric ([`CameraScale::Metric`], the default) or known
    /// up to a factor that is estimated with X ([`CameraScale::Estimate`], [`crate::scaled`]).
    pub scale: CameraScale,
}

/// The defaults of the Python API too: the robust pipeline with Daniilidis inside, the
/// maximum-likelihood refinement, and the convention and unit checks.
impl Default for CalibrateOptions {
    fn default() -> Self {
        Self {
            robust: Some(RobustOptions::default()),
            refine: Some(RefineOptions::default()),
            ..Self::plain(Method::Daniilidis)
        }
    }
}

impl CalibrateOptions {
    /// `method` alone on every motion: no robust pipeline, no refinement (the checks still run).
    pub fn plain(method: Method) -> Self {
        Self {
            method,
            pairs: PairSelection::All,
            rotation_tolerance: DEFAULT_ROTATION_TOLERANCE,
            observability: ObservabilityOptions::default(),
            solve: SolveOptions::default(),
            robust: None,
            refine: None,
            check: true,
            scale: CameraScale::Metric,
        }
    }
}

fn finite(t: &Isometry3<f64>) -> bool {
    t.to_homogeneous().iter().all(|v| v.is_finite())
}

/// A non-finite X or Y from a solver is a bug (the inputs are finite and checked), named as such.
fn check_finite(solution: &Solution, method: Method) -> Result<()> {
    if !finite(&solution.x) {
        return Err(Error::internal(format!("{method} produced a non-finite X")));
    }
    if !solution.y.as_ref().is_none_or(finite) {
        return Err(Error::internal(format!("{method} produced a non-finite Y")));
    }
    Ok(())
}

/// Solves on `motions` whose observability the caller has checked.
fn run(
    motions: Vec<Motion>,
    observability: Observability,
    poses: Vec<(Isometry3<f64>, Isometry3<f64>)>,
    setup: Option<Setup>,
    options: &CalibrateOptions,
) -> Result<Calibration> {
    if let Some(robust) = &options.robust {
        // Its own stages are "selection" and "ransac"; the rest of it is the final solve.
        let (solution, report) =
            stage("robust pipeline", || calibrate_robust(&motions, options.method, &options.solve, robust))?;
        check_finite(&solution, options.method)?;
        return Ok(Calibration {
            x: solution.x,
            setup,
            method: options.method,
            solution,
            motions,
            poses: Vec::new(),
            observability,
            robust: Some(report),
            refinement: None,
            pixels: None,
            scale: None,
        });
    }
    let solution = if options.method.is_robot_world() {
        if poses.is_empty() {
            return Err(Error::invalid(
                Location::whole("method"),
                format!("{} solves A X = Y B and needs absolute poses, not relative motions", options.method),
                "call calibrate with robot and camera poses",
            ));
        }
        solve_robot_world(options.method, &poses)?
    } else {
        stage("solve", || solve(options.method, &motions, &options.solve))?
    };
    check_finite(&solution, options.method)?;
    let poses = if options.method.is_robot_world() { poses } else { Vec::new() };
    Ok(Calibration {
        x: solution.x,
        setup,
        method: options.method,
        solution,
        motions,
        poses,
        observability,
        robust: None,
        refinement: None,
        pixels: None,
        scale: None,
    })
}

fn check_warm_start(options: &CalibrateOptions) -> Result<()> {
    if let Some(q) = options.solve.initial_rotation {
        if !q.coords.iter().all(|v| v.is_finite()) {
            return Err(Error::invalid(
                Location::whole("x0"),
                "contains NaN or infinity",
                "pass a finite 4x4 rigid transform",
            ));
        }
    }
    Ok(())
}

/// A list of rigid poses.
pub type PoseList = Vec<Isometry3<f64>>;

/// Robot and camera poses as rigid transforms, checked: one camera pose per robot pose, each a
/// rigid transform (rotation blocks within `rotation_tolerance` of orthonormal are projected).
pub fn absolute_poses(
    base_t_flange: &[Matrix4<f64>],
    camera_t_target: &[Matrix4<f64>],
    rotation_tolerance: f64,
) -> Result<(Vec<Isometry3<f64>>, PoseList)> {
    if base_t_flange.len() != camera_t_target.len() {
        return Err(Error::ShapeMismatch {
            location: Location::whole("camera_poses"),
            expected: format!("as many poses as robot_poses ({})", base_t_flange.len()),
            got: format!("{} poses", camera_t_target.len()),
            remedy: "give one camera pose per robot pose, in the same order".into(),
        });
    }
    Ok((
        poses_from_matrices(base_t_flange, "robot_poses", rotation_tolerance)?,
        poses_from_matrices(camera_t_target, "camera_poses", rotation_tolerance)?,
    ))
}

/// Calibrates from absolute poses with metric camera poses: `base_T_flange[i]` and
/// `camera_T_target[i]`, 4x4 row-major homogeneous matrices in metres (`options.scale` is not
/// read; [`crate::entry::calibrate`] sends `CameraScale::Estimate` to [`crate::scaled`]).
pub fn calibrate_metric(
    base_t_flange: &[Matrix4<f64>],
    camera_t_target: &[Matrix4<f64>],
    setup: Setup,
    options: &CalibrateOptions,
) -> Result<Calibration> {
    let first = calibrate_metric_once(base_t_flange, camera_t_target, setup, options);
    // A drifting path (camera poses from odometry) trips the robust stage's rival-group refusal:
    // a late stretch of the path agrees on its own X. Where the poses show accumulating errors at
    // first sight, the calibration runs again without that refusal, and its answer stands only
    // if the refinement confirms the accumulating errors and answers (refine::drift); else the
    // refusal does.
    let Err(Error::DegenerateMotion { reason }) = &first else { return first };
    let (Some(robust), Some(refine_options)) = (&options.robust, &options.refine) else { return first };
    if !reason.starts_with(crate::robust::RIVAL_REFUSAL) || refine_options.camera_errors == CameraErrors::Independent {
        return first;
    }
    let poses = absolute_poses(base_t_flange, camera_t_target, options.rotation_tolerance)?;
    if !crate::refine::drift::accumulating_at_first_sight(&robot_world_pairs(&poses.0, &poses.1, setup)) {
        return first;
    }
    let relaxed =
        CalibrateOptions { robust: Some(RobustOptions { rival_check: false, ..robust.clone() }), ..options.clone() };
    match calibrate_metric_once(base_t_flange, camera_t_target, setup, &relaxed) {
        Ok(cal) if cal.refinement.as_ref().is_some_and(|r| r.camera_errors == CameraErrors::Accumulating) => Ok(cal),
        _ => first,
    }
}

/// One pass of [`calibrate_metric`].
fn calibrate_metric_once(
    base_t_flange: &[Matrix4<f64>],
    camera_t_target: &[Matrix4<f64>],
    setup: Setup,
    options: &CalibrateOptions,
) -> Result<Calibration> {
    check_warm_start(options)?;
    let (robot, camera) =
        stage("checks", || absolute_poses(base_t_flange, camera_t_target, options.rotation_tolerance))?;
    if robot.len() < 3 {
        return Err(Error::InsufficientData {
            need: 3,
            got: robot.len(),
            what: "pose pairs".into(),
            remedy: "record at least three robot/camera pose pairs (two relative motions)".into(),
        });
    }
    // The robust pipeline forms a sample of the movements of a long recording (linear in the
    // frames); the plain solvers take the pairs as asked.
    let sample = match (&options.robust, options.pairs) {
        (Some(r), PairSelection::All) => partners_for(robot.len(), r.max_motions).map(|k| (k, r.ransac_options.seed)),
        _ => None,
    };
    let motions = stage("motions", || match sample {
        Some((k, seed)) => motions_for_pairs(&robot, &camera, setup, &sample_pairs(robot.len(), k, seed)),
        None => motions_from_poses(&robot, &camera, setup, options.pairs),
    })?;
    // Degeneracy first: it is the more basic finding, and would mislead the unit check.
    let observability = stage("observability", || check_observability(&motions, &options.observability))?;
    // Every method: a named solver given inverted poses, the wrong setup or millimetres answers
    // as confidently as with right ones (issue 14).
    let units = options.method != Method::AndreffScale; // it estimates the camera's scale
    let convention = match options.check {
        true => {
            // With every pair formed, the check reads its motions from them.
            let every_pair = (sample.is_none() && options.pairs == PairSelection::All).then_some(&motions[..]);
            stage("checks", || ConventionCheck::before_solving_with(&robot, &camera, setup, units, every_pair))?
        }
        false => None,
    };
    // The robust pipeline is checked before it runs (wrong conventions would show as its refusals);
    // a plain solve after, its X standing in for the check's own fit when that fits.
    let plain = options.robust.is_none();
    if let (Some(check), false) = (&convention, plain) {
        stage("checks", || check.readings(&robot, &camera, None))?;
    }
    let poses =
        if options.method.is_robot_world() && plain { robot_world_pairs(&robot, &camera, setup) } else { Vec::new() };
    let solved = run(motions, observability, poses, Some(setup), options);
    if let (Some(check), true) = (&convention, plain) {
        let x = solved.as_ref().ok().map(|cal| cal.x);
        stage("checks", || check.readings(&robot, &camera, x.as_ref()))?;
    }
    let mut cal = solved?;
    if let Some(report) = cal.robust.as_mut() {
        report.partners = sample.map(|(k, _)| k);
    }
    if let Some(refine_options) = &options.refine {
        refuse_unscaled(&cal)?;
        // From the closed-form start, over the poses the robust pipeline kept (all otherwise).
        let keep = |i: usize| cal.robust.as_ref().is_none_or(|r| r.pose_inliers.get(i).copied().unwrap_or(true));
        let kept: Vec<usize> = (0..robot.len()).filter(|&i| keep(i)).collect();
        let all = robot_world_pairs(&robot, &camera, setup);
        let pairs: Vec<_> = kept.iter().map(|&i| all[i]).collect();
        let y0 = cal.solution.y.unwrap_or_else(|| mean_y(&pairs, &cal.x));
        let mut refined = stage("refinement", || refine(&pairs, setup, &cal.x, &y0, refine_options))?;
        refined.indices = kept.clone();
        // On a small set, a pose the robust pipeline set aside comes back when the refinement on
        // the rest predicts it within its noise model: RANSAC's thresholds come from the motions'
        // spread, poorly known on few poses, and there each pose carries much of the information
        // (REAL_DATA.md). On larger sets RANSAC's verdict stands.
        let back = stage("diagnostics", || {
            if all.len() <= SMALL_SET {
                agreeing(&refined, &all, setup, &kept)
            } else {
                Vec::new()
            }
        });
        if !back.is_empty() {
            let mut kept = kept;
            kept.extend(&back);
            kept.sort_unstable();
            let pairs: Vec<_> = kept.iter().map(|&i| all[i]).collect();
            let y = refined.y.unwrap_or(y0);
            refined = stage("refinement", || refine(&pairs, setup, &refined.x, &y, refine_options))?;
            refined.indices = kept;
            if let Some(report) = cal.robust.as_mut() {
                for &i in &back {
                    report.pose_inliers[i] = true;
                }
                let list: Vec<String> = back.iter().map(|i| i.to_string()).collect();
                let text = format!(
                    "the refinement on the other poses predicts poses {} within its noise model (chi-square 6 at \
                     99.9%): RANSAC had set them aside, they were used",
                    list.join(", ")
                );
                report.note = Some(report.note.take().map_or(text.clone(), |n| format!("{n}; {text}")));
            }
        }
        // Camera poses from odometry: X from the steps between successive poses (refine::drift).
        let before = refined.indices.clone();
        let (refined, _) = stage("refinement", || under_camera_errors(refined, &all, None, refine_options))?;
        judged_again(&mut cal, &before, &refined.indices);
        let kept = refined.indices.clone();
        let frame = match setup {
            Setup::EyeInHand => "flange",
            Setup::EyeToHand => "base",
        };
        let yardstick = crate::diagnostics::POSE_YARDSTICK;
        // A refusal must hold on the plain solve of the kept poses too (issue 16), under the same
        // camera error model.
        let steps = refined.camera_errors == CameraErrors::Accumulating;
        let alternatives = refusal_checks(&cal, &all, &kept, setup, options, refine_options, steps);
        let (refined, note) = stage("diagnostics", || {
            check_determined_verified(refined, alternatives, read_uncertainty, frame, yardstick, &options.observability)
        })?;
        if let (Some(note), Some(report)) = (note, cal.robust.as_mut()) {
            report.note = Some(report.note.take().map_or(note.clone(), |n| format!("{n}; {note}")));
        }
        cal.x = refined.x;
        cal.solution.x = refined.x;
        // The refinement estimates Y with X: the target's pose (base_T_target eye-in-hand,
        // flange_T_target eye-to-hand) is part of the answer, and the pose residuals follow.
        cal.solution.y = refined.y;
        cal.poses = all;
        cal.refinement = Some(refined);
    }
    Ok(cal)
}

/// What [`check_determined`] reads of a refinement: its least certain rotation and translation.
impl From<&Refinement> for crate::diagnostics::Uncertainty {
    fn from(r: &Refinement) -> Self {
        Self { rotation: r.worst_rotation(), translation: r.worst_translation(), length: r.length }
    }
}

/// A refinement's uncertainty and X's rotation, as [`check_determined_verified`] reads them.
fn read_uncertainty(r: &Refinement) -> (crate::diagnostics::Uncertainty, nalgebra::UnitQuaternion<f64>) {
    (r.into(), r.x.rotation)
}

/// What a refusal of the refinement on the poses `kept` is checked against
/// ([`check_determined_verified`]): the plain solve on the movements between them, refined; and,
/// when the robust pipeline set poses aside, the plain solve on every movement refined over every
/// pose (the consensus itself may be what is wrong).
fn refusal_checks<'a>(
    cal: &'a Calibration,
    all: &'a [(Isometry3<f64>, Isometry3<f64>)],
    kept: &'a [usize],
    setup: Setup,
    options: &'a CalibrateOptions,
    refine_options: &'a RefineOptions,
    steps: bool,
) -> Vec<Alternative<'a, Refinement>> {
    let plain = move |poses: Vec<usize>| -> Result<Refinement> {
        let inside = |p: usize| poses.binary_search(&p).is_ok();
        let motions: Vec<Motion> = cal.motions.iter().filter(|m| inside(m.from) && inside(m.to)).copied().collect();
        let x0 = solve(options.method, &motions, &options.solve)?.x;
        let pairs: Vec<_> = poses.iter().map(|&i| all[i]).collect();
        let mut refined = match steps {
            true => refine_steps(&pairs, &x0, false, refine_options)?.0,
            false => refine(&pairs, setup, &x0, &mean_y(&pairs, &x0), refine_options)?,
        };
        refined.indices = poses;
        Ok(refined)
    };
    let mut checks: Vec<Alternative<'a, Refinement>> = Vec::new();
    let mut sorted = kept.to_vec();
    sorted.sort_unstable();
    checks.push(("the plain solve on the poses kept, refined", Box::new(move || plain(sorted))));
    if kept.len() < all.len() {
        checks.push(("the plain solve on every pose, refined", Box::new(move || plain((0..all.len()).collect()))));
    }
    checks
}

/// Where the refinement judged the poses itself (camera errors that accumulate, refine::drift),
/// the robust report's pose verdict follows it, and its note says what changed.
pub(crate) fn judged_again(cal: &mut Calibration, before: &[usize], after: &[usize]) {
    if before == after {
        return;
    }
    let Some(report) = cal.robust.as_mut() else { return };
    for (i, inlier) in report.pose_inliers.iter_mut().enumerate() {
        *inlier = after.binary_search(&i).is_ok();
    }
    let back = after.iter().filter(|i| !before.contains(i)).count();
    let out = before.iter().filter(|i| !after.contains(i)).count();
    let text = format!(
        "the camera errors accumulate along the path (odometry): the poses were judged by their steps, {back} set \
         aside by RANSAC came back, {out} more were set aside"
    );
    report.note = Some(report.note.take().map_or(text.clone(), |n| format!("{n}; {text}")));
}

/// Up to this many poses a set counts as small: poses RANSAC set aside are tested again against
/// the refinement's noise model.
pub const SMALL_SET: usize = 15;

/// The poses not in `kept` that the refinement predicts within its noise model: the squared
/// Mahalanobis distance of their residual, against the pose noise and X's and Y's uncertainty, at
/// most the chi-square (6 dof) quantile of 99.9%.
fn agreeing(
    refined: &Refinement,
    all: &[(Isometry3<f64>, Isometry3<f64>)],
    setup: Setup,
    kept: &[usize],
) -> Vec<usize> {
    let limit = crate::refine::reprojection::chi2_6_quantile(0.999);
    let Ok(model) = crate::information::PoseModel::from_refinement(setup, refined) else { return Vec::new() };
    (0..all.len())
        .filter(|i| !kept.contains(i))
        .filter(|&i| {
            let (m, c) = &all[i];
            let (r, cov) = model.prediction(m, c);
            cov.cholesky().is_some_and(|ch| r.dot(&ch.solve(&r)) <= limit)
        })
        .collect()
}

/// Solves `A X = X B` from relative motions given directly (4x4 row-major, metres).
pub fn solve_axxb(a: &[Matrix4<f64>], b: &[Matrix4<f64>], options: &CalibrateOptions) -> Result<Calibration> {
    check_warm_start(options)?;
    if options.scale == CameraScale::Estimate {
        return Err(Error::invalid(
            Location::whole("scale"),
            "scale=\"estimate\" needs the absolute poses (the refinement estimates the scale over them)",
            "call calibrate with robot and camera poses, or method=\"andreff_scale\" on the motions",
        ));
    }
    if a.len() != b.len() {
        return Err(Error::ShapeMismatch {
            location: Location::whole("B"),
            expected: format!("as many motions as A ({})", a.len()),
            got: format!("{} motions", b.len()),
            remedy: "give one camera motion B[k] per robot motion A[k]".into(),
        });
    }
    let a = poses_from_matrices(a, "A", options.rotation_tolerance)?;
    let b = poses_from_matrices(b, "B", options.rotation_tolerance)?;
    let motions = motions_from_pairs(&a, &b)?;
    let observability = check_observability(&motions, &options.observability)?;
    let mut cal = run(motions, observability, Vec::new(), None, options)?;
    if let Some(refine_options) = &options.refine {
        refuse_unscaled(&cal)?;
        // Over the motions the robust pipeline kept (all otherwise): given directly, they are
        // independent, so the covariance holds.
        let keep = |i: usize| cal.robust.as_ref().is_none_or(|r| r.motion_inliers.get(i).copied().unwrap_or(true));
        let indices: Vec<usize> = (0..cal.motions.len()).filter(|&i| keep(i)).collect();
        let kept: Vec<Motion> = indices.iter().map(|&i| cal.motions[i]).collect();
        let mut refined = refine_motions(&kept, &cal.x, refine_options)?;
        refined.indices = indices;
        check_determined(
            &refined,
            &refined.x.rotation,
            "A's",
            crate::diagnostics::MOTION_YARDSTICK,
            &options.observability,
        )?;
        cal.x = refined.x;
        cal.solution.x = refined.x;
        cal.refinement = Some(refined);
    }
    Ok(cal)
}

/// The refinements need metric camera translations; andreff_scale's are in unknown units.
fn refuse_unscaled(cal: &Calibration) -> Result<()> {
    if cal.solution.scale.is_some() {
        return Err(Error::invalid(
            Location::whole("refine"),
            "andreff_scale leaves the camera translations in unknown units, which the refinement cannot use",
            "for camera poses known up to scale use scale=\"estimate\" with the default method (it refines X with \
             the scale), or refine=False with andreff_scale",
        ));
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn a_non_finite_answer_is_an_internal_error_naming_x_or_y() {
        let good = Isometry3::identity();
        let bad = Isometry3::from_parts(Translation3::new(f64::NAN, 0.0, 0.0), UnitQuaternion::identity());
        assert_eq!(check_finite(&Solution::closed_form(good), Method::Shah), Ok(()));
        let x = check_finite(&Solution::closed_form(bad), Method::Shah).unwrap_err();
        assert!(matches!(&x, Error::Internal { what } if what.ends_with("non-finite X")), "{x}");
        let y = check_finite(&Solution { y: Some(bad), ..Solution::closed_form(good) }, Method::Shah).unwrap_err();
        assert!(matches!(&y, Error::Internal { what } if what.ends_with("non-finite Y")), "{y}");
        assert!(y.to_string().contains("bug in handeye") && y.to_string().contains("report"));
    }
}
