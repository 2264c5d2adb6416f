//! Seeded synthetic rigs for tests, benchmarks and Monte-Carlo studies, drawn with the crate's
//! generator ([`crate::rng::Rng`], re-exported here).

use crate::geometry::se3::isometry;
use crate::motion::Setup;
pub use crate::rng::Rng;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// A synthetic rig: the true X and the absolute poses it explains exactly.
#[derive(Debug, Clone)]
pub struct Rig {
    /// The setup.
    pub setup: Setup,
    /// The true X (`flange_T_camera` or `base_T_camera`).
    pub x: Isometry3<f64>,
    /// `base_T_flange[i]`.
    pub base_t_flange: Vec<Isometry3<f64>>,
    /// `camera_T_target[i]`.
    pub camera_t_target: Vec<Isometry3<f64>>,
}

/// `n` random pose pairs that satisfy the setup's closure exactly.
pub fn exact_rig(seed: u64, n: usize, setup: Setup) -> Rig {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.2);
    let fixed = rng.isometry(0.5); // base_T_target (eye-in-hand) or flange_T_target (eye-to-hand)
    let base_t_flange: Vec<Isometry3<f64>> = (0..n).map(|_| rng.isometry(0.5)).collect();
    let camera_t_target = base_t_flange
        .iter()
        .map(|b| match setup {
            // base_T_flange X camera_T_target = base_T_target
            Setup::EyeInHand => x.inverse() * b.inverse() * fixed,
            // inv(base_T_flange) X camera_T_target = flange_T_target
            Setup::EyeToHand => x.inverse() * b * fixed,
        })
        .collect();
    Rig { setup, x, base_t_flange, camera_t_target }
}

/// `t` perturbed on the left by a rotation with per-axis standard deviation `rotation_sigma`
/// (radians) and a translation with per-axis standard deviation `translation_sigma` (metres).
pub fn perturb(t: &Isometry3<f64>, rng: &mut Rng, rotation_sigma: f64, translation_sigma: f64) -> Isometry3<f64> {
    let dr = UnitQuaternion::from_scaled_axis(rng.normal_vector(rotation_sigma));
    isometry(dr * t.rotation, t.translation.vector + rng.normal_vector(translation_sigma))
}

/// Settings of [`continuous_sequence`]: a smooth, endoscope-like recording (seed 001 sec. 4.2).
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceOptions {
    /// Number of frames.
    pub frames: usize,
    /// Typical rotation between neighbouring frames (radians).
    pub step_rotation: f64,
    /// Typical translation between neighbouring frames (metres).
    pub step_translation: f64,
    /// How much the velocity keeps from frame to frame (0: white noise, close to 1: smooth).
    pub smoothness: f64,
    /// Per-axis standard deviation of the camera pose noise: rotation (radians), translation (m).
    pub camera_noise: (f64, f64),
    /// Per-axis standard deviation of the ordinary robot pose noise (radians, metres).
    pub robot_noise: (f64, f64),
    /// Per-axis standard deviation of each frame's own camera step error (radians, metres): the
    /// camera poses are integrated from their steps as visual odometry integrates them,
    /// `world_T_camera_k = world_T_camera_(k-1) step_k exp(xi_k)` with the target as the world
    /// (KinHEC's vo_drift), so their errors accumulate; zero for none.
    pub camera_drift: (f64, f64),
    /// Fraction of frames whose robot pose is an outlier; they are the frames where the direction
    /// of motion changes most, as seed 001 observed on the AESOP robot.
    pub outlier_fraction: f64,
    /// Size of an outlier's robot pose error: rotation (radians), translation (metres).
    pub outlier_error: (f64, f64),
}

impl Default for SequenceOptions {
    fn default() -> Self {
        Self {
            frames: 100,
            step_rotation: 2f64.to_radians(),
            step_translation: 0.005,
            smoothness: 0.9,
            camera_noise: (5e-4, 5e-4),
            robot_noise: (2e-4, 2e-4),
            camera_drift: (0.0, 0.0),
            outlier_fraction: 0.0,
            outlier_error: (3f64.to_radians(), 0.01),
        }
    }
}

/// A simulated recording: the (noisy) poses, the true X, and which robot poses are outliers.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// The poses as measured (noise and outliers applied) and the true X.
    pub rig: Rig,
    /// `outliers[i]`: robot pose i carries an outlier error.
    pub outliers: Vec<bool>,
}

/// A continuous sequence: the flange moves smoothly (angular and linear velocities follow a
/// first-order smoothed random walk), so neighbouring frames differ by small rotations about
/// similar axes; camera poses follow from the closure and get noise; robot poses get noise, and
/// the `outlier_fraction` of frames where the direction of motion turns most get a large error
/// (seed 001 sec. 4.2: "when the direction of movement changes substantially, pose information is
/// very unreliable"; the error does not accumulate).
pub fn continuous_sequence(seed: u64, setup: Setup, options: &SequenceOptions) -> Sequence {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.1);
    let fixed = rng.isometry(0.3);
    let n = options.frames;
    let keep = options.smoothness.clamp(0.0, 0.999);
    let fresh = (1.0 - keep * keep).sqrt(); // keeps the velocities' variance stationary
    let mut omega = rng.normal_vector(options.step_rotation / 3f64.sqrt());
    let mut velocity = rng.normal_vector(options.step_translation / 3f64.sqrt());
    let mut pose = rng.isometry(0.3);
    let mut truth = Vec::with_capacity(n);
    let mut turns = Vec::with_capacity(n);
    for _ in 0..n {
        truth.push(pose);
        let previous = velocity;
        omega = omega * keep + rng.normal_vector(options.step_rotation / 3f64.sqrt()) * fresh;
        velocity = velocity * keep + rng.normal_vector(options.step_translation / 3f64.sqrt()) * fresh;
        // How sharply the direction of motion turns at this frame (angle between velocities).
        turns.push(previous.angle(&velocity));
        let step = isometry(UnitQuaternion::from_scaled_axis(omega), velocity);
        pose *= step; // motion expressed in the flange frame
    }
    let exact: Vec<Isometry3<f64>> = truth
        .iter()
        .map(|b| match setup {
            Setup::EyeInHand => x.inverse() * b.inverse() * fixed,
            Setup::EyeToHand => x.inverse() * b * fixed,
        })
        .collect();
    let mut camera_t_target: Vec<Isometry3<f64>> =
        exact.iter().map(|c| perturb(c, &mut rng, options.camera_noise.0, options.camera_noise.1)).collect();
    if options.camera_drift != (0.0, 0.0) {
        // camera_T_target = world_T_camera^-1: each step's error enters on the left. `walk` is the
        // integrated pose; its error relative to the truth multiplies the independent noise's.
        let (rot, trans) = options.camera_drift;
        let mut walk = exact[0];
        for k in 1..n {
            let error = perturb(&Isometry3::identity(), &mut rng, rot, trans);
            walk = error.inverse() * exact[k] * exact[k - 1].inverse() * walk;
            camera_t_target[k] = walk * exact[k].inverse() * camera_t_target[k];
        }
    }
    let count = ((options.outlier_fraction.clamp(0.0, 1.0) * n as f64).round() as usize).min(n);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| turns[j].total_cmp(&turns[i]));
    let mut outliers = vec![false; n];
    for &i in &order[..count] {
        outliers[i] = true;
    }
    let base_t_flange = truth
        .iter()
        .zip(&outliers)
        .map(|(b, &bad)| {
            let noisy = perturb(b, &mut rng, options.robot_noise.0, options.robot_noise.1);
            if bad {
                let dr = rng.normal_vector(1.0).normalize() * options.outlier_error.0;
                let dt = rng.normal_vector(1.0).normalize() * options.outlier_error.1;
                isometry(UnitQuaternion::from_scaled_axis(dr) * noisy.rotation, noisy.translation.vector + dt)
            } else {
                noisy
            }
        })
        .collect();
    Sequence { rig: Rig { setup, x, base_t_flange, camera_t_target }, outliers }
}

/// Settings of [`board_views`]: a camera looking at a planar grid of points from a cap of
/// directions, with pixel and robot pose noise.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardOptions {
    /// Number of views.
    pub views: usize,
    /// Points per side of the square grid.
    pub grid: usize,
    /// Spacing of the grid (m).
    pub spacing: f64,
    /// Camera's distance to the board's centre (m).
    pub distance: f64,
    /// Largest tilt of the line of sight from the board's normal (radians).
    pub tilt: f64,
    /// Pixel noise per coordinate (px).
    pub pixel_noise: f64,
    /// Robot pose noise per component, a flange-frame correction `(R exp(phi), t + R rho)`:
    /// rotation (rad), translation (m).
    pub robot_noise: (f64, f64),
}

impl Default for BoardOptions {
    fn default() -> Self {
        Self {
            views: 15,
            grid: 8,
            spacing: 0.03,
            distance: 0.5,
            tilt: 35f64.to_radians(),
            pixel_noise: 0.3,
            robot_noise: (1e-4, 2e-4),
        }
    }
}

/// A simulated recording of board views: per view the measured robot pose and the board's
/// points with their noisy pixels, and the truth.
#[derive(Debug, Clone)]
pub struct BoardRig {
    /// The setup.
    pub setup: Setup,
    /// The true X.
    pub x: Isometry3<f64>,
    /// The true Y (base_T_target eye-in-hand, flange_T_target eye-to-hand).
    pub y: Isometry3<f64>,
    /// The camera (pinhole, 1000 px focal length, no distortion; 1280 x 960).
    pub camera: crate::camera::Camera,
    /// Measured base_T_flange.
    pub robot: Vec<Isometry3<f64>>,
    /// The true camera_T_target.
    pub camera_t_target: Vec<Isometry3<f64>>,
    /// The board's points (target frame), the same in every view.
    pub board: Vec<Vector3<f64>>,
    /// Per view, the noisy pixels of every point.
    pub pixels: Vec<Vec<nalgebra::Vector2<f64>>>,
}

/// A seeded [`BoardRig`].
pub fn board_views(seed: u64, setup: Setup, options: &BoardOptions) -> BoardRig {
    use crate::camera::{Camera, LensModel};
    let mut rng = Rng::new(seed);
    let k = nalgebra::Matrix3::new(1000.0, 0.0, 640.0, 0.0, 1000.0, 480.0, 0.0, 0.0, 1.0);
    let camera = Camera {
        model: LensModel::Pinhole,
        fx: k[(0, 0)],
        fy: k[(1, 1)],
        cx: k[(0, 2)],
        cy: k[(1, 2)],
        dist: Vec::new(),
    };
    let half = (options.grid as f64 - 1.0) * options.spacing / 2.0;
    let board: Vec<Vector3<f64>> = (0..options.grid * options.grid)
        .map(|k| {
            let (i, j) = (k % options.grid, k / options.grid);
            Vector3::new(i as f64 * options.spacing - half, j as f64 * options.spacing - half, 0.0)
        })
        .collect();
    let x = isometry(UnitQuaternion::from_scaled_axis(rng.normal_vector(0.3)), rng.normal_vector(0.05));
    let y = rng.isometry(0.5);
    let mut robot = Vec::new();
    let mut cameras = Vec::new();
    let mut pixels = Vec::new();
    for _ in 0..options.views {
        // A line of sight within `tilt` of the board's normal (-z of the target: the camera
        // looks along the target's +z), from `distance`, with any roll.
        let az = rng.uniform() * std::f64::consts::TAU;
        let tilt = options.tilt * rng.uniform().sqrt();
        let axis = Vector3::new(az.cos(), az.sin(), 0.0);
        let roll = UnitQuaternion::from_scaled_axis(Vector3::z() * (rng.uniform() * std::f64::consts::TAU));
        let look = UnitQuaternion::from_scaled_axis(axis * tilt) * roll; // target_R_camera
        let centre = look * Vector3::new(0.0, 0.0, -options.distance);
        let target_t_camera = isometry(look, centre);
        let c = target_t_camera.inverse(); // camera_T_target
        let flange = match setup {
            // base_T_flange X C = Y
            Setup::EyeInHand => y * c.inverse() * x.inverse(),
            // inv(base_T_flange) X C = Y
            Setup::EyeToHand => x * c * y.inverse(),
        };
        let phi = rng.normal_vector(options.robot_noise.0);
        let rho = rng.normal_vector(options.robot_noise.1);
        let measured = isometry(
            flange.rotation * UnitQuaternion::from_scaled_axis(phi),
            flange.translation.vector - flange.rotation * rho,
        );
        let view: Vec<nalgebra::Vector2<f64>> = board
            .iter()
            .map(|p| {
                let u = camera.project(&(c * nalgebra::Point3::from(*p)).coords).unwrap_or_default();
                u + nalgebra::Vector2::new(rng.normal(), rng.normal()) * options.pixel_noise
            })
            .collect();
        robot.push(measured);
        cameras.push(c);
        pixels.push(view);
    }
    BoardRig { setup, x, y, camera, robot, camera_t_target: cameras, board, pixels }
}
