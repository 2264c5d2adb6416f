//! The calibration a caller asks for: the metric pipeline ([`crate::calibrate`]) or, with the
//! camera's length scale unknown, the scaled one ([`crate::scaled`], which runs the metric
//! pipeline on rescaled camera poses). Apart from both so that neither calls the other's caller.

use crate::calibrate::{calibrate_metric, CalibrateOptions, Calibration};
use crate::error::Result;
use crate::motion::{CameraScale, Setup};
use nalgebra::Matrix4;

/// Calibrates from absolute poses: `base_T_flange[i]` and `camera_T_target[i]`, 4x4 row-major
/// homogeneous matrices in metres (or, with `options.scale` = [`CameraScale::Estimate`], camera
/// translations in any unit, the scale estimated with X).
pub fn calibrate(
    base_t_flange: &[Matrix4<f64>],
    camera_t_target: &[Matrix4<f64>],
    setup: Setup,
    options: &CalibrateOptions,
) -> Result<Calibration> {
    match options.scale {
        CameraScale::Metric => calibrate_metric(base_t_flange, camera_t_target, setup, options),
        CameraScale::Estimate => crate::scaled::calibrate_scaled(base_t_flange, camera_t_target, setup, options),
    }
}
