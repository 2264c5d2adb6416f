//! The refinement's error bars where its noise model is wrong (issue 18): Monte Carlo on rigs
//! whose camera noise the model cannot describe.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::x_error;

use handeye::motion::robot_world_pairs;
use handeye::refine::{mean_y, refine, RefineOptions};
use handeye::sim::{exact_rig, Rng};
use handeye::Setup;
use nalgebra::{Isometry3, UnitQuaternion};

/// Per component of X, over `trials` noise draws: the reported sigma (RMS over draws) over the
/// RMS error, and the same for the model's covariance alone (the reported one without the
/// misfit widening).
fn ratios_on(
    rig: &handeye::sim::Rig,
    seed: u64,
    trials: usize,
    noisy: impl Fn(usize, &Isometry3<f64>, &mut Rng) -> Isometry3<f64>,
) -> ([f64; 6], [f64; 6]) {
    let truth = robot_world_pairs(&rig.base_t_flange, &rig.camera_t_target, Setup::EyeInHand);
    let y = mean_y(&truth, &rig.x);
    let mut rng = Rng::new(seed + 1);
    let (mut err2, mut rep, mut model) = ([0.0; 6], [0.0; 6], [0.0; 6]);
    for _ in 0..trials {
        let camera: Vec<_> = rig.camera_t_target.iter().enumerate().map(|(i, c)| noisy(i, c, &mut rng)).collect();
        let p = robot_world_pairs(&rig.base_t_flange, &camera, Setup::EyeInHand);
        let r = refine(&p, Setup::EyeInHand, &rig.x, &y, &RefineOptions::default()).unwrap();
        let e = x_error(&rig.x, &r.x);
        let c = r.covariance_x();
        for k in 0..6 {
            err2[k] += e[k] * e[k];
            rep[k] += c[(k, k)];
            model[k] += c[(k, k)] / r.misfit[k / 3].powi(2);
        }
    }
    let f = |v: [f64; 6]| std::array::from_fn(|k| (v[k] / err2[k]).sqrt());
    (f(rep), f(model))
}

#[test]
fn error_bars_hold_when_the_informative_poses_are_the_noisy_ones() {
    // 24 poses within about 10 deg of one orientation and 6 turned a radian from it, which carry
    // most of the rotation information, and three times noisier (oblique views of the target):
    // one noise level for all poses, as the model assumes, puts too little weight on what
    // X's sigma depends on. The model alone is overconfident by about 2x (measured 0.53-0.59);
    // widened by the cluster-robust covariance it must hold (measured 0.87-0.92).
    let (near, far) = (24, 6);
    let rig = narrow_rig(9, near, far);
    let noisy = |i: usize, c: &Isometry3<f64>, rng: &mut Rng| {
        let s = if i >= near { 3.0 } else { 1.0 };
        handeye::sim::perturb(c, rng, 1e-3 * s, 1e-3 * s)
    };
    let (reported, model) = ratios_on(&rig, 9, 300, noisy);
    assert!(model.iter().all(|&r| r < 0.7), "the model alone should be overconfident here: {model:?}");
    assert!(reported.iter().all(|r| (0.8..=1.25).contains(r)), "reported sigma over the spread: {reported:?}");
}

#[test]
fn nothing_is_widened_when_the_model_is_right() {
    let rig = exact_rig(3, 20, Setup::EyeInHand);
    let (reported, model) = ratios_on(&rig, 3, 200, |_, c, rng| handeye::sim::perturb(c, rng, 1e-3, 1e-3));
    for k in 0..6 {
        assert!((0.8..=1.25).contains(&reported[k]), "{reported:?}");
        // The widening only triggers on noise in the sandwich: a few percent at most.
        assert!(reported[k] / model[k] < 1.1, "widened by {} where the model is right", reported[k] / model[k]);
    }
}

/// `near` poses within about 10 deg of one orientation and `far` poses turned 60 deg from it
/// about different axes, eye-in-hand: the far poses carry most of the rotation information.
fn narrow_rig(seed: u64, near: usize, far: usize) -> handeye::sim::Rig {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.1);
    let fixed = rng.isometry(0.5);
    let base = rng.isometry(0.3);
    let mut poses = Vec::new();
    for k in 0..near + far {
        let turn = if k < near { rng.normal_vector(0.1) } else { rng.normal_vector(1.0).normalize() * 1.0 };
        let rot = UnitQuaternion::from_scaled_axis(turn);
        poses.push(Isometry3::from_parts(
            (base.translation.vector + rng.normal_vector(0.1)).into(),
            base.rotation * rot,
        ));
    }
    let camera = poses.iter().map(|b| x.inverse() * b.inverse() * fixed).collect();
    handeye::sim::Rig { setup: Setup::EyeInHand, x, base_t_flange: poses, camera_t_target: camera }
}
