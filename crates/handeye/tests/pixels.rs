//! The pixel refinement (crates/handeye/src/refine/reprojection/): exact recovery, its covariance
//! against the spread of repeated estimates, the robot-pose test, the intrinsics' BIC choice, and
//! its errors.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::camera::Camera;
use handeye::geometry::se3::isometry;
use handeye::motion::robot_world_pairs;
use handeye::refine::mean_y;
use handeye::refine::reprojection::{refine_pixels, IntrinsicsMode, PixelFit, PixelOptions, View};
use handeye::sim::{board_views, BoardOptions, BoardRig};
use handeye::{Error, Setup};
use nalgebra::{Isometry3, UnitQuaternion, Vector2, Vector3};

fn views(rig: &BoardRig) -> Vec<View> {
    rig.robot
        .iter()
        .zip(&rig.pixels)
        .map(|(m, u)| View { robot: *m, board: rig.board.clone(), pixels: u.clone(), camera_pose: None })
        .collect()
}

/// A start a little off the truth, as a pose-based answer would be.
fn start(rig: &BoardRig) -> (Isometry3<f64>, Isometry3<f64>) {
    let nudge = isometry(
        UnitQuaternion::from_scaled_axis(Vector3::new(0.003, -0.002, 0.002)),
        Vector3::new(0.002, -0.001, 0.003),
    );
    let x0 = rig.x * nudge;
    let pairs = robot_world_pairs(&rig.robot, &rig.camera_t_target, rig.setup);
    (x0, mean_y(&pairs, &x0))
}

fn fit(rig: &BoardRig, camera: &Camera, options: &PixelOptions) -> handeye::Result<PixelFit> {
    let (x0, y0) = start(rig);
    refine_pixels(&views(rig), rig.setup, camera, &x0, &y0, options)
}

/// Right-perturbation rotation error (rad) and translation error (m) of X, as the covariance is laid out.
fn error(rig: &BoardRig, x: &Isometry3<f64>) -> [f64; 6] {
    let w = (rig.x.rotation.inverse() * x.rotation).scaled_axis();
    let t = x.translation.vector - rig.x.translation.vector;
    [w.x, w.y, w.z, t.x, t.y, t.z]
}

#[test]
fn exact_pixels_give_the_exact_x_and_y() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        let options = BoardOptions { pixel_noise: 0.0, robot_noise: (0.0, 0.0), ..BoardOptions::default() };
        let rig = board_views(3, setup, &options);
        for mode in [IntrinsicsMode::Fixed, IntrinsicsMode::Refine] {
            let stated = PixelOptions {
                intrinsics: mode,
                pixel_noise: Some(0.3),
                robot_noise: Some((1e-4, 1e-4)),
                ..PixelOptions::default()
            };
            let f = fit(&rig, &rig.camera, &stated).unwrap();
            let e = error(&rig, &f.x);
            assert!(
                e[..3].iter().all(|v| v.abs() < 1e-9) && e[3..].iter().all(|v| v.abs() < 1e-9),
                "{setup:?} {mode:?}: {e:?}"
            );
            assert!((f.y.translation.vector - rig.y.translation.vector).norm() < 1e-9);
            assert!(f.views.iter().all(|v| v.used && v.rms_final < 1e-6), "{setup:?} {mode:?}");
            assert!((f.camera.fx - rig.camera.fx).abs() < 1e-6);
        }
    }
}

#[test]
fn reported_sigma_matches_the_spread_of_repeated_estimates() {
    // The model as the refinement assumes it: independent pixel noise, independent robot noise.
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        let draws = 120;
        let (mut ss_err, mut ss_sigma) = ([0.0; 6], [0.0; 6]);
        for seed in 0..draws {
            // A new rig and new noise each draw: the reported variance must match the squared
            // error on average over rigs.
            let rig = board_views(1000 + seed, setup, &BoardOptions::default());
            let f = fit(&rig, &rig.camera, &PixelOptions::default()).unwrap();
            let e = error(&rig, &f.x);
            for k in 0..6 {
                ss_err[k] += e[k] * e[k];
                ss_sigma[k] += f.covariance[(k, k)];
            }
        }
        for k in 0..6 {
            let ratio = (ss_sigma[k] / ss_err[k]).sqrt();
            assert!((0.8..1.25).contains(&ratio), "{setup:?} component {k}: reported / empirical {ratio:.3}");
        }
    }
}

#[test]
fn a_bent_robot_pose_is_set_aside_and_the_rest_kept() {
    let mut rig = board_views(5, Setup::EyeInHand, &BoardOptions::default());
    let bend = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 2f64.to_radians(), 0.0));
    rig.robot[4] = isometry(rig.robot[4].rotation * bend, rig.robot[4].translation.vector);
    let f = fit(&rig, &rig.camera, &PixelOptions::default()).unwrap();
    assert!(!f.views[4].used && f.views[4].statistic > 100.0, "{:?}", f.views[4]);
    assert_eq!(f.views.iter().filter(|v| v.used).count(), rig.robot.len() - 1);
    let e = error(&rig, &f.x);
    assert!(e[..3].iter().all(|v| v.abs() < 0.05f64.to_radians()), "{e:?}");
    // Kept, the same bend pulls X (this is what the test guards against).
    let kept = fit(&rig, &rig.camera, &PixelOptions { reject_quantile: 1.0, ..PixelOptions::default() }).unwrap();
    assert!(kept.views.iter().all(|v| v.used));
    let worse = error(&rig, &kept.x);
    assert!(worse[..3].iter().map(|v| v * v).sum::<f64>() > 4.0 * e[..3].iter().map(|v| v * v).sum::<f64>());
}

/// A board detected turned by 180 degrees (the corner order reversed, as OpenCV may give it for a
/// chessboard) with its PnP pose: the chain is 180 degrees from it, far beyond any local fit.
#[test]
fn a_board_detected_turned_by_a_half_turn_is_set_aside() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        let rig = board_views(7, setup, &BoardOptions::default());
        let centre = rig.board.iter().sum::<Vector3<f64>>() / rig.board.len() as f64;
        // F maps board point k to point n-1-k: a half turn about the board's normal through its centre.
        let half_turn = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, std::f64::consts::PI));
        let f = isometry(half_turn, centre - half_turn * centre);
        let mut views: Vec<View> = views(&rig)
            .into_iter()
            .zip(&rig.camera_t_target)
            .map(|(v, c)| View { camera_pose: Some(*c), ..v })
            .collect();
        let bad = 3;
        views[bad].pixels.reverse();
        views[bad].camera_pose = Some(rig.camera_t_target[bad] * f);
        let (x0, y0) = start(&rig);
        let fit = refine_pixels(&views, setup, &rig.camera, &x0, &y0, &PixelOptions::default()).unwrap();
        assert!(!fit.views[bad].used && fit.views[bad].statistic > 1e4, "{setup:?}: {:?}", fit.views[bad]);
        assert!(fit.views.iter().all(|v| [v.rms_final, v.rms_fitted, v.statistic].iter().all(|x| x.is_finite())));
        assert_eq!(fit.views.iter().filter(|v| v.used).count(), views.len() - 1, "{setup:?}");
        // The same answer as without that view at all.
        let rest: Vec<View> = (0..views.len()).filter(|&i| i != bad).map(|i| views[i].clone()).collect();
        let clean = refine_pixels(&rest, setup, &rig.camera, &x0, &y0, &PixelOptions::default()).unwrap();
        let rotation = fit.x.rotation.angle_to(&clean.x.rotation);
        let translation = (fit.x.translation.vector - clean.x.translation.vector).norm();
        assert!(rotation < 1e-5 && translation < 1e-5, "{setup:?}: {rotation} rad, {translation} m from the clean fit");
    }
}

#[test]
fn auto_refines_wrong_intrinsics_and_keeps_right_ones() {
    let rig = board_views(9, Setup::EyeToHand, &BoardOptions::default());
    let auto = PixelOptions { intrinsics: IntrinsicsMode::Auto, ..PixelOptions::default() };
    let right = fit(&rig, &rig.camera, &auto).unwrap();
    let (drop, penalty) = right.intrinsics_test.unwrap();
    assert!(!right.intrinsics_refined && drop < penalty, "{drop} vs {penalty}");
    // The focal lengths 1% off and a principal point 5 px off: the pixels call for the refinement.
    let mut wrong = rig.camera.clone();
    wrong.fx *= 1.01;
    wrong.fy *= 1.01;
    wrong.cx += 5.0;
    let refined = fit(&rig, &wrong, &auto).unwrap();
    let (drop, penalty) = refined.intrinsics_test.unwrap();
    assert!(refined.intrinsics_refined && drop > penalty, "{drop} vs {penalty}");
    assert!((refined.camera.fx - rig.camera.fx).abs() < 2.0 && (refined.camera.cx - rig.camera.cx).abs() < 2.0);
    let fixed = fit(&rig, &wrong, &PixelOptions::default()).unwrap();
    let (a, b) = (error(&rig, &refined.x), error(&rig, &fixed.x));
    let norm = |v: [f64; 6]| v[..3].iter().map(|x| x * x).sum::<f64>();
    assert!(norm(a) < norm(b), "refined {a:?} vs fixed {b:?}");
}

/// Where BIC keeps the intrinsics, X's error bars still carry their uncertainty (they were only
/// estimated): wider than with them held as exact, and wider than the chain's own marginal (the
/// chain pins the intrinsics better than the free-pose calibration they come from).
#[test]
fn kept_intrinsics_widen_the_error_bars() {
    let rig = board_views(9, Setup::EyeToHand, &BoardOptions::default());
    let with = |mode| fit(&rig, &rig.camera, &PixelOptions { intrinsics: mode, ..PixelOptions::default() }).unwrap();
    let (auto, held, free) = (with(IntrinsicsMode::Auto), with(IntrinsicsMode::Fixed), with(IntrinsicsMode::Refine));
    assert!(!auto.intrinsics_refined);
    let sigma = |f: &PixelFit, k: usize| f.covariance[(k, k)].sqrt();
    for k in 0..6 {
        assert!(sigma(&auto, k) >= sigma(&held, k), "{k}: {} < {}", sigma(&auto, k), sigma(&held, k));
        assert!(sigma(&auto, k) >= 0.99 * sigma(&free, k), "{k}: {} < {}", sigma(&auto, k), sigma(&free, k));
    }
    // Rotation about the optical axis aside, the principal point and X's rotation trade off.
    assert!((0..3).any(|k| sigma(&auto, k) > 1.5 * sigma(&held, k)));
}

/// The intrinsics a user brings are calibrated from the same images with a free board pose per
/// image (cv2.calibrateCamera): their error is that calibration's, not the chain's. Emulated
/// here by the pixel refinement with the robot poses all but free (a robot noise of 1 rad / 1 m
/// leaves each view's pose to its pixels). Kept by BIC, they must give X error bars that match
/// X's spread over repeated rigs; the chain's marginal alone (the intrinsics free with X and Y,
/// the error bars before) falls short of it, in translation by a third on this rig.
#[test]
fn intrinsics_calibrated_from_the_same_images_are_in_the_error_bars() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        let draws = 100;
        // A precise arm (0.01 mrad, 0.01 mm) ties the views tightly, and views at most 15 deg
        // from the board's normal leave the free-pose calibration loose: the two differ most.
        let precise = BoardOptions { robot_noise: (1e-5, 1e-5), tilt: 15f64.to_radians(), ..BoardOptions::default() };
        let (mut ss_err, mut ss_sigma, mut ss_chain) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        for seed in 0..draws {
            let rig = board_views(3000 + seed, setup, &precise);
            let (x0, y0) = start(&rig);
            let free_pose = PixelOptions {
                intrinsics: IntrinsicsMode::Refine,
                robot_noise: Some((1.0, 1.0)),
                ..PixelOptions::default()
            };
            let calibrated = refine_pixels(&views(&rig), setup, &rig.camera, &x0, &y0, &free_pose).unwrap().camera;
            let auto = PixelOptions { intrinsics: IntrinsicsMode::Auto, ..PixelOptions::default() };
            let f = fit(&rig, &calibrated, &auto).unwrap();
            let joint = PixelOptions { intrinsics: IntrinsicsMode::Refine, ..PixelOptions::default() };
            let chain = fit(&rig, &calibrated, &joint).unwrap();
            let e = error(&rig, &f.x);
            for k in 0..6 {
                ss_err[k] += e[k] * e[k];
                ss_sigma[k] += f.covariance[(k, k)];
                ss_chain[k] += chain.covariance[(k, k)];
            }
        }
        let ratio = |ss: &[f64; 6], k: usize| (ss[k] / ss_err[k]).sqrt();
        let row = |ss: &[f64; 6]| (0..6).map(|k| format!("{:.2}", ratio(ss, k))).collect::<Vec<_>>().join(" ");
        eprintln!(
            "{setup:?}, reported / empirical sigma per component: {}; the chain's marginal: {}",
            row(&ss_sigma),
            row(&ss_chain)
        );
        for k in 0..6 {
            let r = ratio(&ss_sigma, k);
            assert!((0.8..1.25).contains(&r), "{setup:?} component {k}: reported / empirical {r:.3}");
        }
        // The chain's marginal alone (what the error bars were before): overconfident.
        let worst = (0..6).map(|k| ratio(&ss_chain, k)).fold(f64::INFINITY, f64::min);
        assert!(worst < 0.8, "{setup:?}: the chain's marginal covers X ({worst:.3})");
    }
}

#[test]
fn bad_views_and_options_are_refused() {
    let rig = board_views(2, Setup::EyeInHand, &BoardOptions::default());
    let (x0, y0) = start(&rig);
    let all = views(&rig);
    let opts = PixelOptions::default();
    assert!(matches!(
        refine_pixels(&all[..2], rig.setup, &rig.camera, &x0, &y0, &opts),
        Err(Error::InsufficientData { .. })
    ));
    let mut short = all.clone();
    short[1].pixels.truncate(3);
    short[1].board.truncate(3);
    assert!(matches!(
        refine_pixels(&short, rig.setup, &rig.camera, &x0, &y0, &opts),
        Err(Error::InsufficientData { .. })
    ));
    let mut nan = all.clone();
    nan[0].pixels[0] = Vector2::new(f64::NAN, 1.0);
    assert!(matches!(refine_pixels(&nan, rig.setup, &rig.camera, &x0, &y0, &opts), Err(Error::InvalidInput { .. })));
    // The camera turned away from the board: the points are behind it.
    let away =
        x0 * isometry(UnitQuaternion::from_scaled_axis(Vector3::new(std::f64::consts::PI, 0.0, 0.0)), Vector3::zeros());
    let e = refine_pixels(&all, rig.setup, &rig.camera, &away, &y0, &opts).unwrap_err();
    assert!(e.to_string().contains("behind the camera"), "{e}");
    for bad in [
        PixelOptions { pixel_noise: Some(-1.0), ..PixelOptions::default() },
        PixelOptions { robot_noise: Some((0.0, 1e-3)), ..PixelOptions::default() },
        PixelOptions { reject_quantile: 0.0, ..PixelOptions::default() },
        PixelOptions { loss_scale: f64::NAN, ..PixelOptions::default() },
        PixelOptions { max_iterations: 0, ..PixelOptions::default() },
    ] {
        assert!(
            matches!(refine_pixels(&all, rig.setup, &rig.camera, &x0, &y0, &bad), Err(Error::InvalidInput { .. })),
            "{bad:?}"
        );
    }
}

#[test]
fn an_iteration_cap_is_reported_as_not_converged() {
    let rig = board_views(4, Setup::EyeInHand, &BoardOptions::default());
    let capped = fit(&rig, &rig.camera, &PixelOptions { max_iterations: 1, ..PixelOptions::default() }).unwrap();
    assert!(!capped.converged);
    assert!(fit(&rig, &rig.camera, &PixelOptions::default()).unwrap().converged);
}

/// An exact robot with its noise estimated: the estimate heads for zero, which the variance
/// step approaches only geometrically; the fit must still settle well within its cap, since a
/// robot noise far below what the pixels leave of each pose no longer moves the weights.
#[test]
fn an_exact_robot_with_estimated_noise_converges() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        for mode in [IntrinsicsMode::Fixed, IntrinsicsMode::Refine] {
            let options = BoardOptions { robot_noise: (0.0, 0.0), ..BoardOptions::default() };
            let rig = board_views(11, setup, &options);
            let f = fit(&rig, &rig.camera, &PixelOptions { intrinsics: mode, ..PixelOptions::default() }).unwrap();
            assert!(f.converged && f.iterations < 100, "{setup:?} {mode:?}: {} iterations", f.iterations);
            let e = error(&rig, &f.x);
            assert!(e[..3].iter().all(|v| v.abs() < 0.05f64.to_radians()), "{setup:?} {mode:?}: {e:?}");
        }
    }
}
