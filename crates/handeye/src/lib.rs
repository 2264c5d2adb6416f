//! # handeye
//!
//! Hand-eye calibration: find the rigid transform X in `A X = X B` from robot and camera poses.
//!
//! - Eye-in-hand: `X = flange_T_camera`, with `base_T_flange[i] X camera_T_target[i]` constant.
//! - Eye-to-hand: `X = base_T_camera`, with `inv(base_T_flange[i]) X camera_T_target[i]` constant.
//!
//! `T_a_b` maps points in frame b to frame a; matrices are 4x4 row-major, metres and radians;
//! quaternions are Hamilton, and every function says its component order (`wxyz` / `xyzw`).
//!
//! Methods: Daniilidis' dual-quaternion SVD (seed 001 sec. 3.3) and the two-step iteration of
//! Zhang, Zhang and Yang 2017 (seed 000), with its closed-form limit.
//!
//! ```
//! use handeye::{calibrate, CalibrateOptions, Setup};
//! use handeye::sim::exact_rig;
//!
//! let rig = exact_rig(7, 10, Setup::EyeInHand);
//! let robot: Vec<_> = rig.base_t_flange.iter().map(|t| t.to_homogeneous()).collect();
//! let camera: Vec<_> = rig.camera_t_target.iter().map(|t| t.to_homogeneous()).collect();
//! let cal = calibrate(&robot, &camera, Setup::EyeInHand, &CalibrateOptions::default()).unwrap();
//! assert!((cal.x.to_homogeneous() - rig.x.to_homogeneous()).norm() < 1e-9);
//! ```

pub mod calibrate;
pub mod calibration;
pub mod camera;
pub mod conditioning;
pub mod diagnostics;
pub mod doctor;
pub mod entry;
pub mod error;
pub mod findings;
pub mod geometry;
pub mod information;
pub mod motion;
pub mod pixels;
pub mod plan;
pub mod profile;
pub mod refine;
pub mod residuals;
pub mod rng;
pub mod robust;
pub mod scaled;
pub mod sim;
pub mod solvers;
pub mod stats;
pub mod stream;

pub use calibrate::{solve_axxb, CalibrateOptions, Calibration};
pub use calibration::ScaleEstimate;
pub use entry::calibrate;
pub use error::{Error, Location, Result};
pub use motion::{CameraScale, Motion, PairSelection, Setup};
pub use plan::{suggest, Suggestion};
pub use solvers::{Method, Solution, SolveOptions};
pub use stream::{Calibrator, DriftCheck, StreamOptions, Update};
