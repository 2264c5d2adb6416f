//! `handeye._core._profile_calibrate`: the default calibration once, with the time of each of its
//! stages, for benchmarks/speed_vs_opencv.py (issue 15). Not part of the public API.

use crate::convert;
use crate::errors::OrPy;
use handeye::{CalibrateOptions, Setup};
use pyo3::prelude::*;
use std::str::FromStr;

/// Runs the default `calibrate` (the robust pipeline, the refinement, the checks) on the poses and
/// returns `[(stage, seconds), ...]` in the order the stages first ran, stages nested inside others
/// ("selection" and "ransac" in "robust pipeline", "covariance" in "refinement") included in both,
/// then `("total", seconds)` for the whole core call. Errors as `calibrate`.
#[pyfunction]
#[pyo3(name = "_profile_calibrate", signature = (robot_poses, camera_poses, setup))]
pub fn profile_calibrate(
    py: Python<'_>,
    robot_poses: &Bound<'_, PyAny>,
    camera_poses: &Bound<'_, PyAny>,
    setup: &str,
) -> PyResult<Vec<(String, f64)>> {
    let setup = Setup::from_str(setup).or_py(py)?;
    let (robot, camera) = convert::pose_pair(py, robot_poses, camera_poses).or_py(py)?;
    let options = CalibrateOptions::default();
    let start = std::time::Instant::now();
    let (result, stages) =
        py.detach(|| handeye::profile::profiled(|| handeye::calibrate(&robot, &camera, setup, &options)));
    let total = start.elapsed();
    result.or_py(py)?;
    let mut out: Vec<(String, f64)> = stages.into_iter().map(|(n, t)| (n.to_string(), t.as_secs_f64())).collect();
    out.push(("total".into(), total.as_secs_f64()));
    Ok(out)
}
