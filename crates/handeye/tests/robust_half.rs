//! Half the poses bad and more (issue 16): the pose verdict of the robust pipeline counts only
//! the partners judged good, so it tells good poses from bad ones when the bad are the majority
//! (the plain majority over all partners loses every good pose at 50%). Seeded.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::motion::{motions_from_poses, Motion};
use handeye::refine::RefineOptions;
use handeye::rng::Rng;
use handeye::robust::ransac::{pose_mask, pose_verdict};
use handeye::robust::RobustOptions;
use handeye::sim::{continuous_sequence, Sequence, SequenceOptions};
use handeye::{calibrate, CalibrateOptions, Calibration, PairSelection, Setup};
use nalgebra::{Isometry3, Matrix4};

fn matrices(ts: &[Isometry3<f64>]) -> Vec<Matrix4<f64>> {
    ts.iter().map(|t| t.to_homogeneous()).collect()
}

fn sequence(seed: u64, frames: usize, outliers: f64, setup: Setup) -> Sequence {
    continuous_sequence(seed, setup, &SequenceOptions { frames, outlier_fraction: outliers, ..Default::default() })
}

fn run(robot: &[Isometry3<f64>], camera: &[Isometry3<f64>], setup: Setup, refine: bool) -> Calibration {
    let opts = CalibrateOptions {
        robust: Some(RobustOptions::default()),
        refine: refine.then(RefineOptions::default),
        ..CalibrateOptions::default()
    };
    calibrate(&matrices(robot), &matrices(camera), setup, &opts).unwrap()
}

/// The same call on the truly good poses only: what perfect outlier handling achieves.
fn oracle(
    robot: &[Isometry3<f64>],
    camera: &[Isometry3<f64>],
    bad: &[bool],
    setup: Setup,
    refine: bool,
) -> Calibration {
    let keep = |v: &[Isometry3<f64>]| v.iter().zip(bad).filter(|(_, &b)| !b).map(|(p, _)| *p).collect::<Vec<_>>();
    run(&keep(robot), &keep(camera), setup, refine)
}

/// (rotation deg, translation mm) of `x` against the truth.
fn error(x: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    let d = truth.inverse() * x;
    (d.rotation.angle().to_degrees(), d.translation.vector.norm() * 1e3)
}

/// Every pair of `n` poses, consistent exactly when both poses are good.
fn movements(good: &[bool]) -> (Vec<Motion>, Vec<bool>) {
    let id = Isometry3::identity();
    let mut motions = Vec::new();
    let mut ok = Vec::new();
    for i in 0..good.len() {
        for j in i + 1..good.len() {
            motions.push(Motion { a: id, b: id, from: i, to: j });
            ok.push(good[i] && good[j]);
        }
    }
    (motions, ok)
}

#[test]
fn the_verdict_keeps_the_good_poses_when_they_are_the_minority() {
    for (n, bad) in [(10, 5), (30, 15), (30, 18), (20, 14)] {
        let good: Vec<bool> = (0..n).map(|i| i >= bad).collect();
        let (motions, ok) = movements(&good);
        assert_eq!(pose_verdict(&motions, &ok), good, "{bad} of {n} bad");
        // The plain majority over all partners loses every good pose here.
        assert!(pose_mask(&motions, &ok).iter().all(|&g| !g), "{bad} of {n} bad: majority rule");
    }
    // Few bad poses: the same verdict as the majority rule.
    let good: Vec<bool> = (0..20).map(|i| i % 5 != 0).collect();
    let (motions, ok) = movements(&good);
    assert_eq!(pose_verdict(&motions, &ok), good);
    assert_eq!(pose_mask(&motions, &ok), good);
    // A good pose that disagrees with most good partners (the noise's tail) is set aside; one that
    // disagrees with a few stays.
    let mut ok = ok;
    for (k, m) in motions.iter().enumerate() {
        if (m.from == 1 && m.to < 12) || (m.from == 2 && m.to < 5) {
            ok[k] = false;
        }
    }
    let verdict = pose_verdict(&motions, &ok);
    assert!(!verdict[1] && verdict[2], "{verdict:?}");
    // Nothing agrees: nothing is kept.
    assert!(pose_verdict(&motions, &vec![false; motions.len()]).iter().all(|&g| !g));
}

#[test]
fn half_the_poses_bad_are_found_and_cost_no_more_than_losing_them() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        for seed in [3, 4] {
            let s = sequence(seed, 80, 0.5, setup);
            let (robot, camera) = (&s.rig.base_t_flange, &s.rig.camera_t_target);
            let cal = run(robot, camera, setup, false);
            let flagged: Vec<bool> = cal.robust.as_ref().unwrap().pose_inliers.iter().map(|ok| !ok).collect();
            assert_eq!(flagged, s.outliers, "{setup:?} seed {seed}: the bad poses, exactly");
            // With the bad poses found exactly, the answer is the oracle's.
            let best = oracle(robot, camera, &s.outliers, setup, false);
            let ((rot, trans), (best_rot, best_trans)) = (error(&cal.x, &s.rig.x), error(&best.x, &s.rig.x));
            assert!(
                rot <= 1.01 * best_rot + 1e-9 && trans <= 1.01 * best_trans + 1e-9,
                "{setup:?} seed {seed}: {rot} deg {trans} mm, oracle {best_rot} deg {best_trans} mm"
            );
        }
    }
}

#[test]
fn sixty_percent_bad_poses_are_found_too() {
    for seed in [2024, 2025, 2026] {
        let s = sequence(seed, 100, 0.6, Setup::EyeInHand);
        let cal = run(&s.rig.base_t_flange, &s.rig.camera_t_target, Setup::EyeInHand, false);
        let flagged: Vec<bool> = cal.robust.as_ref().unwrap().pose_inliers.iter().map(|ok| !ok).collect();
        assert_eq!(flagged, s.outliers, "seed {seed}: the bad poses, exactly");
        let (rot, trans) = error(&cal.x, &s.rig.x);
        assert!(rot < 0.1 && trans < 2.0, "seed {seed}: {rot} deg {trans} mm");
    }
}

#[test]
fn half_the_robot_poses_replaced_by_random_ones_with_the_refinement() {
    // KinHEC's `random_pose` outliers: the measured robot pose replaced by an unrelated one.
    for seed in [7, 8] {
        let s = sequence(seed, 30, 0.0, Setup::EyeInHand);
        let mut robot = s.rig.base_t_flange.clone();
        let mut rng = Rng::new(seed + 100);
        let bad: Vec<bool> = (0..robot.len()).map(|i| i % 2 == 1).collect();
        for (pose, _) in robot.iter_mut().zip(&bad).filter(|(_, &b)| b) {
            *pose = rng.isometry(0.5);
        }
        let camera = &s.rig.camera_t_target;
        let cal = run(&robot, camera, Setup::EyeInHand, true);
        let kept: Vec<bool> = cal.pose_inliers().unwrap();
        let flagged: Vec<bool> = kept.iter().map(|ok| !ok).collect();
        assert_eq!(flagged, bad, "seed {seed}: the replaced poses, exactly");
        let best = oracle(&robot, camera, &bad, Setup::EyeInHand, true);
        let ((rot, trans), (best_rot, best_trans)) = (error(&cal.x, &s.rig.x), error(&best.x, &s.rig.x));
        assert!(
            rot <= 1.5 * best_rot + 1e-3 && trans <= 1.5 * best_trans + 1e-2,
            "seed {seed}: {rot} deg {trans} mm, oracle {best_rot} deg {best_trans} mm"
        );
        // Motions of the data as formed: every pair.
        let all = motions_from_poses(&robot, camera, Setup::EyeInHand, PairSelection::All).unwrap();
        assert_eq!(cal.motions.len(), all.len());
    }
}

/// 30 eye-in-hand poses: the first `good` from the true X with small camera noise, the rest from
/// X turned by 180 deg about the camera's z axis with large noise (a loosely consistent rival, as
/// KinHEC's planar flips are).
fn two_groups(seed: u64, good: usize) -> (Vec<Isometry3<f64>>, Vec<Isometry3<f64>>, Isometry3<f64>) {
    let s = sequence(seed, 30, 0.0, Setup::EyeInHand);
    let mut rng = Rng::new(seed + 7);
    let x = s.rig.x;
    let flip = Isometry3::from_parts(
        nalgebra::Translation3::identity(),
        nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI),
    );
    let rival = x * flip;
    let target = s.rig.base_t_flange[0] * x * s.rig.camera_t_target[0];
    let camera = (0..30)
        .map(|i| {
            let (xi, sigma) = if i < good { (x, 2e-4) } else { (rival, 0.03) };
            handeye::sim::perturb(&(xi.inverse() * s.rig.base_t_flange[i].inverse() * target), &mut rng, sigma, sigma)
        })
        .collect();
    (s.rig.base_t_flange.clone(), camera, x)
}

#[test]
fn a_loose_majority_against_a_tight_minority_is_refused_not_answered() {
    for seed in [11, 12] {
        let (robot, camera, x) = two_groups(seed, 12);
        let opts = CalibrateOptions { robust: Some(RobustOptions::default()), ..CalibrateOptions::default() };
        // The data cannot say which group is the rig: refused, naming both.
        match calibrate(&matrices(&robot), &matrices(&camera), Setup::EyeInHand, &opts) {
            Err(handeye::Error::DegenerateMotion { reason }) => {
                assert!(reason.contains("two groups of poses") && reason.contains("12 of the other 12"), "{reason}")
            }
            Ok(cal) => panic!("seed {seed}: answered, {:?} from the truth", error(&cal.x, &x)),
            Err(other) => panic!("seed {seed}: {other}"),
        }
        // With the tight group the larger one, the answer is the rig's (the rival is 180 deg off;
        // measured 0.09 deg / 2.0 mm at worst: the rival's 30 mm noise leaks in a little).
        let (robot, camera, x) = two_groups(seed, 18);
        let cal = calibrate(&matrices(&robot), &matrices(&camera), Setup::EyeInHand, &opts).unwrap();
        let (rot, trans) = error(&cal.x, &x);
        assert!(rot < 0.2 && trans < 3.0, "seed {seed}: {rot} deg {trans} mm");
    }
}
