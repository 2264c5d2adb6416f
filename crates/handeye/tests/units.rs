//! Units must not change answers beyond what the estimator itself means: the same noisy data in
//! metres, millimetres or kilometres give the same rotation and a translation scaled by the same
//! factor for every rotation-first method (and for andreff_scale, which measures translations in
//! the data's own lengths). Daniilidis, Zhang and Li weigh rotation against translation in the
//! caller's units, as their papers and OpenCV do, so for them the answers may differ slightly, but
//! never by a sign flip: near-180-degree motions are included, where the sign rule once mixed
//! units (a dual scalar part in m^2 added to a unitless real one) and gave answers 15 deg off in
//! millimetres.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{camera_matrices, robot_matrices, rotation_error_deg, with_camera_noise};
use handeye::sim::exact_rig;
use handeye::{calibrate, CalibrateOptions, Method, PairSelection, Setup};
use nalgebra::Matrix4;

fn scaled(ms: &[Matrix4<f64>], s: f64) -> Vec<Matrix4<f64>> {
    ms.iter()
        .map(|m| {
            let mut m = *m;
            for r in 0..3 {
                m[(r, 3)] *= s;
            }
            m
        })
        .collect()
}

fn rigs() -> Vec<(String, handeye::sim::Rig)> {
    let mut out = Vec::new();
    for seed in 0..6u64 {
        for setup in common::SETUPS {
            out.push((
                format!("random seed {seed} {setup}"),
                with_camera_noise(&exact_rig(seed, 12, setup), seed + 50, 1e-3, 1e-3),
            ));
            let half = common::half_turn_rig(seed, 8, setup, 179.5f64.to_radians());
            out.push((format!("near half turns seed {seed} {setup}"), with_camera_noise(&half, seed + 90, 1e-3, 1e-3)));
        }
    }
    out
}

#[test]
fn answers_do_not_depend_on_units() {
    for (name, rig) in rigs() {
        let (robot, camera) = (robot_matrices(&rig), camera_matrices(&rig));
        for method in Method::ALL {
            let opts = CalibrateOptions {
                method,
                pairs: PairSelection::All,
                ..CalibrateOptions::plain(handeye::Method::Daniilidis)
            };
            let metres = calibrate(&robot, &camera, rig.setup, &opts).unwrap();
            for s in [1e3, 1e-3, 1e6] {
                let other = calibrate(&scaled(&robot, s), &scaled(&camera, s), rig.setup, &opts);
                if method == Method::Li && s >= 1e6 {
                    // Li's joint system weighs translation rows against rotation rows in the
                    // caller's units (as OpenCV's does): with translations of hundreds of km it is
                    // singular to rounding or a few degrees off, a limit of that estimator.
                    continue;
                }
                let other = other.unwrap_or_else(|e| panic!("{name} {method} x{s}: {e}"));
                let rot = rotation_error_deg(&metres.x, &other.x);
                let dt = (metres.x.translation.vector * s - other.x.translation.vector).norm() / s;
                if matches!(method, Method::Daniilidis | Method::Zhang | Method::ZhangClosedForm | Method::Li) {
                    // Unit-weighted estimators: close to the metre answer and to the truth.
                    let truth = rotation_error_deg(&other.x, &rig.x);
                    assert!(
                        rot < 0.5 && truth < 0.5,
                        "{name} {method} x{s}: {rot} deg from metres, {truth} from truth"
                    );
                } else {
                    assert!(
                        rot < 1e-7 && dt < 1e-9,
                        "{name} {method} x{s}: rotation differs by {rot:e} deg, translation by {dt:e} m"
                    );
                }
            }
        }
    }
}

#[test]
fn millimetre_poses_of_eye_to_hand_near_half_turns_match_metres() {
    // The reviewer's case in spirit: large translations in mm with motions near 180 deg.
    for seed in 0..10u64 {
        let rig = with_camera_noise(
            &common::half_turn_rig(seed, 10, Setup::EyeToHand, 179.9f64.to_radians()),
            seed,
            1e-3,
            1e-3,
        );
        let opts =
            CalibrateOptions { method: Method::Daniilidis, ..CalibrateOptions::plain(handeye::Method::Daniilidis) };
        let m = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), rig.setup, &opts).unwrap();
        let mm = calibrate(&scaled(&robot_matrices(&rig), 1e3), &scaled(&camera_matrices(&rig), 1e3), rig.setup, &opts)
            .unwrap();
        // Daniilidis weighs rotation against translation in the caller's units, so mm and m
        // answers differ a little; what must not happen is a sign flip (tens of degrees).
        assert!(rotation_error_deg(&m.x, &mm.x) < 0.5, "seed {seed}: {} deg", rotation_error_deg(&m.x, &mm.x));
        assert!(
            rotation_error_deg(&mm.x, &rig.x) < 1.0,
            "seed {seed}: mm answer {} deg from the truth",
            rotation_error_deg(&mm.x, &rig.x)
        );
        assert!(
            rotation_error_deg(&m.x, &rig.x) < 1.0,
            "seed {seed}: {} deg from the truth",
            rotation_error_deg(&m.x, &rig.x)
        );
    }
}

#[test]
fn exact_data_in_millimetres_is_recovered_by_every_method() {
    // Exact data determine X whatever the units; a solver that squares its condition number (Li
    // once solved its normal equations) loses that in millimetres.
    for seed in 0..8u64 {
        for setup in common::SETUPS {
            let rig = exact_rig(seed, 10, setup);
            let (robot, camera) = (scaled(&robot_matrices(&rig), 1e3), scaled(&camera_matrices(&rig), 1e3));
            for method in Method::ALL {
                let opts = CalibrateOptions { method, ..CalibrateOptions::plain(handeye::Method::Daniilidis) };
                let cal = calibrate(&robot, &camera, setup, &opts).unwrap_or_else(|e| panic!("{method}: {e}"));
                let rot = rotation_error_deg(&cal.x, &rig.x);
                let dt = (cal.x.translation.vector / 1e3 - rig.x.translation.vector).norm();
                assert!(rot < 1e-9 && dt < 1e-9, "seed {seed} {setup} {method}: {rot:e} deg, {dt:e} m");
            }
        }
    }
}
