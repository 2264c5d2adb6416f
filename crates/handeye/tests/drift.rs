//! Camera poses whose errors accumulate along the path (visual odometry, SLAM;
//! crates/handeye/src/refine/drift.rs): the default finds them from the pose residuals and takes
//! X from the steps between successive poses; independent errors keep the pose refinement; the
//! error bars hold on both; a bad robot pose is still set aside; the scale is estimated with them.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{camera_matrices, frobenius, robot_matrices, x_error};
use handeye::refine::{CameraErrors, RefineOptions};
use handeye::sim::{continuous_sequence, perturb, Rig, Rng, SequenceOptions};
use handeye::{calibrate, CalibrateOptions, Calibration, CameraScale, Setup};
use nalgebra::{Isometry3, Matrix6};

/// Robot pose noise of the recordings (rad, m).
const ROBOT: (f64, f64) = (2e-4, 2e-4);

/// A smooth recording of `frames` keyframes (about 6 deg and 3 cm apart) with robot noise
/// `robot`, camera poses integrated from their steps with an error of `step` (rotation rad,
/// translation m) each, as visual odometry does (`SequenceOptions::camera_drift`), and
/// independent camera noise `white`.
fn odometry(seed: u64, frames: usize, step: (f64, f64), white: (f64, f64), robot: (f64, f64)) -> Rig {
    let options = SequenceOptions {
        frames,
        step_rotation: 6f64.to_radians(),
        step_translation: 0.03,
        smoothness: 0.7,
        camera_noise: white,
        robot_noise: robot,
        camera_drift: step,
        ..SequenceOptions::default()
    };
    continuous_sequence(seed, Setup::EyeInHand, &options).rig
}

fn default_with(camera_errors: CameraErrors) -> CalibrateOptions {
    CalibrateOptions { refine: Some(RefineOptions { camera_errors, ..RefineOptions::default() }), ..Default::default() }
}

/// `e^T C^-1 e` of X's true error against its reported covariance.
fn mahalanobis(cal: &Calibration, truth: &Isometry3<f64>) -> f64 {
    let e = x_error(truth, &cal.x);
    let c: Matrix6<f64> = cal.refinement.as_ref().unwrap().covariance_x();
    e.dot(&c.cholesky().expect("a covariance").solve(&e))
}

fn camera_errors(cal: &Calibration) -> CameraErrors {
    cal.refinement.as_ref().unwrap().camera_errors
}

#[test]
fn noise_free_steps_give_x_exactly() {
    let rig = odometry(3, 40, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0));
    let cal =
        calibrate(&robot_matrices(&rig), &camera_matrices(&rig), rig.setup, &default_with(CameraErrors::Accumulating))
            .unwrap();
    assert_eq!(camera_errors(&cal), CameraErrors::Accumulating);
    assert!(frobenius(&cal.x, &rig.x) < 1e-8, "X off by {}", frobenius(&cal.x, &rig.x));
}

/// 3-sigma region of 6 dof (chi-square at the probability of a Gaussian 3 sigma).
const CHI2_6_3SIGMA: f64 = 20.06;

#[test]
fn accumulating_errors_are_found_and_the_steps_beat_the_pose_model() {
    let seeds = 0..16u64;
    let (mut found, mut inside_steps, mut inside_poses, mut refused) = (0, 0, 0, 0);
    let (mut err_steps, mut err_poses) = (Vec::new(), Vec::new());
    for seed in seeds.clone() {
        let rig = odometry(100 + seed, 60, (1e-3, 1e-3), (0.0, 0.0), ROBOT);
        let (robot, camera) = (robot_matrices(&rig), camera_matrices(&rig));
        let auto = calibrate(&robot, &camera, rig.setup, &CalibrateOptions::default()).unwrap();
        found += usize::from(camera_errors(&auto) == CameraErrors::Accumulating);
        inside_steps += usize::from(mahalanobis(&auto, &rig.x) <= CHI2_6_3SIGMA);
        err_steps.push(x_error(&rig.x, &auto.x).fixed_rows::<3>(0).norm());
        // Taken as independent, a late stretch of the path may agree on its own X: a refusal.
        match calibrate(&robot, &camera, rig.setup, &default_with(CameraErrors::Independent)) {
            Ok(poses) => {
                inside_poses += usize::from(mahalanobis(&poses, &rig.x) <= CHI2_6_3SIGMA);
                err_poses.push(x_error(&rig.x, &poses.x).fixed_rows::<3>(0).norm());
            }
            Err(handeye::Error::DegenerateMotion { .. }) => refused += 1,
            Err(e) => panic!("seed {seed}: {e}"),
        }
    }
    let n = seeds.count();
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (steps, poses) = (median(&mut err_steps), median(&mut err_poses));
    println!(
        "found {found}/{n}; within 3 sigma: steps {inside_steps}, poses {inside_poses} ({refused} refused); median \
         rotation error {:.4} vs {:.4} deg",
        steps.to_degrees(),
        poses.to_degrees()
    );
    assert_eq!(found, n, "the default did not find accumulating errors on every odometry sequence");
    assert!(steps < 0.7 * poses, "steps {steps} rad against the pose model's {poses} rad");
    assert!(inside_steps >= n - 1, "only {inside_steps} of {n} within their 3-sigma region");
    assert!(inside_poses < inside_steps, "the pose model's error bars held as well ({inside_poses})");
}

#[test]
fn independent_errors_keep_the_pose_refinement() {
    for seed in 0..16u64 {
        let rig = odometry(200 + seed, 60, (0.0, 0.0), (1e-3, 1e-3), ROBOT);
        let cal =
            calibrate(&robot_matrices(&rig), &camera_matrices(&rig), rig.setup, &CalibrateOptions::default()).unwrap();
        let serial = cal.refinement.as_ref().unwrap().serial.expect("tested");
        assert_eq!(camera_errors(&cal), CameraErrors::Independent, "seed {seed}: {serial:?}");
    }
}

#[test]
fn a_bad_robot_pose_is_set_aside_by_its_steps() {
    let mut rig = odometry(7, 60, (1e-3, 1e-3), (0.0, 0.0), ROBOT);
    let bad = 31;
    let m = rig.base_t_flange[bad];
    rig.base_t_flange[bad] = perturb(&m, &mut Rng::new(9), 3f64.to_radians(), 0.02);
    let cal =
        calibrate(&robot_matrices(&rig), &camera_matrices(&rig), rig.setup, &CalibrateOptions::default()).unwrap();
    assert_eq!(camera_errors(&cal), CameraErrors::Accumulating);
    let kept = &cal.refinement.as_ref().unwrap().indices;
    assert!(!kept.contains(&bad), "pose {bad} kept");
    assert!(kept.len() >= 57, "only {} of 60 poses kept", kept.len());
    assert!(!cal.robust.as_ref().unwrap().pose_inliers[bad]);
    assert!(mahalanobis(&cal, &rig.x) <= CHI2_6_3SIGMA);
}

/// The default with `scale="estimate"` on `rig` as a camera of scale `s` sees it (metric = s x given).
fn with_unknown_scale(rig: &Rig, s: f64) -> Calibration {
    let mut rig = rig.clone();
    for c in &mut rig.camera_t_target {
        *c = Isometry3::from_parts((c.translation.vector / s).into(), c.rotation);
    }
    let options = CalibrateOptions { scale: CameraScale::Estimate, ..CalibrateOptions::default() };
    calibrate(&robot_matrices(&rig), &camera_matrices(&rig), rig.setup, &options).unwrap()
}

#[test]
fn the_scale_is_estimated_with_accumulating_errors() {
    let s = 2.0;
    let mut inside = 0;
    for seed in 0..8u64 {
        let rig = odometry(300 + seed, 60, (1e-3, 1e-3), (0.0, 0.0), ROBOT);
        let cal = with_unknown_scale(&rig, s);
        assert_eq!(camera_errors(&cal), CameraErrors::Accumulating, "seed {seed}");
        let scale = cal.scale.unwrap();
        let sigma = scale.sigma.unwrap();
        assert!((scale.value - s).abs() < 4.0 * sigma, "seed {seed}: scale {} +- {sigma}", scale.value);
        inside += usize::from(mahalanobis(&cal, &rig.x) <= CHI2_6_3SIGMA);
    }
    assert!(inside >= 7, "only {inside} of 8 within their 3-sigma region");
}

#[test]
fn short_steps_against_their_noise_do_not_shrink_the_scale() {
    // Steps of about 1 cm with 3 mm of odometry error each: fitted in the robot's unit, the scale
    // came out low (errors in variables), far outside its sigma.
    let s = 0.5;
    let (mut inside, mut low) = (0, 0);
    for seed in 0..8u64 {
        let options = SequenceOptions {
            frames: 80,
            step_rotation: 6f64.to_radians(),
            step_translation: 0.01,
            smoothness: 0.7,
            camera_noise: (0.0, 0.0),
            robot_noise: ROBOT,
            camera_drift: (1e-3, 3e-3),
            ..SequenceOptions::default()
        };
        let cal = with_unknown_scale(&continuous_sequence(400 + seed, Setup::EyeInHand, &options).rig, s);
        assert_eq!(camera_errors(&cal), CameraErrors::Accumulating, "seed {seed}");
        let scale = cal.scale.unwrap();
        let sigma = scale.sigma.unwrap();
        inside += usize::from((scale.value - s).abs() <= 3.0 * sigma);
        low += usize::from(scale.value < s);
        println!("seed {seed}: scale {:.4} +- {sigma:.4}", scale.value);
    }
    assert!(inside >= 7, "only {inside} of 8 scales within 3 sigma");
    assert!((2..=6).contains(&low), "{low} of 8 scales below the truth");
}
