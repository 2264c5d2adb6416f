//! Every bad input is an `Err` with a message that names the problem, never a panic or a
//! confident wrong X.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{camera_matrices, robot_matrices};
use handeye::sim::exact_rig;
use handeye::{calibrate, solve_axxb, CalibrateOptions, Error, Location, Method, PairSelection, Setup, SolveOptions};
use nalgebra::{Matrix3, Matrix4, UnitQuaternion, Vector3};
use std::str::FromStr;

fn default_rig() -> handeye::sim::Rig {
    exact_rig(42, 8, Setup::EyeInHand)
}

fn calibrate_default(robot: &[Matrix4<f64>], camera: &[Matrix4<f64>]) -> handeye::Result<handeye::Calibration> {
    calibrate(robot, camera, Setup::EyeInHand, &CalibrateOptions::plain(handeye::Method::Daniilidis))
}

/// Asserts an InvalidInput at `location` whose message contains every word of `needles`.
fn assert_invalid(result: handeye::Result<handeye::Calibration>, location: &str, needles: &[&str]) {
    match result {
        Err(e @ Error::InvalidInput { .. }) => {
            let message = e.to_string();
            assert!(message.starts_with(&format!("{location}:")), "{message}");
            for needle in needles {
                assert!(message.contains(needle), "{needle:?} missing from {message:?}");
            }
        }
        other => panic!("expected InvalidInput at {location}, got {other:?}"),
    }
}

/// Replaces the rotation block of `m` by `r`.
fn with_rotation(m: &Matrix4<f64>, r: &Matrix3<f64>) -> Matrix4<f64> {
    let mut out = *m;
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    out
}

#[test]
fn nan_pose_names_its_index() {
    // A NaN in robot_poses[3] (or camera_poses[5]) is InvalidInput naming that element.
    let rig = default_rig();
    let (mut robot, mut camera) = (robot_matrices(&rig), camera_matrices(&rig));
    robot[3][(1, 2)] = f64::NAN;
    assert_invalid(calibrate_default(&robot, &camera), "robot_poses[3]", &["NaN"]);
    let robot = robot_matrices(&rig);
    camera[5][(0, 3)] = f64::INFINITY;
    assert_invalid(calibrate_default(&robot, &camera), "camera_poses[5]", &["NaN or infinity"]);
    match calibrate_default(&robot, &camera) {
        Err(Error::InvalidInput { location, .. }) => assert_eq!(location, Location::at("camera_poses", 5)),
        other => panic!("{other:?}"),
    }
}

#[test]
fn scaled_rotation_is_reported_as_scaled() {
    // A rotation block scaled by 1.1 is rejected and the message says "scaled by 1.1".
    let rig = default_rig();
    let mut robot = robot_matrices(&rig);
    let r = robot[2].fixed_view::<3, 3>(0, 0) * 1.1;
    robot[2] = with_rotation(&robot[2], &r);
    assert_invalid(
        calibrate_default(&robot, &camera_matrices(&rig)),
        "robot_poses[2]",
        &["not orthonormal", "scaled", "1.1"],
    );
}

#[test]
fn unscaled_non_rotation_gets_other_hint() {
    // A shear with det 1 is not orthonormal but not scaled: the hint must not claim a scale.
    let rig = default_rig();
    let mut camera = camera_matrices(&rig);
    let shear = Matrix3::new(1.0, 0.2, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
    camera[1] = with_rotation(&camera[1], &(shear * camera[1].fixed_view::<3, 3>(0, 0)));
    let result = calibrate_default(&robot_matrices(&rig), &camera);
    assert_invalid(result.clone(), "camera_poses[1]", &["not orthonormal"]);
    assert!(!result.unwrap_err().to_string().contains("scaled"));
}

#[test]
fn reflection_is_reported_with_determinant() {
    // det -1 (a mirrored axis) is rejected and the message names the determinant.
    let rig = default_rig();
    let mut camera = camera_matrices(&rig);
    let mirrored = camera[4].fixed_view::<3, 3>(0, 0) * Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
    camera[4] = with_rotation(&camera[4], &mirrored);
    assert_invalid(
        calibrate_default(&robot_matrices(&rig), &camera),
        "camera_poses[4]",
        &["determinant", "reflection"],
    );
}

#[test]
fn bad_bottom_row_is_invalid_input() {
    // A last row other than [0, 0, 0, 1] (e.g. a transposed matrix) is InvalidInput.
    let rig = default_rig();
    let mut robot = robot_matrices(&rig);
    robot[0] = robot[0].transpose();
    assert_invalid(calibrate_default(&robot, &camera_matrices(&rig)), "robot_poses[0]", &["last row", "[0, 0, 0, 1]"]);
    let mut robot = robot_matrices(&rig);
    robot[6][(3, 3)] = 2.0;
    assert_invalid(calibrate_default(&robot, &camera_matrices(&rig)), "robot_poses[6]", &["last row"]);
}

#[test]
fn mismatched_lengths_are_shape_mismatch() {
    // 8 robot poses and 7 camera poses: ShapeMismatch on camera_poses; also for solve_axxb.
    let rig = default_rig();
    let camera = camera_matrices(&rig);
    match calibrate_default(&robot_matrices(&rig), &camera[..7]) {
        Err(Error::ShapeMismatch { location, expected, got, remedy }) => {
            assert_eq!(location, Location::whole("camera_poses"));
            assert!(expected.contains('8') && got.contains('7'), "{expected} / {got}");
            assert!(remedy.contains("one camera pose per robot pose"), "{remedy}");
        }
        other => panic!("{other:?}"),
    }
    let a = robot_matrices(&rig);
    let result = solve_axxb(&a, &a[..3], &CalibrateOptions::plain(handeye::Method::Daniilidis));
    assert!(matches!(result, Err(Error::ShapeMismatch { .. })), "{result:?}");
}

#[test]
fn two_poses_are_insufficient() {
    // Two pose pairs make one motion: InsufficientData (need 3 poses); one motion for solve_axxb too.
    let rig = exact_rig(1, 2, Setup::EyeInHand);
    match calibrate_default(&robot_matrices(&rig), &camera_matrices(&rig)) {
        Err(Error::InsufficientData { need, got, .. }) => assert_eq!((need, got), (3, 2)),
        other => panic!("{other:?}"),
    }
    assert!(matches!(calibrate_default(&[], &[]), Err(Error::InsufficientData { got: 0, .. })));
    let one = [rig.base_t_flange[0].to_homogeneous()];
    assert!(matches!(
        solve_axxb(&one, &one, &CalibrateOptions::plain(handeye::Method::Daniilidis)),
        Err(Error::InsufficientData { .. })
    ));
}

#[test]
fn parallel_rotation_axes_are_degenerate() {
    // Robot rotating only about base z: all camera axes are parallel -> DegenerateMotion "parallel".
    for setup in common::SETUPS {
        let rig = common::single_axis_rig(5, 10, setup);
        for method in Method::ALL {
            for pairs in [PairSelection::All, PairSelection::Consecutive] {
                let opts = CalibrateOptions { method, pairs, ..CalibrateOptions::plain(handeye::Method::Daniilidis) };
                match calibrate(&robot_matrices(&rig), &camera_matrices(&rig), setup, &opts) {
                    Err(e @ Error::DegenerateMotion { .. }) => {
                        let message = e.to_string();
                        assert!(message.contains("parallel"), "{message}");
                        // and it names the common axis: X^-1 z in the camera frame, up to sign
                        let axis = rig.x.rotation.inverse() * Vector3::z();
                        let named = format!("({:.3}, {:.3}, {:.3})", axis.x, axis.y, axis.z);
                        let negated = format!("({:.3}, {:.3}, {:.3})", -axis.x, -axis.y, -axis.z);
                        assert!(message.contains(&named) || message.contains(&negated), "{message} lacks {named}");
                    }
                    other => panic!("{setup} {method} {pairs:?}: expected DegenerateMotion, got {other:?}"),
                }
            }
        }
    }
}

#[test]
fn pure_translations_are_insufficient() {
    // No motion rotates the camera: InsufficientData counting 0 rotating motions.
    for setup in common::SETUPS {
        let rig = common::pure_translation_rig(6, 6, setup);
        match calibrate(
            &robot_matrices(&rig),
            &camera_matrices(&rig),
            setup,
            &CalibrateOptions::plain(handeye::Method::Daniilidis),
        ) {
            Err(e @ Error::InsufficientData { got: 0, .. }) => assert!(e.to_string().contains("rotate"), "{e}"),
            other => panic!("{setup}: expected InsufficientData, got {other:?}"),
        }
    }
}

#[test]
fn zhang_iteration_cap_is_not_converged() {
    // max_iterations 1 with tolerance 0 cannot meet the stopping rule: NotConverged { iterations: 1 }.
    let rig = common::with_camera_noise(&default_rig(), 3, 1e-3, 1e-3);
    let opts = CalibrateOptions {
        method: Method::Zhang,
        solve: SolveOptions { max_iterations: 1, tolerance: 0.0, ..SolveOptions::default() },
        ..CalibrateOptions::plain(handeye::Method::Daniilidis)
    };
    match calibrate(&robot_matrices(&rig), &camera_matrices(&rig), Setup::EyeInHand, &opts) {
        Err(e @ Error::NotConverged { iterations: 1, .. }) => assert!(e.to_string().contains("max_iterations")),
        other => panic!("expected NotConverged, got {other:?}"),
    }
    // The closed form of the same method ignores the cap.
    let closed = CalibrateOptions { method: Method::ZhangClosedForm, ..opts };
    assert!(calibrate(&robot_matrices(&rig), &camera_matrices(&rig), Setup::EyeInHand, &closed).is_ok());
}

#[test]
fn non_finite_warm_start_is_invalid() {
    // A NaN initial rotation is InvalidInput on x0, before any solving.
    let rig = default_rig();
    let nan = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
    let opts = CalibrateOptions {
        method: Method::Zhang,
        solve: SolveOptions { initial_rotation: Some(nan), ..SolveOptions::default() },
        ..CalibrateOptions::plain(handeye::Method::Daniilidis)
    };
    let result = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), Setup::EyeInHand, &opts);
    assert_invalid(result, "x0", &["NaN"]);
}

#[test]
fn unknown_names_list_valid_ones() {
    // FromStr on an unknown method / setup / pair selection is InvalidInput listing the valid names.
    let e = Method::from_str("tsai").unwrap_err();
    assert!(matches!(e, Error::InvalidInput { ref location, .. } if *location == Location::whole("method")));
    let message = e.to_string();
    assert!(message.contains("\"tsai\""), "{message}");
    for m in Method::ALL {
        assert!(message.contains(m.as_str()), "{message} lacks {m}");
    }
    let e = Setup::from_str("eye-in-hand").unwrap_err();
    assert!(matches!(e, Error::InvalidInput { ref location, .. } if *location == Location::whole("setup")));
    let message = e.to_string();
    assert!(message.contains("eye_in_hand") && message.contains("eye_to_hand"), "{message}");
    let message = PairSelection::from_str("every").unwrap_err().to_string();
    assert!(message.contains("\"all\"") && message.contains("\"consecutive\""), "{message}");
    // Names are case-sensitive: "Zhang" is not "zhang".
    assert!(Method::from_str("Zhang").is_err());
}
