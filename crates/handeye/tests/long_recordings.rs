//! The sample of movements that keeps long recordings linear (robust/sample.rs) against the
//! exhaustive consensus over every pair: its pose verdicts within the Hoeffding bound it states
//! (docs/methods.md, "Long recordings"), and the calibration it gives against the exhaustive one.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::motion::{motions_for_pairs, motions_from_poses, Motion};
use handeye::refine::RefineOptions;
use handeye::residuals::motion_residuals;
use handeye::robust::ransac::pose_mask;
use handeye::robust::sample::{partners_for, sample_pairs};
use handeye::robust::RobustOptions;
use handeye::sim::{continuous_sequence, Sequence, SequenceOptions};
use handeye::{calibrate, CalibrateOptions, Calibration, PairSelection, Setup};
use nalgebra::{Isometry3, Matrix4};

fn sequence(seed: u64, frames: usize, outliers: f64) -> Sequence {
    continuous_sequence(
        seed,
        Setup::EyeInHand,
        &SequenceOptions { frames, outlier_fraction: outliers, ..Default::default() },
    )
}

fn matrices(ts: &[Isometry3<f64>]) -> Vec<Matrix4<f64>> {
    ts.iter().map(|t| t.to_homogeneous()).collect()
}

fn run(s: &Sequence, max_motions: Option<usize>, refine: bool) -> Calibration {
    let opts = CalibrateOptions {
        robust: Some(RobustOptions { max_motions, ..RobustOptions::default() }),
        refine: refine.then(RefineOptions::default),
        ..CalibrateOptions::plain(handeye::Method::Daniilidis)
    };
    calibrate(&matrices(&s.rig.base_t_flange), &matrices(&s.rig.camera_t_target), s.rig.setup, &opts).unwrap()
}

/// Per movement: disagrees with `x` beyond the thresholds (radians, metres).
fn disagreeing(motions: &[Motion], x: &Isometry3<f64>, rot: f64, trans: f64) -> Vec<bool> {
    let r = motion_residuals(motions, x);
    r.rotation.iter().zip(&r.translation).map(|(a, t)| *a > rot || *t > trans).collect()
}

/// Per pose: (disagreeing movements, movements).
fn counts(motions: &[Motion], bad: &[bool], n: usize) -> Vec<(usize, usize)> {
    let mut c = vec![(0, 0); n];
    for (m, &b) in motions.iter().zip(bad) {
        for p in [m.from, m.to] {
            c[p].0 += usize::from(b);
            c[p].1 += 1;
        }
    }
    c
}

#[test]
fn sampled_pose_verdicts_agree_with_every_pair_outside_the_hoeffding_band() {
    // The stated guarantee: a pose whose share of disagreeing movements among all its n - 1
    // movements is at least EPS from 1/2 gets the same majority verdict from its m sampled
    // movements except with probability 2 exp(-2 m EPS^2).
    const EPS: f64 = 0.25;
    const PARTNERS: usize = 48;
    let n = 700;
    let s = sequence(5, n, 0.2);
    let (robot, camera) = (&s.rig.base_t_flange, &s.rig.camera_t_target);
    let all = motions_from_poses(robot, camera, Setup::EyeInHand, PairSelection::All).unwrap();
    // X and thresholds as the exhaustive pipeline finds them.
    let exhaustive = run(&s, None, false);
    let found = exhaustive.robust.as_ref().unwrap().ransac.as_ref().unwrap();
    let (x, rot, trans) = (exhaustive.x, found.rotation_threshold, found.translation_threshold);
    let full = counts(&all, &disagreeing(&all, &x, rot, trans), n);
    let outside: Vec<bool> = full.iter().map(|&(b, t)| (b as f64 / t as f64 - 0.5).abs() >= EPS).collect();
    // Not vacuous: nearly every pose is clearly good (its bad share is the 20% of bad partners) or
    // clearly bad.
    assert!(outside.iter().filter(|&&o| o).count() >= n * 95 / 100);
    for seed in 0..3 {
        let sampled = motions_for_pairs(robot, camera, Setup::EyeInHand, &sample_pairs(n, PARTNERS, seed)).unwrap();
        let bad = disagreeing(&sampled, &x, rot, trans);
        let verdicts = pose_mask(&sampled, &bad.iter().map(|b| !b).collect::<Vec<_>>());
        let part = counts(&sampled, &bad, n);
        for i in (0..n).filter(|&i| outside[i]) {
            let truth = 2 * full[i].0 <= full[i].1;
            assert_eq!(verdicts[i], truth, "seed {seed} pose {i}: {:?} of all, {:?} sampled", full[i], part[i]);
        }
        // The bound, summed over the poses outside the band: the expected number of disagreements.
        let expected: f64 =
            (0..n).filter(|&i| outside[i]).map(|i| 2.0 * (-2.0 * part[i].1 as f64 * EPS * EPS).exp()).sum();
        assert!(expected < 0.05, "the bound is too loose to test: {expected}");
        // Each pose judged on at least its own draws.
        assert!(part.iter().all(|&(_, m)| m >= PARTNERS));
    }
}

#[test]
fn the_sampled_pipeline_matches_the_exhaustive_one() {
    let n = 600;
    for (seed, fraction) in [(11, 0.2), (12, 0.0)] {
        let s = sequence(seed, n, fraction);
        let budget = Some(32 * n);
        assert_eq!(partners_for(n, budget), Some(32));
        let (exhaustive, sampled) = (run(&s, None, true), run(&s, budget, true));
        let (er, sr) = (exhaustive.robust.as_ref().unwrap(), sampled.robust.as_ref().unwrap());
        assert_eq!((er.partners, er.formed), (None, n * (n - 1) / 2));
        assert_eq!(sr.partners, Some(32));
        assert!(sr.formed <= 32 * n && sr.formed > 30 * n, "{}", sr.formed);
        assert_eq!(sampled.motions.len(), sr.formed);
        // The same poses kept, so the refinement over them gives the same X (to its tolerance).
        assert_eq!(sr.pose_inliers, er.pose_inliers, "seed {seed}");
        let refinement = exhaustive.refinement.as_ref().unwrap();
        let (sigma_r, sigma_t) = (refinement.worst_rotation().0, refinement.worst_translation().0);
        let d = exhaustive.x.inverse() * sampled.x;
        assert!(d.rotation.angle() < 0.01 * sigma_r, "{} vs sigma {sigma_r}", d.rotation.angle());
        assert!(d.translation.vector.norm() < 0.01 * sigma_t);
        // The closed form of the final solve on the sampled movements: within one sigma.
        let (exhaustive, sampled) = (run(&s, None, false), run(&s, budget, false));
        let d = exhaustive.x.inverse() * sampled.x;
        assert!(d.rotation.angle() < sigma_r && d.translation.vector.norm() < sigma_t, "seed {seed}: {d}");
    }
}

#[test]
fn short_recordings_form_every_pair_as_before() {
    // Under the default budget nothing changes: every pair, the exhaustive consensus.
    let s = sequence(3, 200, 0.2);
    let default = run(&s, RobustOptions::default().max_motions, false);
    let every = run(&s, None, false);
    assert_eq!(default.robust.as_ref().unwrap().partners, None);
    assert_eq!(default.motions, every.motions);
    assert_eq!(default.x, every.x);
}
