//! Calibration with the camera's length scale unknown (`scale="estimate"`): camera poses from a
//! monocular camera or structure from motion, or from a target of unknown size, whose
//! translations are the metric ones times one unknown factor.
//!
//! The scale follows `andreff_scale`'s convention, `metric = scale x given` (Andreff, Horaud,
//! Espiau 2001). The whole default pipeline runs with it:
//!
//! 1. A first scale `s0`, robust where the data allow it: the median ratio of the translations
//!    along the screw axes, `d_A / d_B` (Chen 1991: `d = t . n` is the same for A and for
//!    `B = X^-1 A X`, so a camera scale shows as their ratio; bad poses move a median little),
//!    else the linear `andreff_scale` solve, which also says when the data carry no scale.
//! 2. The camera translations are multiplied by the current scale and the metric pipeline runs
//!    on them (selection, RANSAC, refinement, its refusals), so that RANSAC scores residuals in
//!    the robot's unit.
//! 3. Over the poses it kept, the pose refinement with the scale free ([`refine_scaled`], a 13th
//!    parameter) corrects the scale. When the correction exceeds [`SETTLED`], 2-3 run again with
//!    the corrected scale (at most [`MAX_PASSES`] times), so that the consensus and the noise
//!    model are those of the final scale.
//!
//! The answer is the last scale-free refinement: X, Y and the scale jointly, with the covariance
//! of all three (X's and Y's marginal block, which includes the scale's uncertainty; the scale's
//! own sigma in [`ScaleEstimate::sigma`]). The calibration's motions and poses hold the camera
//! translations multiplied by the scale, so that residuals and diagnostics are metric.
//!
//! Why this order rather than a scale-aware RANSAC: RANSAC's minimal solves and thresholds need
//! residuals in one unit, and a scale known to a few percent gives them; the scale's precision
//! then comes from the refinement over every kept pose, where it is a plain parameter.

use crate::calibrate::{absolute_poses, calibrate_metric, CalibrateOptions, Calibration};
use crate::diagnostics::{check_determined, check_observability};
use crate::error::{Error, Location, Result};
use crate::motion::{motions_for_pairs, robot_world_pairs, Motion, Setup};
use crate::refine::scale::{refine_scaled, scaled_view};
use crate::refine::{mean_y, under_camera_errors};
use crate::solvers::{solve, Method, SolveOptions};
use nalgebra::{Isometry3, Matrix4};

/// Largest one sigma of the scale's logarithm (about its relative sigma) for which the scale
/// counts as determined: 5%.
pub const MAX_LOG_SCALE_SIGMA: f64 = 0.05;

// Defined below the pipeline, whose options and result name them; re-exported where they are used.
pub use crate::calibration::ScaleEstimate;
pub use crate::motion::CameraScale;

/// Passes of (metric pipeline, scale-free refinement) at most.
pub const MAX_PASSES: usize = 3;
/// The scale has settled when a pass corrects it by less than this (relative; 1%): RANSAC's
/// thresholds and the noise model then barely depend on the rest.
pub const SETTLED: f64 = 0.01;
/// Up to this many poses the first scale uses every movement; beyond, the doctor's sparse pairs
/// (about 1.5 N movements), so that it stays linear.
const ALL_PAIRS_UP_TO: usize = 30;

/// Why the scale cannot be estimated: what the data lack, and what to do.
fn lost_scale(detail: &str) -> Error {
    Error::DegenerateMotion {
        reason: format!(
            "the camera's length scale is undetermined ({detail}): the robot motions carry no translation that the \
             camera's could be compared with, as with rotations about the flange origin only or pure rotations; \
             record motions that also translate the flange, or calibrate a metric camera with scale=\"metric\""
        ),
    }
}

/// [`crate::entry::calibrate`] with `options.scale == CameraScale::Estimate` (it dispatches here).
pub fn calibrate_scaled(
    base_t_flange: &[Matrix4<f64>],
    camera_t_target: &[Matrix4<f64>],
    setup: Setup,
    options: &CalibrateOptions,
) -> Result<Calibration> {
    if options.method == Method::AndreffScale || options.method.is_robot_world() {
        return Err(Error::invalid(
            Location::whole("scale"),
            format!("scale=\"estimate\" does not combine with method {}", options.method),
            "andreff_scale estimates the scale by itself (use it with the default scale=\"metric\"); shah and li need \
             metric camera poses. Use scale=\"estimate\" with the default method=\"robust\" or an A X = X B solver",
        ));
    }
    // A scale still off by a percent leaves the translation residuals of a pass smooth along the
    // path; the test for accumulating camera errors reads the rotations (refine::drift), and runs
    // again on the scale-free refinement ([`refine_scale`]).
    let metric = CalibrateOptions { scale: crate::CameraScale::Metric, check: false, ..options.clone() };
    let (robot, camera) = absolute_poses(base_t_flange, camera_t_target, options.rotation_tolerance)?;
    if robot.len() < 3 {
        // The metric pipeline's own refusal (too few poses, with its remedy).
        return calibrate_metric(base_t_flange, camera_t_target, setup, &metric);
    }
    let motions = first_motions(&robot, &camera, setup)?;
    check_observability(&motions, &options.observability)?;
    if options.check {
        // The conventions (inverted poses, the other setup) but not the units: they are unknown.
        crate::doctor::check_conventions_with(&robot, &camera, setup, false)?;
    }
    let mut scale = first_scale(&motions)?;
    let mut pass = 0;
    loop {
        pass += 1;
        let metric_camera: Vec<Isometry3<f64>> = camera.iter().map(|c| scaled_view(c, scale)).collect();
        let matrices: Vec<Matrix4<f64>> = metric_camera.iter().map(|c| c.to_homogeneous()).collect();
        let mut cal = calibrate_metric(base_t_flange, &matrices, setup, &metric)?;
        let settled = match &options.refine {
            Some(_) => refine_scale(&mut cal, &robot, &metric_camera, setup, options)?,
            None => fit_scale(&mut cal)?,
        };
        let correction = settled.value;
        scale *= correction;
        // The motions and poses as the final scale makes them (they were formed at the pass's).
        for m in &mut cal.motions {
            m.b = scaled_view(&m.b, correction);
        }
        if !cal.poses.is_empty() {
            let final_camera: Vec<Isometry3<f64>> = camera.iter().map(|c| scaled_view(c, scale)).collect();
            cal.poses = robot_world_pairs(&robot, &final_camera, setup);
        }
        cal.scale = Some(crate::ScaleEstimate { value: scale, sigma: settled.sigma.map(|s| s * scale) });
        if (correction.ln()).abs() < SETTLED || pass >= MAX_PASSES {
            return Ok(cal);
        }
    }
}

/// The movements the first scale comes from: every pair on small sets, else the sparse pairs of
/// the convention check.
fn first_motions(robot: &[Isometry3<f64>], camera: &[Isometry3<f64>], setup: Setup) -> Result<Vec<Motion>> {
    let n = robot.len();
    let pairs: Vec<(usize, usize)> = if n <= ALL_PAIRS_UP_TO {
        (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect()
    } else {
        crate::doctor::sparse_pairs(n)
    };
    motions_for_pairs(robot, camera, setup, &pairs)
}

/// The first scale (`metric = s x given`): `d_A / d_B` along the screw axes where enough motions
/// show it (robust to bad poses), else `andreff_scale`'s linear fit, whose refusal names what the
/// data lack.
fn first_scale(motions: &[Motion]) -> Result<f64> {
    let along = crate::doctor::along_axis_ratio(motions).filter(|&(_, m, _)| m >= crate::doctor::MIN_AXIS_MOTIONS);
    if let Some((ratio, _, _)) = along {
        if ratio.is_finite() && ratio > 0.0 {
            return Ok(1.0 / ratio);
        }
    }
    let quiet = SolveOptions { keep_trace: false, ..SolveOptions::default() };
    let solution = solve(Method::AndreffScale, motions, &quiet).map_err(|e| match e {
        Error::DegenerateMotion { reason } => lost_scale(&reason),
        e => e,
    })?;
    match solution.scale {
        Some(s) if s.is_finite() && s > 0.0 => Ok(s),
        _ => Err(lost_scale("the linear fit found no positive scale")),
    }
}

/// A pass's correction of the scale (`value`, relative to the camera poses the pass used) and the
/// relative sigma of the scale.
struct Correction {
    value: f64,
    sigma: Option<f64>,
}

/// The scale-free refinement over the poses the metric pass kept: replaces the pass's refinement,
/// X and Y with it, checks that X and the scale are determined, and returns the correction.
fn refine_scale(
    cal: &mut Calibration,
    robot: &[Isometry3<f64>],
    camera: &[Isometry3<f64>],
    setup: Setup,
    options: &CalibrateOptions,
) -> Result<Correction> {
    let (Some(refine_options), Some(metric)) = (&options.refine, &cal.refinement) else {
        return Err(Error::internal("the scale refinement ran without the metric refinement"));
    };
    let all = robot_world_pairs(robot, camera, setup);
    let kept = metric.indices.clone();
    let pairs: Vec<_> = kept.iter().filter_map(|&i| all.get(i).copied()).collect();
    let y0 = metric.y.unwrap_or_else(|| mean_y(&pairs, &cal.x));
    let lost = |e| match e {
        Error::DegenerateMotion { reason } => lost_scale(&reason),
        e => e,
    };
    let (mut refined, log_scale) = refine_scaled(&pairs, setup, &metric.x, &y0, refine_options).map_err(lost)?;
    let kept_before = kept.clone();
    refined.indices = kept;
    // Camera poses from odometry (monocular SLAM): X and the scale from the steps (refine::drift).
    let (refined, log_scale) = under_camera_errors(refined, &all, Some(log_scale), refine_options).map_err(lost)?;
    crate::calibrate::judged_again(cal, &kept_before, &refined.indices);
    let log_scale = log_scale.ok_or_else(|| Error::internal("the scale-free refinement lost its scale"))?;
    let limit = MAX_LOG_SCALE_SIGMA;
    if log_scale.sigma > limit {
        return Err(lost_scale(&format!(
            "one sigma of its logarithm is {:.3}, limit {limit}: the scale is uncertain by {:.1}%",
            log_scale.sigma,
            100.0 * log_scale.sigma
        )));
    }
    let frame = match setup {
        Setup::EyeInHand => "flange",
        Setup::EyeToHand => "base",
    };
    let yardstick = crate::diagnostics::POSE_YARDSTICK;
    // With the scale free X's translation is looser (they trade off): the metric pass's verdict
    // is checked again on the scale-free covariance.
    check_determined(&refined, &refined.x.rotation, frame, yardstick, &options.observability)?;
    cal.x = refined.x;
    cal.solution.x = refined.x;
    cal.solution.y = refined.y;
    cal.refinement = Some(refined);
    Ok(Correction { value: log_scale.value.exp(), sigma: Some(log_scale.sigma) })
}

/// Without a refinement: the scale and X's translation refitted by least squares with X's
/// rotation fixed (`s R t_B + (I - R_A) t = t_A`, as `andreff_scale`'s last step) over the
/// movements the pass used (between kept poses).
fn fit_scale(cal: &mut Calibration) -> Result<Correction> {
    let keep = |m: &Motion| {
        cal.robust.as_ref().is_none_or(|r| {
            let good = |p: usize| r.pose_inliers.get(p).copied().unwrap_or(true);
            good(m.from) && good(m.to)
        })
    };
    let used: Vec<Motion> = cal.motions.iter().filter(|m| keep(m)).copied().collect();
    let (s, t, _) = crate::solvers::andreff::scaled_fit(&used, &cal.x.rotation)
        .ok_or_else(|| lost_scale("the translation rows are singular in the scale"))?;
    if !(s.is_finite() && s > 0.0) {
        return Err(lost_scale("the least-squares scale is not positive"));
    }
    cal.x = Isometry3::from_parts(t.into(), cal.x.rotation);
    cal.solution.x = cal.x;
    Ok(Correction { value: s, sigma: None })
}
