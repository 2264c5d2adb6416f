//! Seeded Monte-Carlo accuracy of Daniilidis' method: 200 trials of 10 poses with 1 mrad / 1 mm
//! camera-pose noise, against bounds set at about twice the measured statistics.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{camera_matrices, quantile, robot_matrices, rotation_error_deg, translation_error_mm};
use handeye::sim::exact_rig;
use handeye::{calibrate, CalibrateOptions, Method, Setup};

const TRIALS: u64 = 200;

/// Rotation errors (deg) and translation errors (mm) of `method` over the seeded trials.
fn errors(method: Method, setup: Setup) -> (Vec<f64>, Vec<f64>) {
    let opts = CalibrateOptions { method, ..CalibrateOptions::plain(handeye::Method::Daniilidis) };
    let (mut rotation, mut translation) = (Vec::new(), Vec::new());
    for trial in 0..TRIALS {
        let truth = exact_rig(10_000 + trial, 10, setup);
        let rig = common::with_camera_noise(&truth, 20_000 + trial, 1e-3, 1e-3);
        let cal = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), setup, &opts)
            .unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        rotation.push(rotation_error_deg(&cal.x, &rig.x));
        translation.push(translation_error_mm(&cal.x, &rig.x));
    }
    (rotation, translation)
}

/// Bounds, about twice the larger of the two setups' measured values (see the test).
const MEDIAN_ROTATION_DEG: f64 = 0.056;
const P95_ROTATION_DEG: f64 = 0.10;
const MEDIAN_TRANSLATION_MM: f64 = 1.5;
const P95_TRANSLATION_MM: f64 = 2.8;

#[test]
fn daniilidis_monte_carlo_accuracy() {
    // Median and 95th-percentile errors of X stay below twice their measured values:
    //   eye_in_hand: rotation median 0.0266 deg, p95 0.0461 deg; translation median 0.727 mm, p95 1.277 mm
    //   eye_to_hand: rotation median 0.0280 deg, p95 0.0510 deg; translation median 0.693 mm, p95 1.373 mm
    for setup in common::SETUPS {
        let (rotation, translation) = errors(Method::Daniilidis, setup);
        let (r50, r95) = (quantile(&rotation, 0.5), quantile(&rotation, 0.95));
        let (t50, t95) = (quantile(&translation, 0.5), quantile(&translation, 0.95));
        println!(
            "{setup}: rotation median {r50:.4} deg p95 {r95:.4} deg; translation median {t50:.3} mm p95 {t95:.3} mm"
        );
        assert!(r50 < MEDIAN_ROTATION_DEG, "{setup}: median rotation error {r50} deg");
        assert!(r95 < P95_ROTATION_DEG, "{setup}: p95 rotation error {r95} deg");
        assert!(t50 < MEDIAN_TRANSLATION_MM, "{setup}: median translation error {t50} mm");
        assert!(t95 < P95_TRANSLATION_MM, "{setup}: p95 translation error {t95} mm");
        // the noise is really there: errors are not those of exact data
        assert!(r50 > 0.005 && t50 > 0.1, "{setup}: suspiciously small errors {r50} deg, {t50} mm");
    }
}
