//! Screw congruence and the convention / unit checks (crates/handeye/src/doctor.rs).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::doctor::{check_conventions, screw_congruence};
use handeye::geometry::Screw;
use handeye::motion::motions_from_poses;
use handeye::sim::{continuous_sequence, exact_rig, SequenceOptions};
use handeye::{Error, PairSelection, Setup};
use nalgebra::Isometry3;

fn inverted(v: &[Isometry3<f64>]) -> Vec<Isometry3<f64>> {
    v.iter().map(|t| t.inverse()).collect()
}

#[test]
fn exact_motions_are_congruent_screws_and_inverses_keep_the_invariants() {
    let rig = exact_rig(4, 10, Setup::EyeInHand);
    let m = motions_from_poses(&rig.base_t_flange, &rig.camera_t_target, Setup::EyeInHand, PairSelection::All).unwrap();
    for (angle, along) in screw_congruence(&m) {
        assert!(angle < 1e-9);
        assert!(along.is_nan() || along < 1e-9);
    }
    let t = rig.base_t_flange[1];
    let (s, si) = (Screw::from_isometry(&t), Screw::from_isometry(&t.inverse()));
    let (a, d, ai, di) = (s.angle, s.translation_along_axis, si.angle, si.translation_along_axis);
    assert!((a - ai).abs() < 1e-12 && (d - di).abs() < 1e-12, "an inverse is the same screw run backwards");
}

#[test]
fn conventions_pass_on_correct_data_and_fail_on_inverted_or_mixed_units() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        let s =
            continuous_sequence(6, setup, &SequenceOptions { frames: 50, outlier_fraction: 0.1, ..Default::default() });
        let (r, c) = (&s.rig.base_t_flange, &s.rig.camera_t_target);
        check_conventions(r, c, setup).unwrap();
        for (robot, camera) in [(r.clone(), inverted(c)), (inverted(r), c.clone())] {
            let err = check_conventions(&robot, &camera, setup).unwrap_err();
            assert!(
                matches!(err, Error::InvalidInput { .. }) && err.to_string().contains("stated convention"),
                "{err}"
            );
        }
        let mut mm = c.clone();
        for t in &mut mm {
            t.translation.vector *= 1000.0;
        }
        let err = check_conventions(r, &mm, setup).expect_err(&format!("{setup:?}"));
        assert!(err.to_string().contains("millimetres"), "{err}");
    }
}

#[test]
fn too_little_data_is_not_judged() {
    let rig = exact_rig(1, 3, Setup::EyeInHand);
    check_conventions(&rig.base_t_flange, &inverted(&rig.camera_t_target), Setup::EyeInHand).unwrap();
}

#[test]
fn a_wrong_target_size_is_caught_and_a_right_one_is_not() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        let s = continuous_sequence(9, setup, &SequenceOptions { frames: 60, ..Default::default() });
        let (r, c) = (&s.rig.base_t_flange, &s.rig.camera_t_target);
        check_conventions(r, c, setup).unwrap();
        for scale in [0.5, 1.5, 2.0] {
            let scaled: Vec<_> =
                c.iter().map(|t| Isometry3::from_parts((t.translation.vector * scale).into(), t.rotation)).collect();
            let err = check_conventions(r, &scaled, setup).expect_err(&format!("{setup:?} scale {scale}"));
            assert!(err.to_string().contains("target's size"), "{err}");
        }
    }
}

#[test]
fn a_spherical_wrist_whose_screws_have_no_pitch_is_not_called_a_unit_mix() {
    // Rotations about axes through one point (the wrist centre) have zero pitch: noise alone
    // must not be read as a unit factor between the two sides.
    use handeye::geometry::rotation::so3_exp;
    use handeye::sim::{perturb, Rng};
    let mut rng = Rng::new(2);
    let x = rng.isometry(0.1);
    let wrist = Isometry3::translation(0.5, 0.1, 0.4);
    let flange = Isometry3::translation(0.0, 0.0, 0.08);
    let target = wrist * Isometry3::translation(0.0, 0.0, 0.7);
    let mut robot = Vec::new();
    let mut camera = Vec::new();
    for _ in 0..60 {
        let m = wrist * Isometry3::from_parts(Default::default(), so3_exp(&rng.normal_vector(0.4))) * flange;
        robot.push(perturb(&m, &mut rng, 5e-4, 3e-4));
        camera.push(perturb(&(x.inverse() * m.inverse() * target), &mut rng, 2e-3, 2e-3));
    }
    check_conventions(&robot, &camera, Setup::EyeInHand).unwrap();
}

#[test]
fn random_bad_poses_are_not_read_as_a_unit_mix() {
    // A quarter of the camera poses replaced by random ones (wrong detections): they bend the
    // least-squares scale of the fallback (a factor over 30 on these seeds before the size check),
    // but the translation sizes stay those of one unit.
    use handeye::sim::Rng;
    for seed in 0..6 {
        let s = continuous_sequence(seed, Setup::EyeInHand, &SequenceOptions { frames: 40, ..Default::default() });
        let mut camera = s.rig.camera_t_target.clone();
        let mut rng = Rng::new(seed + 100);
        for k in (0..camera.len()).step_by(4) {
            camera[k] = rng.isometry(1.0);
        }
        if let Err(e) = check_conventions(&s.rig.base_t_flange, &camera, Setup::EyeInHand) {
            assert!(!e.to_string().contains("one length unit"), "seed {seed}: {e}");
        }
    }
}
