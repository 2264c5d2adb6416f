//! Maximum-likelihood refinement of X and Y over absolute poses (crates/handeye/src/refine.rs):
//! its Jacobians against finite differences, its answer on exact data, and its covariance against
//! the spread of estimates over noisy repetitions.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::x_error;

use handeye::motion::robot_world_pairs;
use handeye::motion::Motion;
use handeye::refine::{
    apply, mean_y, motion_residual_and_jacobian, refine, refine_motions, residual_and_jacobian, right_jacobian_inverse,
    robot_noise_jacobian, Loss, RefineOptions,
};
use handeye::sim::{exact_rig, perturb, Rng};
use handeye::Setup;
use nalgebra::{Isometry3, SVector, Vector3};

fn pairs(rig: &handeye::sim::Rig) -> Vec<(Isometry3<f64>, Isometry3<f64>)> {
    robot_world_pairs(&rig.base_t_flange, &rig.camera_t_target, rig.setup)
}

#[test]
fn jacobians_match_finite_differences() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        let rig = exact_rig(3, 6, setup);
        let mut rng = Rng::new(5);
        let p = pairs(&rig);
        // Away from the solution, so that the residuals (and J_r^-1) are not trivial.
        let x = perturb(&rig.x, &mut rng, 0.2, 0.05);
        let y = perturb(&mean_y(&p, &rig.x), &mut rng, 0.2, 0.05);
        for (m, c) in &p {
            let (r0, jac) = residual_and_jacobian(m, c, &x, &y);
            let h = 1e-7;
            for k in 0..12 {
                let mut d = SVector::<f64, 12>::zeros();
                d[k] = h;
                let (xp, yp) = apply(&x, &y, &d);
                let (rp, _) = residual_and_jacobian(m, c, &xp, &yp);
                d[k] = -h;
                let (xm, ym) = apply(&x, &y, &d);
                let (rm, _) = residual_and_jacobian(m, c, &xm, &ym);
                let numeric = (rp - rm) / (2.0 * h);
                let analytic = jac.column(k);
                assert!(
                    (numeric - analytic).norm() < 1e-6 * (1.0 + analytic.norm()),
                    "{setup:?} column {k}: {numeric} vs {analytic}"
                );
            }
            assert!(r0.norm() > 1e-3);
        }
    }
}

#[test]
fn inverse_right_jacobian_is_the_first_order_log() {
    let phi = Vector3::new(0.4, -0.7, 1.1);
    let d = Vector3::new(1e-6, -2e-6, 0.5e-6);
    let q = handeye::geometry::rotation::so3_exp(&phi) * handeye::geometry::rotation::so3_exp(&d);
    let got = handeye::geometry::rotation::so3_log(&q) - phi;
    assert!((got - right_jacobian_inverse(&phi) * d).norm() < 1e-11);
}

#[test]
fn exact_data_is_recovered_from_a_rough_start() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        let rig = exact_rig(8, 10, setup);
        let p = pairs(&rig);
        let mut rng = Rng::new(1);
        let x0 = perturb(&rig.x, &mut rng, 0.05, 0.02);
        let y0 = mean_y(&p, &x0);
        let r = refine(&p, setup, &x0, &y0, &RefineOptions::default()).unwrap();
        assert!((r.x.to_homogeneous() - rig.x.to_homogeneous()).norm() < 1e-8, "{setup:?}");
        assert!(r.residuals.iter().all(|&(a, t)| a < 1e-8 && t < 1e-8));
    }
}

#[test]
fn too_few_or_degenerate_poses_are_refused() {
    let rig = exact_rig(2, 2, Setup::EyeInHand);
    let p = pairs(&rig);
    assert!(refine(&p, Setup::EyeInHand, &rig.x, &mean_y(&p, &rig.x), &RefineOptions::default()).is_err());
    // All rotations about one axis: the translation of X along it is undetermined.
    let mut rng = Rng::new(4);
    let axis = Vector3::z();
    let robot: Vec<Isometry3<f64>> = (0..8)
        .map(|k| {
            Isometry3::from_parts(
                rng.normal_vector(0.3).into(),
                handeye::geometry::rotation::so3_exp(&(axis * (0.3 * k as f64))),
            )
        })
        .collect();
    let x = rng.isometry(0.1);
    let fixed = rng.isometry(0.5);
    let camera: Vec<Isometry3<f64>> = robot.iter().map(|b| x.inverse() * b.inverse() * fixed).collect();
    let p = robot_world_pairs(&robot, &camera, Setup::EyeInHand);
    let err = refine(&p, Setup::EyeInHand, &x, &mean_y(&p, &x), &RefineOptions::default()).unwrap_err();
    assert!(matches!(err, handeye::Error::DegenerateMotion { .. }), "{err}");
}

/// Refines `trials` noise draws of one rig (`draw` gives the noisy pose pairs; `each` sees every
/// refinement) and asserts that the reported sigma of every component of X (mean over draws) is
/// within 0.8-1.25 of the empirical RMS error.
fn assert_sigma_matches_spread(
    rig: &handeye::sim::Rig,
    trials: usize,
    mut draw: impl FnMut() -> PosePairs,
    mut each: impl FnMut(&handeye::refine::Refinement),
) {
    let y_true = mean_y(&pairs(rig), &rig.x);
    let mut errors = Vec::new();
    let mut predicted = SVector::<f64, 6>::zeros();
    for _ in 0..trials {
        let r = refine(&draw(), rig.setup, &rig.x, &y_true, &RefineOptions::default()).unwrap();
        errors.push(x_error(&rig.x, &r.x));
        predicted += r.covariance_x().diagonal().map(f64::sqrt);
        each(&r);
    }
    predicted /= trials as f64;
    for k in 0..6 {
        let empirical = (errors.iter().map(|e| e[k] * e[k]).sum::<f64>() / trials as f64).sqrt();
        let ratio = predicted[k] / empirical;
        assert!((0.8..=1.25).contains(&ratio), "component {k}: predicted {} empirical {empirical}", predicted[k]);
    }
}

#[test]
fn covariance_predicts_the_spread_of_repeated_estimates() {
    // One rig, many noise draws on the camera poses: the reported sigma of X against the
    // empirical standard deviation of the estimates around the truth.
    let rig = exact_rig(12, 20, Setup::EyeInHand);
    let truth_pairs = pairs(&rig);
    let mut rng = Rng::new(77);
    let draw = || truth_pairs.iter().map(|(m, c)| (*m, perturb(c, &mut rng, 1e-3, 1e-3))).collect();
    assert_sigma_matches_spread(&rig, 300, draw, |_| {});
}

/// `T (exp(phi), rho)`: a flange-frame perturbation of a robot pose.
fn right_perturbed(t: &Isometry3<f64>, phi: Vector3<f64>, rho: Vector3<f64>) -> Isometry3<f64> {
    t * Isometry3::from_parts(rho.into(), handeye::geometry::rotation::so3_exp(&phi))
}

#[test]
fn robot_noise_jacobian_matches_finite_differences() {
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        let rig = exact_rig(4, 5, setup);
        let mut rng = Rng::new(9);
        let x = perturb(&rig.x, &mut rng, 0.1, 0.03);
        let p = pairs(&rig);
        let y = perturb(&mean_y(&p, &rig.x), &mut rng, 0.1, 0.03);
        for (k, base) in rig.base_t_flange.iter().enumerate() {
            let g = robot_noise_jacobian(&p[k].0, &p[k].1, &x, &y, setup);
            let h = 1e-7;
            for col in 0..6 {
                let moved = |s: f64| {
                    let mut d = SVector::<f64, 6>::zeros();
                    d[col] = s;
                    let robot = right_perturbed(base, d.fixed_rows::<3>(0).into(), d.fixed_rows::<3>(3).into());
                    let q = robot_world_pairs(&[robot], &[rig.camera_t_target[k]], setup)[0];
                    residual_and_jacobian(&q.0, &q.1, &x, &y).0
                };
                let numeric = (moved(h) - moved(-h)) / (2.0 * h);
                assert!(
                    (numeric - g.column(col)).norm() < 1e-6 * (1.0 + numeric.norm()),
                    "{setup:?} pose {k} column {col}: {numeric} vs {}",
                    g.column(col)
                );
            }
        }
    }
}

#[test]
fn motion_jacobian_matches_finite_differences() {
    let mut rng = Rng::new(21);
    let x = rng.isometry(0.2);
    for _ in 0..5 {
        let (a, b) = (rng.isometry(0.4), rng.isometry(0.3));
        let (_, jac) = motion_residual_and_jacobian(&a, &b, &x);
        let h = 1e-7;
        for k in 0..6 {
            let moved = |s: f64| {
                let mut w = Vector3::zeros();
                let mut v = Vector3::zeros();
                if k < 3 {
                    w[k] = s;
                } else {
                    v[k - 3] = s;
                }
                let xs = Isometry3::from_parts(
                    (x.translation.vector + v).into(),
                    x.rotation * handeye::geometry::rotation::so3_exp(&w),
                );
                motion_residual_and_jacobian(&a, &b, &xs).0
            };
            let numeric = (moved(h) - moved(-h)) / (2.0 * h);
            assert!((numeric - jac.column(k)).norm() < 1e-6 * (1.0 + numeric.norm()), "column {k}");
        }
    }
}

fn motions_of(rig: &handeye::sim::Rig) -> Vec<Motion> {
    handeye::motion::motions_from_poses(
        &rig.base_t_flange,
        &rig.camera_t_target,
        rig.setup,
        handeye::PairSelection::Consecutive,
    )
    .unwrap()
}

#[test]
fn motion_refinement_recovers_exact_x_and_has_a_covariance() {
    let rig = exact_rig(6, 12, Setup::EyeInHand);
    let motions = motions_of(&rig);
    let mut rng = Rng::new(2);
    let x0 = perturb(&rig.x, &mut rng, 0.05, 0.02);
    let r = refine_motions(&motions, &x0, &RefineOptions::default()).unwrap();
    assert!((r.x.to_homogeneous() - rig.x.to_homogeneous()).norm() < 1e-8);
    assert_eq!((r.covariance.nrows(), r.covariance.ncols()), (6, 6));
    assert!(r.y.is_none());
}

/// Twenty noisy poses, pose 7 grossly wrong (5 deg, 50 mm).
type PosePairs = Vec<(Isometry3<f64>, Isometry3<f64>)>;

fn rig_with_one_bad_pose() -> (handeye::sim::Rig, PosePairs) {
    let rig = exact_rig(31, 20, Setup::EyeInHand);
    let mut rng = Rng::new(8);
    let mut p: Vec<_> = pairs(&rig).into_iter().map(|(m, c)| (m, perturb(&c, &mut rng, 1e-3, 1e-3))).collect();
    p[7].1 = perturb(&p[7].1, &mut rng, 0.09, 0.05);
    (rig, p)
}

#[test]
fn robust_losses_discount_a_gross_error() {
    let (rig, p) = rig_with_one_bad_pose();
    let y0 = mean_y(&p, &rig.x);
    let fit = |poses: &[(Isometry3<f64>, Isometry3<f64>)], loss: Loss| {
        let o = RefineOptions { loss, ..RefineOptions::default() };
        refine(poses, Setup::EyeInHand, &rig.x, &y0, &o).unwrap()
    };
    // What least squares gives without the bad pose: the answer a robust loss should approach.
    let mut clean = p.clone();
    clean.remove(7);
    let oracle = fit(&clean, Loss::Squared).x;
    let distance = |x: &Isometry3<f64>| {
        let d = oracle.inverse() * x;
        d.rotation.angle() + d.translation.vector.norm() / 0.5
    };
    let squared = fit(&p, Loss::Squared);
    assert_eq!(squared.weights[7], 1.0);
    for (loss, gain, kept) in [(Loss::Huber, 0.5, 0.2), (Loss::Cauchy, 0.1, 0.01)] {
        let r = fit(&p, loss);
        assert!(
            distance(&r.x) < gain * distance(&squared.x),
            "{loss:?}: {} from the fit without the bad pose, least squares {}",
            distance(&r.x),
            distance(&squared.x)
        );
        assert!(r.weights[7] < kept, "{loss:?} kept the bad pose at weight {}", r.weights[7]);
        assert!(r.weights.iter().enumerate().all(|(i, &w)| i == 7 || w > 0.3), "{:?}", r.weights);
    }
}

#[test]
fn stated_noise_is_checked_against_the_residuals() {
    let rig = exact_rig(12, 25, Setup::EyeToHand);
    let mut rng = Rng::new(4);
    let p: Vec<_> = pairs(&rig).into_iter().map(|(m, c)| (m, perturb(&c, &mut rng, 2e-3, 1e-3))).collect();
    let y0 = mean_y(&p, &rig.x);
    let chi2 = |noise: (f64, f64)| {
        let o = RefineOptions { camera_noise: Some(noise), robot_noise: Some((0.0, 0.0)), ..RefineOptions::default() };
        let r = refine(&p, Setup::EyeToHand, &rig.x, &y0, &o).unwrap();
        assert!(!r.noise.estimated);
        r.noise.chi2_per_dof
    };
    let right = chi2((2e-3, 1e-3));
    assert!((0.6..1.6).contains(&right), "stated = true noise: chi2/dof {right}");
    let small = chi2((2e-4, 1e-4));
    assert!(small > 50.0, "noise stated 10x too small: chi2/dof {small}");
    let est = refine(&p, Setup::EyeToHand, &rig.x, &y0, &RefineOptions::default()).unwrap();
    assert!(est.noise.estimated);
    assert!((est.noise.camera_rotation / 2e-3 - 1.0).abs() < 0.3, "{:?}", est.noise);
    assert!((est.noise.camera_translation / 1e-3 - 1.0).abs() < 0.3, "{:?}", est.noise);
}

#[test]
fn robot_rotation_noise_is_estimated_and_covered_by_the_covariance() {
    // Robot rotation noise dominant (2 mrad on the flange, camera 0.2 mrad / 0.2 mm): its lever
    // arm makes the translation residuals large and correlated with the rotation ones.
    let rig = exact_rig(17, 20, Setup::EyeInHand);
    let mut rng = Rng::new(99);
    let trials = 300;
    let draw = || {
        let robot: Vec<_> = rig
            .base_t_flange
            .iter()
            .map(|t| right_perturbed(t, rng.normal_vector(2e-3), rng.normal_vector(1e-4)))
            .collect();
        let camera: Vec<_> = rig.camera_t_target.iter().map(|c| perturb(c, &mut rng, 2e-4, 2e-4)).collect();
        robot_world_pairs(&robot, &camera, Setup::EyeInHand)
    };
    let mut robot_sigma = 0.0;
    assert_sigma_matches_spread(&rig, trials, draw, |r| robot_sigma += r.noise.robot_rotation / trials as f64);
    assert!((robot_sigma / 2e-3 - 1.0).abs() < 0.3, "estimated robot rotation noise {robot_sigma}");
}

#[test]
fn bad_settings_are_refused() {
    let rig = exact_rig(3, 6, Setup::EyeInHand);
    let p = pairs(&rig);
    let y = mean_y(&p, &rig.x);
    for o in [
        RefineOptions { loss_scale: 0.0, ..RefineOptions::default() },
        RefineOptions { camera_noise: Some((f64::NAN, 1e-3)), ..RefineOptions::default() },
        RefineOptions { camera_noise: Some((0.0, 1e-3)), ..RefineOptions::default() },
        RefineOptions { robot_noise: Some((-1.0, 0.0)), ..RefineOptions::default() },
        RefineOptions { max_iterations: 0, ..RefineOptions::default() },
    ] {
        let err = refine(&p, Setup::EyeInHand, &rig.x, &y, &o).unwrap_err();
        assert!(matches!(err, handeye::Error::InvalidInput { .. }), "{err}");
    }
}

#[test]
fn depth_noise_of_the_camera_is_estimated_per_axis_and_covered() {
    // Image-based poses: translation three times noisier along the optical axis (z).
    let rig = exact_rig(23, 20, Setup::EyeInHand);
    let mut rng = Rng::new(5);
    let trials = 300;
    let draw = || {
        let camera: Vec<_> = rig
            .camera_t_target
            .iter()
            .map(|c| {
                let d = rng.normal_vector(1.0).component_mul(&Vector3::new(1e-3, 1e-3, 3e-3));
                let noisy = perturb(c, &mut rng, 1e-3, 0.0);
                Isometry3::from_parts((noisy.translation.vector + d).into(), noisy.rotation)
            })
            .collect::<Vec<_>>();
        robot_world_pairs(&rig.base_t_flange, &camera, Setup::EyeInHand)
    };
    let mut axes = [0.0; 6];
    assert_sigma_matches_spread(&rig, trials, draw, |r| {
        for (a, b) in axes.iter_mut().zip(r.noise.camera_axes) {
            *a += b / trials as f64;
        }
    });
    assert!((axes[5] / 3e-3 - 1.0).abs() < 0.2 && (axes[3] / 1e-3 - 1.0).abs() < 0.2, "{axes:?}");
}

#[test]
fn three_sigma_keeps_its_coverage_with_few_poses() {
    // With 6 poses the noise estimate rests on few residuals; the widened sigma must still put
    // each component of the error within 3 sigma about as often as a Gaussian does (99.73%).
    let rig = exact_rig(41, 6, Setup::EyeInHand);
    let y_true = mean_y(&pairs(&rig), &rig.x);
    let mut rng = Rng::new(13);
    let trials = 1000;
    let (mut inside, mut total) = (0usize, 0usize);
    for _ in 0..trials {
        let p: Vec<_> = pairs(&rig).into_iter().map(|(m, c)| (m, perturb(&c, &mut rng, 1e-3, 1e-3))).collect();
        let r = refine(&p, Setup::EyeInHand, &rig.x, &y_true, &RefineOptions::default()).unwrap();
        let (e, c) = (x_error(&rig.x, &r.x), r.covariance_x());
        for k in 0..6 {
            inside += usize::from(e[k].abs() <= 3.0 * c[(k, k)].sqrt());
            total += 1;
        }
    }
    let coverage = inside as f64 / total as f64;
    // Measured 0.992 with the widening, 0.979 without it (nominal 0.9973).
    assert!(coverage > 0.99, "3-sigma coverage {coverage} at 6 poses");
}

/// Camera poses with translation noise `lateral` across and `depth` along the optical axis (z)
/// and rotation noise 1 mrad, as `(base_T_flange, camera_T_target)` pairs of `rig`.
fn depth_noisy_pairs(rig: &handeye::sim::Rig, rng: &mut Rng, lateral: f64, depth: f64) -> PosePairs {
    let camera: Vec<_> = rig
        .camera_t_target
        .iter()
        .map(|c| {
            let d = rng.normal_vector(1.0).component_mul(&Vector3::new(lateral, lateral, depth));
            let noisy = perturb(c, rng, 1e-3, 0.0);
            Isometry3::from_parts((noisy.translation.vector + d).into(), noisy.rotation)
        })
        .collect();
    robot_world_pairs(&rig.base_t_flange, &camera, rig.setup)
}

/// `n` views of a target 0.5 m in front of the camera, turned by up to 25 deg about each axis
/// around the target and shifted by up to 5 cm (easy_handeye's kind of region): the optical axis
/// stays within 25-45 deg of one direction, so depth noise does not average out over the views.
fn viewing_rig(seed: u64, n: usize, setup: Setup) -> handeye::sim::Rig {
    let mut rng = Rng::new(seed);
    let x = Isometry3::from_parts(Vector3::new(0.05, -0.02, 0.1).into(), so3(rng.normal_vector(0.3)));
    let fixed = Isometry3::from_parts(Vector3::new(0.0, 0.0, 0.1).into(), so3(rng.normal_vector(0.3)));
    let anchor = rng.isometry(0.5); // base_T_target eye-in-hand, the target's pose in front of the camera eye-to-hand
    let mut uniform = |half: f64| Vector3::from_fn(|_, _| (2.0 * rng.uniform() - 1.0) * half);
    let robot = (0..n)
        .map(|_| {
            let turn = so3(uniform(25f64.to_radians()));
            let target_t_camera = Isometry3::from_parts(Vector3::zeros().into(), turn)
                * Isometry3::translation(0.0, 0.0, -0.5)
                * Isometry3::from_parts(uniform(0.05).into(), nalgebra::UnitQuaternion::identity());
            match setup {
                Setup::EyeInHand => anchor * target_t_camera * x.inverse(),
                Setup::EyeToHand => x * target_t_camera.inverse() * fixed.inverse(),
            }
        })
        .collect();
    common::rig_from_robot_poses(setup, x, if setup == Setup::EyeInHand { anchor } else { fixed }, robot)
}

fn so3(v: Vector3<f64>) -> nalgebra::UnitQuaternion<f64> {
    nalgebra::UnitQuaternion::from_scaled_axis(v)
}

#[test]
fn few_poses_take_the_per_axis_camera_noise_only_where_the_data_show_it() {
    // Below 12 poses the camera noise is one rotation and one translation variance unless the
    // restricted likelihood rejects that (lm.rs, SHAPE_TEST). 8 poses, depth noise 6x the lateral
    // (PnP-like): the per-axis model is taken, and X is more accurate than under isotropic weights
    // (the same data refined with the isotropic noise stated, the weights the model had before;
    // the test prints both figures, 194 of 200 and 0.51x when written).
    // Isotropic noise: the per-axis model is taken rarely (the test's level is 1%).
    for setup in [Setup::EyeInHand, Setup::EyeToHand] {
        let rig = viewing_rig(31, 8, setup);
        let y_true = mean_y(&pairs(&rig), &rig.x);
        let mut rng = Rng::new(9);
        let trials = 200;
        let (lateral, depth) = (0.5e-3, 3e-3);
        let rms_translation = ((2.0 * lateral * lateral + depth * depth) / 3.0f64).sqrt();
        let isotropic = RefineOptions { camera_noise: Some((1e-3, rms_translation)), ..RefineOptions::default() };
        let (mut per_axis, mut err_default, mut err_isotropic) = (0usize, 0.0, 0.0);
        for _ in 0..trials {
            let p = depth_noisy_pairs(&rig, &mut rng, lateral, depth);
            let r = refine(&p, setup, &rig.x, &y_true, &RefineOptions::default()).unwrap();
            let axes = r.noise.camera_axes;
            per_axis += usize::from(axes[5] > 2.0 * axes[3]);
            err_default += x_error(&rig.x, &r.x).fixed_rows::<3>(3).norm_squared();
            let s = refine(&p, setup, &rig.x, &y_true, &isotropic).unwrap();
            err_isotropic += x_error(&rig.x, &s.x).fixed_rows::<3>(3).norm_squared();
        }
        let gain = (err_default / err_isotropic).sqrt();
        println!("{setup:?}: per-axis model taken in {per_axis} of {trials}; X's translation RMS error {gain:.2}x");
        assert!(per_axis * 10 >= trials * 8, "{setup:?}: per-axis model taken in {per_axis} of {trials}");
        assert!(gain < 0.8, "{setup:?}: X's translation RMS error {gain} times the isotropic weights'");

        let mut taken = 0usize;
        for _ in 0..trials {
            let p = depth_noisy_pairs(&rig, &mut rng, 1e-3, 1e-3);
            let r = refine(&p, setup, &rig.x, &y_true, &RefineOptions::default()).unwrap();
            let axes = r.noise.camera_axes;
            taken += usize::from(axes.iter().skip(3).any(|a| (a - axes[3]).abs() > 1e-9 * axes[3]));
        }
        assert!(taken * 100 <= trials * 4, "{setup:?}: per-axis model taken in {taken} of {trials} isotropic sets");

        // A robust loss keeps the simple model below 12 poses (the test's level is for least squares).
        let huber = RefineOptions { loss: Loss::Huber, ..RefineOptions::default() };
        let p = depth_noisy_pairs(&rig, &mut rng, lateral, depth);
        let axes = refine(&p, setup, &rig.x, &y_true, &huber).unwrap().noise.camera_axes;
        assert!(axes[3] == axes[5] && axes[0] == axes[2], "{setup:?}: Huber took a per-axis model {axes:?}");

        // Below 8 poses it is not considered at all: its variances would rest on a handful of
        // residuals each and its error bars were too small (benchmarks/small_set_coverage.py).
        let few = viewing_rig(32, 7, setup);
        let y_few = mean_y(&pairs(&few), &few.x);
        for _ in 0..20 {
            let p = depth_noisy_pairs(&few, &mut rng, lateral, depth);
            let axes = refine(&p, setup, &few.x, &y_few, &RefineOptions::default()).unwrap().noise.camera_axes;
            assert!(axes[3] == axes[5] && axes[0] == axes[2], "{setup:?}: 7 poses took a per-axis model {axes:?}");
        }
    }
}

#[test]
fn the_answer_and_noise_estimate_do_not_depend_on_the_start() {
    // The rounds between the first and the last take one step each: the path of the noise
    // estimate starts where the first round's least squares converged, so two starts a degree and
    // centimetres apart must give the same X and noise, to a millionth of X's sigma (about 1e-11
    // here; converging less in the first round moves it by 1e-3).
    for (n, setup) in [(8, Setup::EyeInHand), (20, Setup::EyeInHand), (20, Setup::EyeToHand)] {
        let rig = exact_rig(11, n, setup);
        let mut rng = Rng::new(12);
        let camera: Vec<_> = rig.camera_t_target.iter().map(|c| perturb(c, &mut rng, 2e-3, 3e-3)).collect();
        let p = robot_world_pairs(&rig.base_t_flange, &camera, setup);
        let run = |x: &Isometry3<f64>| refine(&p, setup, x, &mean_y(&p, x), &RefineOptions::default()).unwrap();
        let near = run(&rig.x);
        let far = run(&perturb(&rig.x, &mut rng, 1f64.to_radians(), 0.03));
        let e = x_error(&near.x, &far.x);
        let sigma = |k: usize| near.covariance[(k, k)].sqrt();
        let (rot_sigma, trans_sigma) =
            ((0..3).map(sigma).fold(f64::INFINITY, f64::min), (3..6).map(sigma).fold(f64::INFINITY, f64::min));
        let (rot, trans) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        assert!(
            rot < 1e-6 * rot_sigma && trans < 1e-6 * trans_sigma,
            "{n} poses {setup:?}: {rot:e} rad and {trans:e} m apart (sigma {rot_sigma:e}, {trans_sigma:e})"
        );
        eprintln!("{n} poses {setup:?}: {:.1e} / {:.1e} of sigma", rot / rot_sigma, trans / trans_sigma);
        let noise = |r: &handeye::refine::Refinement| (r.noise.camera_rotation, r.noise.camera_translation);
        let ((a, b), (c, d)) = (noise(&near), noise(&far));
        assert!((a - c).abs() < 1e-4 * a && (b - d).abs() < 1e-4 * b, "{n} poses {setup:?}: noise {a} {b} vs {c} {d}");
    }
}
