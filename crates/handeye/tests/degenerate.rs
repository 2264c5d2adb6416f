//! Data that cannot determine X, or only barely: the default pipeline (robust + refinement)
//! refuses with an error that names the weak part, instead of answering with a small error bar.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::geometry::rotation::so3_exp;
use handeye::refine::RefineOptions;
use handeye::robust::RobustOptions;
use handeye::sim::{perturb, Rng};
use handeye::{calibrate, CalibrateOptions, Error, Setup};
use nalgebra::{Isometry3, Matrix4, UnitQuaternion, Vector3};

fn pipeline() -> CalibrateOptions {
    CalibrateOptions {
        robust: Some(RobustOptions::default()),
        refine: Some(RefineOptions::default()),
        ..CalibrateOptions::plain(handeye::Method::Daniilidis)
    }
}

/// Eye-in-hand poses whose robot rotations (relative to the first) all turn about axes within
/// `cone_deg` of z, by 15 to 30 degrees, with camera noise `noise` (rad / m).
fn cone_rig(seed: u64, n: usize, cone_deg: f64, noise: f64) -> (Vec<Matrix4<f64>>, Vec<Matrix4<f64>>, Isometry3<f64>) {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.1);
    let target = Isometry3::from_parts(Vector3::new(0.0, 0.0, -0.6).into(), UnitQuaternion::identity());
    let start = Isometry3::from_parts(Vector3::new(0.4, 0.0, 0.0).into(), UnitQuaternion::identity());
    let mut robot = Vec::new();
    let mut camera = Vec::new();
    for _ in 0..n {
        let tilt = rng.normal_vector(1.0).cross(&Vector3::z()).normalize() * (cone_deg.to_radians() * rng.uniform());
        let axis = (so3_exp(&tilt) * Vector3::z()).normalize();
        let angle = (15.0 + 15.0 * rng.uniform()).to_radians() * if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
        let shift = rng.normal_vector(0.05);
        let r = Isometry3::from_parts(shift.into(), so3_exp(&(axis * angle))) * start;
        let c = x.inverse() * r.inverse() * target;
        robot.push(r.to_homogeneous());
        camera.push(perturb(&c, &mut rng, noise, noise).to_homogeneous());
    }
    (robot, camera, x)
}

#[test]
fn nearly_parallel_axes_with_noise_are_refused_not_answered() {
    // Axes within 2 degrees: the 1-degree spread check alone lets them through, but the
    // covariance shows the translation along z is not determined (one sigma over tan(5 deg) of
    // the camera's distance).
    let (robot, camera, _) = cone_rig(3, 12, 2.0, 4e-3);
    let result = calibrate(&robot, &camera, Setup::EyeInHand, &pipeline());
    let sigma = result.as_ref().ok().and_then(|c| c.refinement.as_ref()).map(|r| r.worst_translation().0);
    let Err(err) = result else { panic!("answered, with translation sigma {sigma:?}") };
    match &err {
        Error::DegenerateMotion { reason } => {
            assert!(reason.contains("cannot determine X") && reason.contains("perpendicular"), "{reason}")
        }
        other => panic!("expected DegenerateMotion, got {other}"),
    }
}

#[test]
fn loosely_determined_axes_are_answered_with_a_warning_and_an_honest_error_bar() {
    // The same axes with less noise: X's translation along z is uncertain by 5-8.7% of the
    // camera's distance, answered with the weakly-determined warning, and its error within the
    // error bar it reports.
    let (robot, camera, x) = cone_rig(3, 12, 2.0, 1.5e-3);
    let cal = calibrate(&robot, &camera, Setup::EyeInHand, &pipeline()).unwrap();
    let r = cal.refinement.as_ref().unwrap();
    let (sigma, dir) = r.worst_translation();
    assert!(sigma > 0.05 * r.length && sigma <= 5f64.to_radians().tan() * r.length, "{sigma} of {}", r.length);
    let found = handeye::findings::findings(&cal);
    let weak = found.iter().find(|f| f.code == "weakly_determined").expect("no weakly_determined finding");
    assert!(weak.message.contains("perpendicular"), "{}", weak.message);
    let along = (cal.x.translation.vector - x.translation.vector).dot(&dir).abs();
    assert!(along < 3.0 * sigma, "{along} against sigma {sigma}");
}

#[test]
fn well_spread_axes_with_the_same_noise_are_answered_within_their_error_bar() {
    let (robot, camera, x) = cone_rig(3, 12, 90.0, 2e-3);
    let cal = calibrate(&robot, &camera, Setup::EyeInHand, &pipeline()).unwrap();
    let r = cal.refinement.as_ref().unwrap();
    let d = x.inverse() * cal.x;
    let w = handeye::geometry::rotation::so3_log(&d.rotation);
    let v = cal.x.translation.vector - x.translation.vector;
    let c = r.covariance_x();
    for k in 0..3 {
        assert!(w[k].abs() < 4.0 * c[(k, k)].sqrt(), "rotation {k}: {} vs sigma {}", w[k], c[(k, k)].sqrt());
        assert!(v[k].abs() < 4.0 * c[(k + 3, k + 3)].sqrt(), "translation {k}");
    }
}

#[test]
fn five_clean_poses_lose_none_to_the_tail_of_their_noise() {
    // Few poses cannot tell a bad pose from noise: the verdict would leave under
    // MIN_KEPT_POSES, so nothing is rejected and the report says why.
    for seed in 0..20 {
        let (robot, camera, _) = cone_rig(seed, 5, 90.0, 2e-3);
        let o = CalibrateOptions { refine: None, ..pipeline() };
        let cal = calibrate(&robot, &camera, Setup::EyeInHand, &o).unwrap();
        let r = cal.robust.as_ref().unwrap();
        assert!(r.pose_inliers.iter().all(|&ok| ok), "seed {seed}: {:?} {:?}", r.pose_inliers, r.note);
    }
}
