//! The default pipeline with the camera's length scale unknown (`CameraScale::Estimate`,
//! crates/handeye/src/scaled.rs): exact recovery of X and of the scale, the covariance of both
//! against a seeded Monte-Carlo, and the refusals (scale-free motions, bad options).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{camera_matrices, frobenius, rig_from_robot_poses, robot_matrices, x_error, SETUPS};
use handeye::sim::{exact_rig, perturb, Rig, Rng};
use handeye::{calibrate, solve_axxb, CalibrateOptions, CameraScale, Error, Method, Setup};
use nalgebra::{Isometry3, SVector};
use std::str::FromStr;

fn estimate() -> CalibrateOptions {
    CalibrateOptions { scale: CameraScale::Estimate, ..CalibrateOptions::default() }
}

/// `rig` as a camera with scale `s` sees it: `metric = s x given`, so given = metric / s.
fn unscaled(rig: &Rig, s: f64) -> Rig {
    let camera_t_target = rig
        .camera_t_target
        .iter()
        .map(|c| Isometry3::from_parts((c.translation.vector / s).into(), c.rotation))
        .collect();
    Rig { camera_t_target, ..rig.clone() }
}

#[test]
fn exact_data_give_x_and_the_scale_exactly() {
    for setup in SETUPS {
        for s in [0.37, 2.5] {
            let truth = exact_rig(31, 12, setup);
            let rig = unscaled(&truth, s);
            let cal = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), setup, &estimate()).unwrap();
            assert!(frobenius(&cal.x, &truth.x) < 1e-8, "{setup:?} s={s}: X off by {}", frobenius(&cal.x, &truth.x));
            let found = cal.scale.expect("a scale");
            assert!((found.value / s - 1.0).abs() < 1e-9, "{setup:?}: scale {} for {s}", found.value);
            assert!(found.sigma.is_some_and(|v| v.is_finite() && v < 1e-6 * s), "{found:?}");
            // The refinement ran with it, and the residuals are metric (the scale applied).
            assert!(cal.refinement.is_some());
            let worst = cal.residuals().translation.iter().copied().fold(0.0, f64::max);
            assert!(worst < 1e-8, "largest motion translation residual {worst}");
            // The metric default refuses the same data, naming the option.
            let err = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), setup, &CalibrateOptions::default())
                .unwrap_err();
            assert!(err.to_string().contains("scale=\"estimate\""), "{err}");
        }
    }
}

#[test]
fn without_refinement_the_scale_is_the_least_squares_one() {
    let truth = exact_rig(32, 10, Setup::EyeInHand);
    let rig = unscaled(&truth, 0.37);
    let options = CalibrateOptions { refine: None, ..estimate() };
    let cal = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), Setup::EyeInHand, &options).unwrap();
    assert!(frobenius(&cal.x, &truth.x) < 1e-8);
    let found = cal.scale.unwrap();
    assert!((found.value / 0.37 - 1.0).abs() < 1e-9 && found.sigma.is_none(), "{found:?}");
}

#[test]
fn a_metric_camera_gives_a_scale_of_one() {
    let rig = common::with_camera_noise(&exact_rig(33, 15, Setup::EyeToHand), 7, 1e-3, 1e-3);
    let cal = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), Setup::EyeToHand, &estimate()).unwrap();
    let found = cal.scale.unwrap();
    let sigma = found.sigma.unwrap();
    assert!((found.value - 1.0).abs() < 4.0 * sigma, "{found:?}");
}

/// Seeded Monte-Carlo: one rig, camera noise redrawn; the mean reported sigma of each of X's six
/// components and of the scale against the root mean square error over the trials.
#[test]
fn covariance_of_x_and_the_scale_predicts_the_spread() {
    const TRIALS: u64 = 300;
    let s = 2.5;
    for setup in SETUPS {
        let truth = exact_rig(40, 20, setup);
        let (mut errors, mut predicted) = (Vec::new(), SVector::<f64, 7>::zeros());
        for trial in 0..TRIALS {
            let mut rng = Rng::new(1000 + trial);
            let noisy: Vec<Isometry3<f64>> =
                truth.camera_t_target.iter().map(|c| perturb(c, &mut rng, 1e-3, 1e-3)).collect();
            let rig = unscaled(&Rig { camera_t_target: noisy, ..truth.clone() }, s);
            let cal = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), setup, &estimate())
                .unwrap_or_else(|e| panic!("{setup:?} trial {trial}: {e}"));
            let found = cal.scale.unwrap();
            let e = x_error(&truth.x, &cal.x);
            errors.push(SVector::<f64, 7>::from_iterator(e.iter().copied().chain([(found.value / s).ln()])));
            let r = cal.refinement.as_ref().unwrap();
            let sigma_x = r.covariance_x().diagonal().map(f64::sqrt);
            let sigma_log = found.sigma.unwrap() / found.value;
            predicted += SVector::<f64, 7>::from_iterator(sigma_x.iter().copied().chain([sigma_log]));
        }
        predicted /= TRIALS as f64;
        for k in 0..7 {
            let empirical = (errors.iter().map(|e| e[k] * e[k]).sum::<f64>() / TRIALS as f64).sqrt();
            let ratio = predicted[k] / empirical;
            println!(
                "{setup:?} component {k}: predicted {:.3e} empirical {empirical:.3e} ratio {ratio:.3}",
                predicted[k]
            );
            assert!((0.8..=1.25).contains(&ratio), "{setup:?} component {k}: predicted / empirical {ratio:.3}");
        }
    }
}

/// Robot poses that only turn about the flange origin (no flange translation at all).
fn turning_in_place(seed: u64, setup: Setup) -> Rig {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.2);
    let fixed = rng.isometry(0.5);
    let robot = (0..10).map(|_| Isometry3::from_parts(nalgebra::Translation3::identity(), rng.rotation())).collect();
    rig_from_robot_poses(setup, x, fixed, robot)
}

#[test]
fn rotations_about_the_flange_origin_lose_the_scale() {
    for setup in SETUPS {
        for noise in [0.0, 1e-3] {
            let rig = unscaled(&common::with_camera_noise(&turning_in_place(50, setup), 3, noise, noise), 0.37);
            let err = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), setup, &estimate()).unwrap_err();
            assert!(matches!(&err, Error::DegenerateMotion { reason } if reason.contains("length scale")), "{err}");
        }
    }
}

#[test]
fn bad_options_are_named() {
    let err = CameraScale::from_str("metres").unwrap_err();
    assert!(matches!(&err, Error::InvalidInput { .. }) && err.to_string().contains("scale"), "{err}");
    assert!(err.to_string().contains("\"estimate\""), "{err}");
    let rig = exact_rig(34, 8, Setup::EyeInHand);
    for method in [Method::AndreffScale, Method::Shah] {
        let options = CalibrateOptions { method, scale: CameraScale::Estimate, ..CalibrateOptions::plain(method) };
        let err = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), Setup::EyeInHand, &options).unwrap_err();
        assert!(matches!(&err, Error::InvalidInput { .. }) && err.to_string().contains("scale"), "{err}");
    }
    let a: Vec<_> = (1..8).map(|i| (rig.base_t_flange[0].inverse() * rig.base_t_flange[i]).to_homogeneous()).collect();
    let err = solve_axxb(&a, &a, &estimate()).unwrap_err();
    assert!(matches!(&err, Error::InvalidInput { .. }) && err.to_string().contains("scale"), "{err}");
}
