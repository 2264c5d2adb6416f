//! Maximum-likelihood refinement of X and Y over absolute poses (crates/handeye/src/refine.rs):
//! its Jacobians against finite differences, its answer on exact data, and its covariance against
//! the spread of estimates over noisy repetitions.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::motion::robot_world_pairs;
use handeye::refine::{apply, mean_y, refine, residual_and_jacobian, right_jacobian_inverse, RefineOptions};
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
        let r = refine(&p, &x0, &y0, &RefineOptions::default()).unwrap();
        assert!((r.x.to_homogeneous() - rig.x.to_homogeneous()).norm() < 1e-8, "{setup:?}");
        assert!(r.residuals.iter().all(|&(a, t)| a < 1e-8 && t < 1e-8));
    }
}

#[test]
fn too_few_or_degenerate_poses_are_refused() {
    let rig = exact_rig(2, 2, Setup::EyeInHand);
    let p = pairs(&rig);
    assert!(refine(&p, &rig.x, &mean_y(&p, &rig.x), &RefineOptions::default()).is_err());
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
    let err = refine(&p, &x, &mean_y(&p, &x), &RefineOptions::default()).unwrap_err();
    assert!(matches!(err, handeye::Error::DegenerateMotion { .. }), "{err}");
}

#[test]
fn covariance_predicts_the_spread_of_repeated_estimates() {
    // One rig, many noise draws on the camera poses: the reported sigma of X against the
    // empirical standard deviation of the estimates around the truth.
    let rig = exact_rig(12, 20, Setup::EyeInHand);
    let truth_pairs = pairs(&rig);
    let y_true = mean_y(&truth_pairs, &rig.x);
    let (sr, st) = (1e-3, 1e-3);
    let mut rng = Rng::new(77);
    let trials = 300;
    let mut errors = Vec::new();
    let mut predicted = SVector::<f64, 6>::zeros();
    for _ in 0..trials {
        let noisy: Vec<(Isometry3<f64>, Isometry3<f64>)> =
            truth_pairs.iter().map(|(m, c)| (*m, perturb(c, &mut rng, sr, st))).collect();
        let r = refine(&noisy, &rig.x, &y_true, &RefineOptions::default()).unwrap();
        let d = rig.x.inverse() * r.x; // X_true^-1 X_est: rotation in X's frame
        let w = handeye::geometry::rotation::so3_log(&d.rotation);
        let v = r.x.translation.vector - rig.x.translation.vector;
        errors.push(SVector::<f64, 6>::from_iterator(w.iter().chain(v.iter()).copied()));
        predicted += r.covariance_x().diagonal().map(f64::sqrt);
    }
    predicted /= trials as f64;
    for k in 0..6 {
        let empirical = (errors.iter().map(|e| e[k] * e[k]).sum::<f64>() / trials as f64).sqrt();
        let ratio = predicted[k] / empirical;
        assert!((0.8..=1.25).contains(&ratio), "component {k}: predicted {} empirical {empirical}", predicted[k]);
    }
}
