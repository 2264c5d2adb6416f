//! Diagnostics in words (crates/handeye/src/findings.rs) on constructed cases: each finding
//! appears where its cause is built in, and good data raise no warning.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::findings::{findings, screw_findings, screw_report, Severity};
use handeye::geometry::rotation::so3_exp;
use handeye::refine::RefineOptions;
use handeye::robust::RobustOptions;
use handeye::sim::{continuous_sequence, perturb, Rng, SequenceOptions};
use handeye::{calibrate, CalibrateOptions, Calibration, Setup};
use nalgebra::{Isometry3, Matrix4, UnitQuaternion, Vector3};

fn pipeline(refine: RefineOptions) -> CalibrateOptions {
    CalibrateOptions {
        robust: Some(RobustOptions::default()),
        refine: Some(refine),
        ..CalibrateOptions::plain(handeye::Method::Daniilidis)
    }
}

/// Eye-in-hand poses turning about axes within `cone_deg` of z by `lo..hi` degrees, camera noise
/// `noise` (rad and m).
fn rig(seed: u64, n: usize, cone_deg: f64, (lo, hi): (f64, f64), noise: f64) -> (Vec<Matrix4<f64>>, Vec<Matrix4<f64>>) {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.1);
    let target = Isometry3::from_parts(Vector3::new(0.0, 0.0, -0.6).into(), UnitQuaternion::identity());
    let start = Isometry3::from_parts(Vector3::new(0.4, 0.0, 0.0).into(), UnitQuaternion::identity());
    let (mut robot, mut camera) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let tilt = rng.normal_vector(1.0).cross(&Vector3::z()).normalize() * (cone_deg.to_radians() * rng.uniform());
        let axis = (so3_exp(&tilt) * Vector3::z()).normalize();
        let angle = (lo + (hi - lo) * rng.uniform()).to_radians() * if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
        let r = Isometry3::from_parts(rng.normal_vector(0.05).into(), so3_exp(&(axis * angle))) * start;
        robot.push(r.to_homogeneous());
        camera.push(perturb(&(x.inverse() * r.inverse() * target), &mut rng, noise, noise).to_homogeneous());
    }
    (robot, camera)
}

fn codes(cal: &Calibration, severity: Severity) -> Vec<&'static str> {
    findings(cal).into_iter().filter(|f| f.severity == severity).map(|f| f.code).collect()
}

#[test]
fn good_data_raise_no_warning_and_state_the_uncertainty() {
    let (robot, camera) = rig(1, 20, 90.0, (20.0, 40.0), 1e-3);
    let cal = calibrate(&robot, &camera, Setup::EyeInHand, &pipeline(RefineOptions::default())).unwrap();
    assert!(codes(&cal, Severity::Warning).is_empty(), "{:?}", findings(&cal));
    assert!(codes(&cal, Severity::Note).contains(&"uncertainty"));
}

#[test]
fn narrow_axes_and_small_rotations_are_named() {
    let (robot, camera) = rig(2, 30, 6.0, (20.0, 40.0), 2e-4);
    let cal = calibrate(&robot, &camera, Setup::EyeInHand, &pipeline(RefineOptions::default())).unwrap();
    let narrow = findings(&cal).into_iter().find(|f| f.code == "narrow_axes").expect("narrow_axes");
    assert!(narrow.message.contains("perpendicular") && narrow.message.contains("flange frame"), "{}", narrow.message);
    let (robot, camera) = rig(3, 30, 90.0, (1.5, 4.0), 2e-4);
    let cal = calibrate(&robot, &camera, Setup::EyeInHand, &pipeline(RefineOptions::default())).unwrap();
    assert!(codes(&cal, Severity::Warning).contains(&"small_rotations"), "{:?}", findings(&cal));
}

#[test]
fn weak_data_is_warned_about_with_the_direction_to_fix() {
    // Axes within 6 deg: answered (the sigma stays under the refusal limit) but weak.
    let (robot, camera) = rig(4, 30, 6.0, (20.0, 40.0), 2e-4);
    let cal = calibrate(&robot, &camera, Setup::EyeInHand, &pipeline(RefineOptions::default())).unwrap();
    let weak = findings(&cal).into_iter().find(|f| f.code == "weak_data").expect("weak_data");
    assert!(weak.message.contains("times less certain"), "{}", weak.message);
}

#[test]
fn understated_noise_is_called_out() {
    let (robot, camera) = rig(5, 20, 90.0, (20.0, 40.0), 1e-3);
    let stated =
        RefineOptions { camera_noise: Some((1e-4, 1e-4)), robot_noise: Some((0.0, 0.0)), ..Default::default() };
    let cal = calibrate(&robot, &camera, Setup::EyeInHand, &pipeline(stated)).unwrap();
    assert!(codes(&cal, Severity::Warning).contains(&"noise_understated"), "{:?}", findings(&cal));
}

#[test]
fn rejected_poses_are_listed() {
    let s = continuous_sequence(
        3,
        Setup::EyeInHand,
        &SequenceOptions { frames: 60, outlier_fraction: 0.1, ..Default::default() },
    );
    let m = |v: &[Isometry3<f64>]| v.iter().map(|t| t.to_homogeneous()).collect::<Vec<_>>();
    let cal = calibrate(
        &m(&s.rig.base_t_flange),
        &m(&s.rig.camera_t_target),
        Setup::EyeInHand,
        &pipeline(RefineOptions::default()),
    )
    .unwrap();
    let f = findings(&cal).into_iter().find(|f| f.code == "rejected_poses").expect("rejected_poses");
    let bad: Vec<usize> = s.outliers.iter().enumerate().filter(|(_, &o)| o).map(|(i, _)| i).collect();
    assert!(!bad.is_empty());
    let listed = f.message.split(": ").nth(1).unwrap().split(" (").next().unwrap();
    let listed: Vec<usize> = listed.split(", ").map(|v| v.parse().unwrap()).collect();
    assert_eq!(listed, bad, "{}", f.message);
}

#[test]
fn a_bad_pose_shows_in_the_screw_report() {
    let (robot, mut camera) = rig(6, 15, 90.0, (20.0, 40.0), 2e-4);
    // Pose 9's camera pose turned by 3 deg: every motion it is in has A and B of different angles.
    let bad = Isometry3::from_parts(Default::default(), so3_exp(&Vector3::new(0.05, 0.0, 0.0)));
    camera[9] = (bad
        * Isometry3::from_parts(
            camera[9].fixed_view::<3, 1>(0, 3).into_owned().into(),
            UnitQuaternion::from_matrix(&camera[9].fixed_view::<3, 3>(0, 0).into_owned()),
        ))
    .to_homogeneous();
    let o = CalibrateOptions {
        robust: Some(RobustOptions { ransac: false, ..Default::default() }),
        ..CalibrateOptions::plain(handeye::Method::Daniilidis)
    };
    let cal = calibrate(&robot, &camera, Setup::EyeInHand, &o).unwrap();
    let report = screw_report(&cal.motions);
    assert_eq!(report.suspect_poses, vec![9]);
    assert!(report.flagged.iter().all(|&k| cal.motions[k].from == 9 || cal.motions[k].to == 9));
    assert!(report.flagged.len() >= 10, "{} flagged", report.flagged.len());
    let f = screw_findings(&report, &cal);
    assert!(f[0].message.contains("poses 9"), "{}", f[0].message);
    // Clean data: nothing flagged.
    let (robot, camera) = rig(6, 15, 90.0, (20.0, 40.0), 2e-4);
    let cal = calibrate(&robot, &camera, Setup::EyeInHand, &o).unwrap();
    assert!(screw_report(&cal.motions).flagged.is_empty());
}
