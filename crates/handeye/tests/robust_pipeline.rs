//! The robust pipeline through `calibrate` (seed 001: pre-selection, pair selection, RANSAC, final
//! solve) on the simulated continuous sequences of `sim.rs`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::robust::ransac::RansacOptions;
use handeye::robust::{PairCount, Refit, RobustOptions};
use handeye::sim::{continuous_sequence, exact_rig, Sequence, SequenceOptions};
use handeye::{calibrate, solve_axxb, CalibrateOptions, Calibration, Error, Method, PairSelection, Setup};
use nalgebra::{Isometry3, Matrix4};

fn matrices(ts: &[Isometry3<f64>]) -> Vec<Matrix4<f64>> {
    ts.iter().map(|t| t.to_homogeneous()).collect()
}

fn sequence(seed: u64, frames: usize, outliers: f64, setup: Setup) -> Sequence {
    continuous_sequence(seed, setup, &SequenceOptions { frames, outlier_fraction: outliers, ..Default::default() })
}

fn run(s: &Sequence, method: Method, robust: Option<RobustOptions>) -> Calibration {
    let opts = CalibrateOptions { method, robust, ..CalibrateOptions::plain(handeye::Method::Daniilidis) };
    calibrate(&matrices(&s.rig.base_t_flange), &matrices(&s.rig.camera_t_target), s.rig.setup, &opts).unwrap()
}

/// (rotation deg, translation mm) of `x` against the truth.
fn error(x: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    let d = truth.inverse() * x;
    (d.rotation.angle().to_degrees(), d.translation.vector.norm() * 1e3)
}

#[test]
fn robust_finds_every_bad_pose_and_recovers_x() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        for (seed, fraction) in [(1, 0.2), (2, 0.4)] {
            let s = sequence(seed, 80, fraction, setup);
            let cal = run(&s, Method::Daniilidis, Some(RobustOptions::default()));
            let report = cal.robust.as_ref().unwrap();
            let flagged: Vec<bool> = report.pose_inliers.iter().map(|ok| !ok).collect();
            assert_eq!(flagged, s.outliers, "{setup:?} seed {seed}: the bad poses, exactly");
            let (rot, trans) = error(&cal.x, &s.rig.x);
            let plain = run(&s, Method::Daniilidis, None);
            let (plain_rot, plain_trans) = error(&plain.x, &s.rig.x);
            assert!(rot < 0.1 && trans < 2.0, "{setup:?} seed {seed}: {rot} deg {trans} mm");
            assert!(
                rot < plain_rot / 3.0 && trans < plain_trans,
                "robust {rot}/{trans} vs plain {plain_rot}/{plain_trans}"
            );
            // The final solve used exactly the movements between good poses.
            let good = s.outliers.iter().filter(|&&b| !b).count();
            assert_eq!(report.used, good * (good - 1) / 2);
            assert_eq!(report.motion_inliers.len(), cal.motions.len());
        }
    }
}

#[test]
fn robust_equals_the_plain_solve_on_clean_data() {
    // No outliers: every pose is judged good, so the consensus refit is the plain solve on every
    // movement: the robust pipeline costs no accuracy where it is not needed.
    for seed in 0..4 {
        let s = sequence(seed, 60, 0.0, Setup::EyeInHand);
        let robust = run(&s, Method::Daniilidis, Some(RobustOptions::default()));
        let plain = run(&s, Method::Daniilidis, None);
        assert!(robust.robust.as_ref().unwrap().pose_inliers.iter().all(|&ok| ok));
        assert!((robust.x.to_homogeneous() - plain.x.to_homogeneous()).norm() < 1e-12);
    }
}

#[test]
fn robust_is_deterministic_and_its_verdict_does_not_hang_on_the_seed() {
    let s = sequence(5, 60, 0.3, Setup::EyeInHand);
    let a = run(&s, Method::Daniilidis, Some(RobustOptions::default()));
    let b = run(&s, Method::Daniilidis, Some(RobustOptions::default()));
    assert_eq!(a.x, b.x);
    assert_eq!(a.robust, b.robust);
    // Another seed draws other samples, but the verdict does not hang on them.
    for seed in [1, 99, 12345] {
        let mut other = RobustOptions::default();
        other.ransac_options.seed = seed;
        let c = run(&s, Method::Daniilidis, Some(other));
        assert_eq!(a.robust.as_ref().unwrap().pose_inliers, c.robust.unwrap().pose_inliers, "seed {seed}");
    }
}

#[test]
fn selection_reports_conditioning_and_uses_the_angle_range() {
    let s = sequence(7, 60, 0.0, Setup::EyeInHand);
    let cal = run(&s, Method::Daniilidis, Some(RobustOptions { ransac: false, ..RobustOptions::default() }));
    let r = cal.robust.unwrap();
    // Exhaustive while the candidates are no more than every pair of DEFAULT_EXHAUSTIVE_FRAMES.
    let frames = handeye::robust::pipeline::DEFAULT_EXHAUSTIVE_FRAMES;
    assert_eq!(r.exhaustive, r.candidates <= frames * (frames - 1) / 2, "{} candidates", r.candidates);
    assert_eq!(r.formed, 60 * 59 / 2);
    assert!(r.candidates < r.formed && r.candidates > 0);
    assert!(r.selection.condition_after <= r.selection.condition_before + 1e-12);
    assert!(r.ransac.is_none() && r.refit == Refit::Selected);
    assert_eq!(r.used, r.selection.motions.len());
    for &k in &r.selection.motions {
        let angle = cal.motions[k].b.rotation.angle();
        assert!((r.angle_range.0..=r.angle_range.1).contains(&angle));
    }
    // A count of pairs, and a fraction.
    let count =
        run(&s, Method::Daniilidis, Some(RobustOptions { pair_count: PairCount::Count(40), ..Default::default() }));
    assert_eq!(count.robust.unwrap().selection.pairs.len(), 40);
    let fraction = RobustOptions { pair_count: PairCount::Fraction(1e-4), max_pairs: None, ..Default::default() };
    let r = run(&s, Method::Daniilidis, Some(fraction)).robust.unwrap();
    assert_eq!(r.selection.pairs.len(), handeye::robust::selection::count_for_fraction(r.candidates, 1e-4));
}

#[test]
fn long_recordings_use_the_scalable_selection() {
    let s = sequence(11, 400, 0.2, Setup::EyeInHand);
    let cal = run(&s, Method::Daniilidis, Some(RobustOptions::default()));
    let r = cal.robust.as_ref().unwrap();
    assert!(!r.exhaustive, "400 frames is above the exhaustive limit");
    let flagged: Vec<bool> = r.pose_inliers.iter().map(|ok| !ok).collect();
    assert_eq!(flagged, s.outliers);
    let (rot, trans) = error(&cal.x, &s.rig.x);
    assert!(rot < 0.05 && trans < 1.0, "{rot} deg {trans} mm");
}

#[test]
fn the_paper_refit_and_other_inner_solvers_work_too() {
    let s = sequence(3, 70, 0.3, Setup::EyeToHand);
    for method in [Method::Daniilidis, Method::Zhang, Method::ParkMartin, Method::TsaiLenz, Method::Andreff] {
        for refit in [Refit::Consensus, Refit::Selected] {
            let cal = run(&s, method, Some(RobustOptions { refit, ..RobustOptions::default() }));
            let (rot, trans) = error(&cal.x, &s.rig.x);
            assert!(rot < 0.2 && trans < 3.0, "{method} {refit:?}: {rot} deg {trans} mm");
            assert_eq!(cal.method, method);
        }
    }
}

#[test]
fn robust_refuses_solvers_it_cannot_use_and_bad_settings() {
    let s = sequence(3, 20, 0.0, Setup::EyeInHand);
    let (robot, camera) = (matrices(&s.rig.base_t_flange), matrices(&s.rig.camera_t_target));
    for method in [Method::Shah, Method::Li, Method::AndreffScale] {
        let opts = CalibrateOptions {
            method,
            robust: Some(RobustOptions::default()),
            ..CalibrateOptions::plain(handeye::Method::Daniilidis)
        };
        let err = calibrate(&robot, &camera, Setup::EyeInHand, &opts).unwrap_err();
        assert!(matches!(err, Error::InvalidInput { .. }) && err.to_string().contains("inner"), "{err}");
    }
    let bad_settings = [
        RobustOptions { min_angle: 1.0, max_angle: 0.5, ..Default::default() },
        RobustOptions { min_angle: f64::NAN, ..Default::default() },
        RobustOptions { pair_count: PairCount::Count(0), ..Default::default() },
        RobustOptions { pair_count: PairCount::Fraction(1.5), ..Default::default() },
    ];
    for robust in bad_settings {
        let opts =
            CalibrateOptions { robust: Some(robust.clone()), ..CalibrateOptions::plain(handeye::Method::Daniilidis) };
        let err = calibrate(&robot, &camera, Setup::EyeInHand, &opts).unwrap_err();
        assert!(matches!(err, Error::InvalidInput { .. }), "{robust:?}: {err}");
    }
    // A given bound or threshold must be usable; None (not 0) means "no bound" / "from the data".
    let with_ransac = |f: &dyn Fn(&mut RansacOptions)| {
        let mut o = RobustOptions::default();
        f(&mut o.ransac_options);
        o
    };
    let bad_limits = [
        ("max_pairs", RobustOptions { max_pairs: Some(0), ..Default::default() }),
        ("ransac_options.rotation_threshold", with_ransac(&|r| r.rotation_threshold = Some(0.0))),
        ("ransac_options.rotation_threshold", with_ransac(&|r| r.rotation_threshold = Some(f64::NAN))),
        ("ransac_options.translation_threshold", with_ransac(&|r| r.translation_threshold = Some(-1e-3))),
        ("ransac_options.translation_threshold", with_ransac(&|r| r.translation_threshold = Some(f64::INFINITY))),
    ];
    for (name, robust) in bad_limits {
        let opts =
            CalibrateOptions { robust: Some(robust.clone()), ..CalibrateOptions::plain(handeye::Method::Daniilidis) };
        match calibrate(&robot, &camera, Setup::EyeInHand, &opts) {
            Err(Error::InvalidInput { location, .. }) => assert_eq!(location.argument, name, "{robust:?}"),
            other => panic!("{robust:?}: {other:?}"),
        }
    }
    let mut ransac_bad = RobustOptions::default();
    ransac_bad.ransac_options.probability = 1.0;
    let opts = CalibrateOptions { robust: Some(ransac_bad), ..CalibrateOptions::plain(handeye::Method::Daniilidis) };
    assert!(calibrate(&robot, &camera, Setup::EyeInHand, &opts).is_err());
}

#[test]
fn small_and_narrow_data_still_calibrate() {
    // Three poses: two movements, RANSAC has nothing to reject but must not fail.
    let rig = exact_rig(4, 3, Setup::EyeInHand);
    let opts = CalibrateOptions {
        robust: Some(RobustOptions::default()),
        ..CalibrateOptions::plain(handeye::Method::Daniilidis)
    };
    let cal = calibrate(&matrices(&rig.base_t_flange), &matrices(&rig.camera_t_target), rig.setup, &opts).unwrap();
    assert!((cal.x.to_homogeneous() - rig.x.to_homogeneous()).norm() < 1e-9);
    // Consecutive pairs of a smooth sequence rotate by under 10 deg: the pre-selection relaxes.
    let s = sequence(9, 30, 0.0, Setup::EyeInHand);
    let opts = CalibrateOptions {
        pairs: PairSelection::Consecutive,
        robust: Some(RobustOptions { ransac: false, ..RobustOptions::default() }),
        ..CalibrateOptions::plain(handeye::Method::Daniilidis)
    };
    let cal =
        calibrate(&matrices(&s.rig.base_t_flange), &matrices(&s.rig.camera_t_target), s.rig.setup, &opts).unwrap();
    let r = cal.robust.unwrap();
    assert!(r.angle_range.0 < 2f64.to_radians(), "relaxed to 1 deg: {:?}", r.angle_range);
}

#[test]
fn robust_on_motions_given_directly() {
    let s = sequence(12, 40, 0.0, Setup::EyeInHand);
    let m = handeye::motion::motions_from_poses(
        &s.rig.base_t_flange,
        &s.rig.camera_t_target,
        Setup::EyeInHand,
        PairSelection::All,
    )
    .unwrap();
    // Spoil every fifth motion's robot side.
    let a: Vec<Matrix4<f64>> = m
        .iter()
        .enumerate()
        .map(|(k, mo)| {
            let mut t = mo.a;
            if k % 5 == 0 {
                t.translation.vector.x += 0.05;
            }
            t.to_homogeneous()
        })
        .collect();
    let b: Vec<Matrix4<f64>> = m.iter().map(|mo| mo.b.to_homogeneous()).collect();
    let opts = CalibrateOptions {
        robust: Some(RobustOptions::default()),
        ..CalibrateOptions::plain(handeye::Method::Daniilidis)
    };
    let cal = solve_axxb(&a, &b, &opts).unwrap();
    let r = cal.robust.as_ref().unwrap();
    // Every spoiled motion is caught; of the good ones, only the noise's far tail may be lost.
    let good_rejected = r.motion_inliers.iter().enumerate().filter(|&(k, &ok)| k % 5 != 0 && !ok).count();
    assert!(r.motion_inliers.iter().enumerate().all(|(k, &ok)| k % 5 != 0 || !ok));
    assert!(good_rejected * 50 <= r.motion_inliers.len(), "{good_rejected} good motions rejected");
    assert_eq!(r.pose_inliers, r.motion_inliers, "given motions: one 'pose' per motion");
    let plain = solve_axxb(&a, &b, &CalibrateOptions::plain(handeye::Method::Daniilidis)).unwrap();
    let clean: Vec<usize> = (0..m.len()).filter(|k| k % 5 != 0).collect();
    let oracle = solve_axxb(
        &clean.iter().map(|&k| a[k]).collect::<Vec<_>>(),
        &clean.iter().map(|&k| b[k]).collect::<Vec<_>>(),
        &CalibrateOptions::plain(handeye::Method::Daniilidis),
    )
    .unwrap();
    // As good as the solve on exactly the clean motions, and much better than on all of them.
    let (rot, trans) = error(&cal.x, &s.rig.x);
    let (oracle_rot, oracle_trans) = error(&oracle.x, &s.rig.x);
    let (plain_rot, _) = error(&plain.x, &s.rig.x);
    assert!(rot < 1.2 * oracle_rot + 0.01 && trans < 1.2 * oracle_trans + 0.2, "{rot} deg {trans} mm");
    assert!(rot < plain_rot / 2.0, "{rot} vs plain {plain_rot}");
}
