//! Calibration from the pixels: the pose-based default gives the start, then the pixel
//! refinement ([`crate::refine::reprojection`]) finds X, Y (and the intrinsics) from the detected
//! board points, with the robot poses as measurements.

use crate::calibrate::{absolute_poses, calibrate_metric, CalibrateOptions, Calibration};
use crate::camera::Camera;
use crate::diagnostics::check_determined;
use crate::error::{Error, Location, Result};
use crate::geometry::rotation::so3_log;
use crate::motion::{motions_from_poses, robot_world_pairs, CameraScale, Setup};
use crate::refine::reprojection::{self, refine_pixels, PixelFit, PixelOptions, View};
use crate::refine::{mean_y, NoiseModel, Refinement};
use nalgebra::{DMatrix, Isometry3, Matrix4, Vector2, Vector3};

/// One image's detected board: target-frame points (metres) and their pixels.
pub type Observation = (Vec<Vector3<f64>>, Vec<Vector2<f64>>);

/// Hand-eye calibration from board images: `base_t_flange[i]` is the robot pose of image i,
/// `camera_t_target[i]` its PnP pose (the start) and `observations[i]` its detected points.
///
/// The pose-based calibration with `options` (the robust default normally) gives X and Y to start
/// from; the pixel refinement then uses every image, testing each robot pose against the chain
/// itself (so that a pose the pose-based RANSAC set aside on weak evidence can come back).
/// `Calibration::refinement` is the pixel refinement's (X, Y and their covariance), and
/// `Calibration::pixels` its details.
pub fn calibrate_pixels(
    base_t_flange: &[Matrix4<f64>],
    camera_t_target: &[Matrix4<f64>],
    observations: &[Observation],
    camera: &Camera,
    setup: Setup,
    options: &CalibrateOptions,
    pixel_options: &PixelOptions,
) -> Result<Calibration> {
    if observations.len() != base_t_flange.len() {
        return Err(Error::ShapeMismatch {
            location: Location::whole("observations"),
            expected: format!("one set of board points per robot pose ({})", base_t_flange.len()),
            got: format!("{} sets", observations.len()),
            remedy: "pass the detections of every image, in the order of the robot poses".into(),
        });
    }
    if options.scale == CameraScale::Estimate {
        // The board's known size makes every image's pose metric; the pixels fit a metric chain.
        return Err(Error::invalid(
            Location::whole("scale"),
            "scale=\"estimate\" is for camera poses known only up to scale; poses from a board of known size are \
             metric",
            "leave scale at \"metric\" and give the board's true square size",
        ));
    }
    let mut cal = calibrate_metric(base_t_flange, camera_t_target, setup, options)?;
    let (robot, camera_poses) = absolute_poses(base_t_flange, camera_t_target, options.rotation_tolerance)?;
    let pairs = robot_world_pairs(&robot, &camera_poses, setup);
    let y0 = match (&cal.refinement, cal.solution.y) {
        (Some(r), _) if r.y.is_some() => r.y.unwrap_or(Isometry3::identity()),
        (_, Some(y)) => y,
        _ => {
            let keep = |i: &usize| cal.robust.as_ref().is_none_or(|r| r.pose_inliers.get(*i).copied().unwrap_or(true));
            let kept: Vec<_> = (0..pairs.len()).filter(keep).map(|i| pairs[i]).collect();
            mean_y(&kept, &cal.x)
        }
    };
    let views: Vec<View> = robot
        .iter()
        .zip(observations)
        .zip(&camera_poses)
        .map(|((m, (board, pixels)), c)| View {
            robot: *m,
            board: board.clone(),
            pixels: pixels.clone(),
            camera_pose: Some(*c),
        })
        .collect();
    let fit = refine_pixels(&views, setup, camera, &cal.x, &y0, pixel_options)?;
    let pairs = if fit.intrinsics_refined {
        // The PnP poses came from the intrinsics given; with the refined ones the images say
        // otherwise, and the motions' residuals should read what they say now.
        let camera_poses = reprojection::camera_poses(&views, setup, &fit, pixel_options);
        cal.motions = motions_from_poses(&robot, &camera_poses, setup, options.pairs)?;
        robot_world_pairs(&robot, &camera_poses, setup)
    } else {
        pairs
    };
    let refined = as_refinement(&fit, &pairs, pixel_options);
    let frame = match setup {
        Setup::EyeInHand => "flange",
        Setup::EyeToHand => "base",
    };
    check_determined(&refined, &refined.x.rotation, frame, crate::diagnostics::POSE_YARDSTICK, &options.observability)?;
    cal.x = fit.x;
    cal.solution.x = fit.x;
    cal.solution.y = Some(fit.y);
    cal.poses = pairs;
    cal.refinement = Some(refined);
    cal.pixels = Some(fit);
    Ok(cal)
}

/// The pixel fit as a [`Refinement`] (X, Y and their 12 x 12 covariance), so that the refusals,
/// findings and error bars read it as they read the pose refinement. Per view: the residual is
/// the chain's camera pose against the image's PnP pose; the camera noise is what the pixel noise
/// implies for one image's pose (RMS over the views used).
fn as_refinement(fit: &PixelFit, pairs: &[(Isometry3<f64>, Isometry3<f64>)], options: &PixelOptions) -> Refinement {
    let indices: Vec<usize> = (0..fit.views.len()).filter(|&i| fit.views[i].used).collect();
    let residuals = pairs
        .iter()
        .map(|(m, c)| {
            let predicted = fit.x.inverse() * m.inverse() * fit.y;
            let d = c * predicted.inverse();
            (so3_log(&d.rotation).norm(), (c.translation.vector - predicted.translation.vector).norm())
        })
        .collect::<Vec<_>>();
    let mut axes = [0.0; 6];
    for &i in &indices {
        for (a, s) in axes.iter_mut().zip(fit.views[i].pose_sigma) {
            *a += s * s / indices.len() as f64;
        }
    }
    let axes = axes.map(f64::sqrt);
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / 3.0).sqrt();
    let length = pairs.iter().map(|(_, c)| c.translation.vector.norm()).sum::<f64>() / pairs.len().max(1) as f64;
    Refinement {
        x: fit.x,
        y: Some(fit.y),
        covariance: DMatrix::from_fn(12, 12, |i, j| fit.covariance[(i, j)]),
        noise: NoiseModel {
            camera_rotation: rms(&axes[..3]),
            camera_translation: rms(&axes[3..]),
            camera_axes: axes,
            robot_rotation: fit.robot_sigma.0,
            robot_translation: fit.robot_sigma.1,
            estimated: options.pixel_noise.is_none() || options.robot_noise.is_none(),
            chi2_per_dof: fit.chi2_per_dof,
        },
        loss: options.loss,
        iterations: fit.iterations,
        converged: fit.converged,
        residuals: indices.iter().map(|&i| residuals[i]).collect(),
        weights: indices.iter().map(|_| 1.0).collect(),
        indices,
        length: if length.is_finite() && length > 0.0 { length } else { 1.0 },
        noise_dof: f64::INFINITY,
        small_sample_factor: 1.0,
        misfit: vec![1.0; 4],
        camera_errors: crate::refine::CameraErrors::Independent,
        serial: None,
    }
}
