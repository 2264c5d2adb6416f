//! Helpers shared by the integration tests: a fixed proptest configuration, rig builders and
//! error measures. Not every test file uses every helper.
#![allow(dead_code)]

use handeye::geometry::quat::angle_between;
use handeye::geometry::se3::isometry;
use handeye::sim::{perturb, Rig, Rng};
use handeye::Setup;
use nalgebra::{Isometry3, Matrix4, Unit, UnitQuaternion, Vector3};
use proptest::test_runner::{Config, RngSeed};

/// A deterministic proptest configuration: fixed seed, no failure files.
pub fn config(cases: u32) -> Config {
    Config { cases, rng_seed: RngSeed::Fixed(12345), failure_persistence: None, ..Config::default() }
}

/// Both setups.
pub const SETUPS: [Setup; 2] = [Setup::EyeInHand, Setup::EyeToHand];

/// `base_T_flange[i]` as 4x4 matrices.
pub fn robot_matrices(rig: &Rig) -> Vec<Matrix4<f64>> {
    rig.base_t_flange.iter().map(|t| t.to_homogeneous()).collect()
}

/// `camera_T_target[i]` as 4x4 matrices.
pub fn camera_matrices(rig: &Rig) -> Vec<Matrix4<f64>> {
    rig.camera_t_target.iter().map(|t| t.to_homogeneous()).collect()
}

/// `|T1 - T2|_F` of the homogeneous matrices.
pub fn frobenius(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.to_homogeneous() - b.to_homogeneous()).norm()
}

/// Geodesic angle between the rotations of two transforms, degrees.
pub fn rotation_error_deg(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    angle_between(a.rotation.quaternion(), b.rotation.quaternion()).to_degrees()
}

/// Distance between the translations of two transforms, millimetres.
pub fn translation_error_mm(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.translation.vector - b.translation.vector).norm() * 1e3
}

/// A uniformly random unit vector.
pub fn unit_vector(rng: &mut Rng) -> Unit<Vector3<f64>> {
    loop {
        let v = rng.normal_vector(1.0);
        if v.norm() > 1e-3 {
            return Unit::new_normalize(v);
        }
    }
}

/// The camera poses that close the loop exactly for the robot poses, X and the fixed transform
/// (`base_T_target` eye-in-hand, `flange_T_target` eye-to-hand), as in `handeye::sim::exact_rig`.
pub fn rig_from_robot_poses(setup: Setup, x: Isometry3<f64>, fixed: Isometry3<f64>, robot: Vec<Isometry3<f64>>) -> Rig {
    let camera_t_target = robot
        .iter()
        .map(|b| match setup {
            Setup::EyeInHand => x.inverse() * b.inverse() * fixed,
            Setup::EyeToHand => x.inverse() * b * fixed,
        })
        .collect();
    Rig { setup, x, base_t_flange: robot, camera_t_target }
}

/// A rig whose consecutive robot poses differ by a rotation of `angle` radians about a random
/// axis (in the flange frame), plus a random translation.
pub fn half_turn_rig(seed: u64, n: usize, setup: Setup, angle: f64) -> Rig {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.2);
    let fixed = rng.isometry(0.5);
    let mut pose = rng.isometry(0.5);
    let mut robot = Vec::with_capacity(n);
    for _ in 0..n {
        robot.push(pose);
        let axis = unit_vector(&mut rng);
        let step = isometry(UnitQuaternion::from_axis_angle(&axis, angle), rng.normal_vector(0.3));
        pose *= step;
    }
    rig_from_robot_poses(setup, x, fixed, robot)
}

/// A rig whose robot poses all rotate about the z axis of the base only (random angles and
/// translations): every robot motion, and so every camera motion, rotates about one axis.
pub fn single_axis_rig(seed: u64, n: usize, setup: Setup) -> Rig {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.2);
    let fixed = rng.isometry(0.5);
    let robot = (0..n)
        .map(|_| {
            let angle = (rng.uniform() - 0.5) * 3.0;
            isometry(UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle), rng.normal_vector(0.5))
        })
        .collect();
    rig_from_robot_poses(setup, x, fixed, robot)
}

/// A rig whose robot poses all share one orientation: every motion is a pure translation.
pub fn pure_translation_rig(seed: u64, n: usize, setup: Setup) -> Rig {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.2);
    let fixed = rng.isometry(0.5);
    let orientation = rng.rotation();
    let robot = (0..n).map(|_| isometry(orientation, rng.normal_vector(0.5))).collect();
    rig_from_robot_poses(setup, x, fixed, robot)
}

/// `rig` with every camera pose perturbed by `handeye::sim::perturb`.
pub fn with_camera_noise(rig: &Rig, seed: u64, rotation_sigma: f64, translation_sigma: f64) -> Rig {
    let mut rng = Rng::new(seed);
    let camera_t_target =
        rig.camera_t_target.iter().map(|t| perturb(t, &mut rng, rotation_sigma, translation_sigma)).collect();
    Rig { camera_t_target, ..rig.clone() }
}

/// The `p`-quantile (nearest rank) of `values`.
pub fn quantile(values: &[f64], p: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// The error of an estimate of X: the rotation of `X_true^-1 X_est` (X's frame, as the
/// refinement's covariance), then the translation difference.
pub fn x_error(truth: &Isometry3<f64>, est: &Isometry3<f64>) -> nalgebra::SVector<f64, 6> {
    let w = handeye::geometry::rotation::so3_log(&(truth.inverse() * est).rotation);
    let v = est.translation.vector - truth.translation.vector;
    nalgebra::SVector::<f64, 6>::from_iterator(w.iter().chain(v.iter()).copied())
}
