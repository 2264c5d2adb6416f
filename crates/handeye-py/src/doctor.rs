//! `_core.convention_readings`: what `handeye doctor` shows of the poses under each reading of
//! the conventions (crates/handeye/src/doctor.rs, `readings`).

use crate::convert;
use crate::errors::OrPy;
use handeye::{Error, Setup};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::str::FromStr;

/// The median rotation misfit (deg) of the best X as stated, with the camera poses inverted and
/// with the robot poses inverted (equally: the other setup); the camera-to-robot length ratio
/// along the same screw axes; and the message of the refusal `calibrate` would raise (None when
/// the poses pass the checks). Values the data cannot tell are None.
#[pyfunction]
#[pyo3(signature = (robot_poses, camera_poses, *, setup, rotation_tolerance=1e-2))]
pub fn convention_readings<'py>(
    py: Python<'py>,
    robot_poses: &Bound<'py, PyAny>,
    camera_poses: &Bound<'py, PyAny>,
    setup: &str,
    rotation_tolerance: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let run = || -> Result<_, Error> {
        let setup = Setup::from_str(setup)?;
        let (robot, camera) = convert::pose_pair(py, robot_poses, camera_poses)?;
        let (robot, camera) = handeye::calibrate::absolute_poses(&robot, &camera, rotation_tolerance)?;
        handeye::doctor::readings(&robot, &camera, setup)
    };
    let r = run().or_py(py)?;
    let d = PyDict::new(py);
    let deg = |v: Option<f64>| v.map(f64::to_degrees);
    d.set_item("stated_deg", deg(r.stated))?;
    d.set_item("camera_inverted_deg", deg(r.camera_inverted))?;
    d.set_item("robot_inverted_deg", deg(r.robot_inverted))?;
    d.set_item("length_ratio", r.length_ratio)?;
    d.set_item("refusal", r.refusal.map(|e| e.to_string()))?;
    Ok(d)
}
