//! The continuous, endoscope-like sequences of sim.rs: seeded, smooth, outliers where the
//! direction of motion turns, camera poses consistent with the true X.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{frobenius, rotation_error_deg};
use handeye::geometry::quat::angle_between;
use handeye::sim::{continuous_sequence, SequenceOptions};
use handeye::{calibrate, CalibrateOptions, PairSelection, Setup};

#[test]
fn the_same_seed_gives_the_same_sequence_and_another_seed_another() {
    let o = SequenceOptions { outlier_fraction: 0.2, ..SequenceOptions::default() };
    let a = continuous_sequence(3, Setup::EyeInHand, &o);
    let b = continuous_sequence(3, Setup::EyeInHand, &o);
    let c = continuous_sequence(4, Setup::EyeInHand, &o);
    assert_eq!(a.outliers, b.outliers);
    assert!(a.rig.base_t_flange.iter().zip(&b.rig.base_t_flange).all(|(p, q)| frobenius(p, q) == 0.0));
    assert!(frobenius(&a.rig.x, &c.rig.x) > 1e-3);
}

#[test]
fn neighbouring_frames_differ_by_small_rotations() {
    let o = SequenceOptions { frames: 200, ..SequenceOptions::default() };
    let s = continuous_sequence(1, Setup::EyeInHand, &o);
    let mut steps: Vec<f64> = s
        .rig
        .base_t_flange
        .windows(2)
        .map(|w| angle_between(w[0].rotation.quaternion(), w[1].rotation.quaternion()))
        .collect();
    steps.sort_by(f64::total_cmp);
    let median = steps[steps.len() / 2];
    assert!(median > 0.3 * o.step_rotation && median < 2.0 * o.step_rotation, "median step {median}");
}

#[test]
fn outliers_are_the_requested_fraction_and_carry_the_error() {
    for (setup, fraction) in [(Setup::EyeInHand, 0.2), (Setup::EyeToHand, 0.4)] {
        let o = SequenceOptions { frames: 100, outlier_fraction: fraction, ..SequenceOptions::default() };
        let s = continuous_sequence(7, setup, &o);
        assert_eq!(s.outliers.iter().filter(|&&b| b).count(), (fraction * 100.0) as usize);
        // The closure with the true X holds to the noise at clean frames and is off at outliers.
        let fixed = |i: usize| match setup {
            Setup::EyeInHand => s.rig.base_t_flange[i] * s.rig.x * s.rig.camera_t_target[i],
            Setup::EyeToHand => s.rig.base_t_flange[i].inverse() * s.rig.x * s.rig.camera_t_target[i],
        };
        let clean: Vec<usize> = (0..100).filter(|&i| !s.outliers[i]).collect();
        let reference = fixed(clean[0]);
        for i in 0..100 {
            let err = rotation_error_deg(&fixed(i), &reference);
            if s.outliers[i] {
                assert!(err > 1.0, "outlier frame {i}: closure off by only {err} deg");
            } else {
                assert!(err < 0.5, "clean frame {i}: closure off by {err} deg");
            }
        }
    }
}

#[test]
fn temporal_order_is_worse_than_all_pairs_on_a_clean_sequence() {
    // Seed 001's observation behind pair selection: consecutive (temporal-order) motions have
    // small rotations about similar axes, so the calibration from them is poor.
    let o = SequenceOptions { frames: 60, ..SequenceOptions::default() };
    let mut worse = 0;
    for seed in 0..10 {
        let s = continuous_sequence(seed, Setup::EyeInHand, &o);
        let robot: Vec<_> = s.rig.base_t_flange.iter().map(|t| t.to_homogeneous()).collect();
        let camera: Vec<_> = s.rig.camera_t_target.iter().map(|t| t.to_homogeneous()).collect();
        let err = |pairs| {
            let opts = CalibrateOptions { pairs, ..CalibrateOptions::plain(handeye::Method::Daniilidis) };
            match calibrate(&robot, &camera, Setup::EyeInHand, &opts) {
                Ok(c) => (c.x.translation.vector - s.rig.x.translation.vector).norm(),
                Err(_) => f64::INFINITY, // degenerate: even worse
            }
        };
        if err(PairSelection::Consecutive) > err(PairSelection::All) {
            worse += 1;
        }
    }
    assert!(worse >= 8, "temporal order worse in only {worse} of 10 sequences");
}
