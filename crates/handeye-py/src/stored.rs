//! The on-disk form of a calibration (`Calibration.to_dict` / `from_dict`, and their JSON):
//! one versioned schema, migrated on reading.

use crate::calibration::PyCalibration;
use crate::convert;
use crate::diagnostics::FindingRow;
use crate::observability::PyObservability;
use crate::refined::{PixelReport, Refined};
use crate::residuals::{summary_dict, PyResiduals};
use crate::robust::PyRobustReport;
use handeye::{Error, Location};
use nalgebra::Matrix4;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList};

/// The format tag `to_dict` writes. Every change of the schema adds a version here, and
/// `from_dict` reads every version, migrating the older ones:
/// - `handeye.calibration/1`: X, Y, residuals, observability; over its life it gained `robust`,
///   then `refinement` (a flat list of 36 for `covariance_x`, with keys added one by one), then
///   `findings`: each is optional when reading it, absent meaning what the older results meant.
/// - `handeye.calibration/2`: every key present (null where it does not apply);
///   `refinement.covariance_x` is 6 x 6 and `refinement.converged` says whether it converged;
///   `reprojection` holds the pixel refinement of a calibration from images.
pub const FORMAT: &str = "handeye.calibration/2";

/// Every format version `from_dict` reads, oldest first.
pub const FORMATS: [&str; 2] = ["handeye.calibration/1", FORMAT];

fn bad(key: &str, what: &str) -> Error {
    Error::invalid(
        Location::whole(&format!("calibration dict key {key:?}")),
        what,
        "pass a dict written by Calibration.to_dict (or its JSON)",
    )
}

fn item<'py>(d: &Bound<'py, PyDict>, key: &str) -> Result<Bound<'py, PyAny>, Error> {
    d.get_item(key).ok().flatten().ok_or_else(|| bad(key, "is missing"))
}

/// The numbers of a stored array; NaN or infinity means a corrupt document (to_dict writes none).
fn floats(py: Python<'_>, obj: &Bound<'_, PyAny>, key: &str) -> Result<(Vec<f64>, Vec<usize>), Error> {
    let arr = convert::float_array(py, obj, key)?;
    let view = arr.as_array();
    if view.iter().any(|v| !v.is_finite()) {
        return Err(bad(key, "contains NaN or infinity"));
    }
    Ok((view.iter().copied().collect(), view.shape().to_vec()))
}

/// A stored number, finite.
fn finite_number(value: &Bound<'_, PyAny>, key: &str) -> Result<f64, Error> {
    match value.extract::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(bad(key, "is NaN or infinite")),
        Err(_) => Err(bad(key, "is not a number")),
    }
}

fn optional<'py>(obj: Bound<'py, PyAny>) -> Option<Bound<'py, PyAny>> {
    (!obj.is_none()).then_some(obj)
}

/// Restores a calibration from the dict of [`to_dict`] (any format version, migrated).
pub(crate) fn from_dict(py: Python<'_>, obj: &Bound<'_, PyAny>) -> Result<PyCalibration, Error> {
    let d = obj.cast::<PyDict>().map_err(|_| bad("format", "the value is not a dict"))?;
    let format: String = item(d, "format")?.extract().map_err(|_| bad("format", "is not a string"))?;
    let Some(version) = FORMATS.iter().position(|f| *f == format) else {
        return Err(bad(
            "format",
            &format!("is {format:?}, expected one of {FORMATS:?} (a newer handeye may have written it)"),
        ));
    };
    // Keys every version-2 dict has; version 1 may lack them.
    let current = version + 1 == FORMATS.len();
    if current {
        for key in ["robust", "refinement", "findings", "reprojection"] {
            item(d, key)?;
        }
    }
    let (x, x_shape) = floats(py, &item(d, "X")?, "X")?;
    if x_shape != [4, 4] {
        return Err(bad("X", "is not a 4x4 matrix"));
    }
    let x = Matrix4::from_row_slice(&x);
    handeye::motion::pose_from_matrix(&x, Location::whole("calibration dict key \"X\""), 1e-6)?;
    let y = match optional(item(d, "Y")?) {
        None => None,
        Some(v) => {
            let (y, shape) = floats(py, &v, "Y")?;
            if shape != [4, 4] {
                return Err(bad("Y", "is not a 4x4 matrix or null"));
            }
            let y = Matrix4::from_row_slice(&y);
            handeye::motion::pose_from_matrix(&y, Location::whole("calibration dict key \"Y\""), 1e-6)?;
            Some(y)
        }
    };
    let scale: Option<f64> = item(d, "scale")?.extract().map_err(|_| bad("scale", "is not a number or null"))?;
    // Older dicts have no "scale_sigma": they predate scale="estimate".
    let scale_sigma: Option<f64> = match d.get_item("scale_sigma").ok().flatten() {
        Some(v) => v.extract().map_err(|_| bad("scale_sigma", "is not a number or null"))?,
        None => None,
    };
    let setup: Option<String> = item(d, "setup")?.extract().map_err(|_| bad("setup", "is not a string or null"))?;
    if let Some(s) = &setup {
        s.parse::<handeye::Setup>()?;
    }
    let method: String = item(d, "method")?.extract().map_err(|_| bad("method", "is not a string"))?;
    if method != crate::ROBUST {
        method.parse::<handeye::Method>()?;
    }
    // Older dicts have no "robust" key: they predate the robust pipeline.
    let robust = match d.get_item("robust").ok().flatten().and_then(optional) {
        None if method == crate::ROBUST => return Err(bad("robust", "is missing for method \"robust\"")),
        None => None,
        Some(r) => {
            let r = r.cast::<PyDict>().map_err(|_| bad("robust", "is not a dict or null"))?;
            Some(PyRobustReport::from_dict(r)?)
        }
    };
    // Older dicts have no "refinement" key: they predate it.
    let refinement = match d.get_item("refinement").ok().flatten().and_then(optional) {
        None => None,
        Some(r) => {
            let r = r.cast::<PyDict>().map_err(|_| bad("refinement", "is not a dict or null"))?;
            let (cov, shape) = floats(py, &item(r, "covariance_x")?, "refinement.covariance_x")?;
            // Version 1 wrote 36 numbers in a row, version 2 a 6 x 6 list.
            let expected: &[usize] = if current { &[6, 6] } else { &[36] };
            if shape != expected {
                return Err(bad("refinement", &format!("covariance_x has shape {shape:?}, expected {expected:?}")));
            }
            let number =
                |key: &str| -> Result<f64, Error> { finite_number(&item(r, key)?, &format!("refinement.{key}")) };
            // Keys added after the first refinement format are optional, with the meaning the
            // older results had (camera noise only, estimated, least squares).
            let present = |key: &str| r.get_item(key).ok().flatten().filter(|v| !v.is_none());
            let optional_number = |key: &str, default: f64| -> Result<f64, Error> {
                present(key).map_or(Ok(default), |v| finite_number(&v, &format!("refinement.{key}")))
            };
            let noise_axes = match present("noise_axes_deg_mm") {
                Some(w) => floats(py, &w, "refinement.noise_axes_deg_mm")?.0,
                None => Vec::new(),
            };
            let weights: Vec<Option<f64>> = match present("weights") {
                Some(w) => w.extract().map_err(|_| bad("refinement", "weights is not a list of numbers or nulls"))?,
                None => Vec::new(),
            };
            if weights.iter().flatten().any(|w| !w.is_finite()) {
                return Err(bad("refinement", "weights contains NaN or infinity"));
            }
            // Every parameter's covariance too (12 x 12 over poses), since after version 2's first files.
            let full = match present("covariance") {
                Some(v) => {
                    let (values, shape) = floats(py, &v, "refinement.covariance")?;
                    if shape.len() != 2 || shape[0] != shape[1] || !(shape[0] == 6 || shape[0] == 12) {
                        return Err(bad(
                            "refinement",
                            &format!("covariance has shape {shape:?}, expected 12 x 12 or 6 x 6"),
                        ));
                    }
                    values
                }
                // Written before it was recorded: the calibration cannot predict poses.
                None => Vec::new(),
            };
            Some(Refined {
                covariance_x: cov,
                covariance: full,
                noise_rotation_deg: number("noise_rotation_deg")?,
                noise_translation_mm: number("noise_translation_mm")?,
                noise_axes,
                robot_noise_rotation_deg: optional_number("robot_noise_rotation_deg", 0.0)?,
                robot_noise_translation_mm: optional_number("robot_noise_translation_mm", 0.0)?,
                noise_estimated: present("noise_estimated")
                    .map_or(Ok(true), |v| v.extract())
                    .map_err(|_| bad("refinement", "noise_estimated is not a bool"))?,
                chi2_per_dof: present("chi2_per_dof")
                    .map(|v| finite_number(&v, "refinement.chi2_per_dof"))
                    .transpose()?,
                loss: present("loss")
                    .map_or(Ok("squared".to_owned()), |v| v.extract())
                    .map_err(|_| bad("refinement", "loss is not a string"))?,
                iterations: item(r, "iterations")?.extract().map_err(|_| bad("refinement", "bad iterations"))?,
                converged: present("converged")
                    .map(|v| v.extract())
                    .transpose()
                    .map_err(|_| bad("refinement", "converged is not a bool"))?,
                weights,
                small_sample_factor: optional_number("small_sample_factor", 1.0)?,
                misfit: match present("misfit") {
                    Some(v) => {
                        let values = floats(py, &v, "refinement.misfit")?.0;
                        if values.iter().any(|f| !(f.is_finite() && *f >= 1.0)) {
                            return Err(bad("refinement", "misfit holds a factor below 1 or not finite"));
                        }
                        values
                    }
                    None => Vec::new(),
                },
                noise_dof: optional_number("noise_dof", f64::INFINITY)?,
                camera_errors: match present("camera_errors") {
                    Some(v) => {
                        let name: String =
                            v.extract().map_err(|_| bad("refinement", "camera_errors is not a string"))?;
                        if !["independent", "accumulating"].contains(&name.as_str()) {
                            return Err(bad("refinement", "camera_errors is not 'independent' or 'accumulating'"));
                        }
                        name
                    }
                    None => "independent".to_owned(),
                },
                serial_ratios: match present("serial_ratios") {
                    Some(v) => {
                        let values = floats(py, &v, "refinement.serial_ratios")?.0;
                        match values[..] {
                            [r, t] if r.is_finite() && t.is_finite() => Some((r, t)),
                            _ => return Err(bad("refinement", "serial_ratios is not two finite numbers")),
                        }
                    }
                    None => None,
                },
            })
        }
    };
    let pixels = match d.get_item("reprojection").ok().flatten().and_then(optional) {
        None => None,
        Some(r) => {
            let r = r.cast::<PyDict>().map_err(|_| bad("reprojection", "is not a dict or null"))?;
            Some(PixelReport::from_dict(r).map_err(|what| bad("reprojection", &what))?)
        }
    };
    let iterations: Option<usize> =
        item(d, "iterations")?.extract().map_err(|_| bad("iterations", "is not an integer or null"))?;
    let n_poses: Option<usize> =
        item(d, "n_poses")?.extract().map_err(|_| bad("n_poses", "is not an integer or null"))?;
    let rows: Vec<Vec<usize>> =
        item(d, "motion_pairs")?.extract().map_err(|_| bad("motion_pairs", "is not a list of index pairs"))?;
    let pairs: Vec<(usize, usize)> = rows
        .iter()
        .map(|r| match r.as_slice() {
            [i, j] => Ok((*i, *j)),
            _ => Err(bad("motion_pairs", "has a row that is not two indices")),
        })
        .collect::<Result<_, _>>()?;
    let res = item(d, "residuals")?;
    let res = res.cast::<PyDict>().map_err(|_| bad("residuals", "is not a dict"))?;
    let (rot, _) = floats(py, &item(res, "rotation_deg")?, "residuals.rotation_deg")?;
    let (trans, _) = floats(py, &item(res, "translation_mm")?, "residuals.translation_mm")?;
    if rot.len() != pairs.len() || trans.len() != pairs.len() {
        return Err(bad("residuals", "do not have one entry per motion"));
    }
    let pose_residuals = match optional(item(d, "pose_residuals")?) {
        None => None,
        Some(p) => {
            let p = p.cast::<PyDict>().map_err(|_| bad("pose_residuals", "is not a dict or null"))?;
            let (rot, _) = floats(py, &item(p, "rotation_deg")?, "pose_residuals.rotation_deg")?;
            let (trans, _) = floats(py, &item(p, "translation_mm")?, "pose_residuals.translation_mm")?;
            if rot.len() != trans.len() {
                return Err(bad("pose_residuals", "have rotation and translation lists of different lengths"));
            }
            Some((rot, trans))
        }
    };
    let trace = match optional(item(d, "trace")?) {
        None => None,
        Some(t) => {
            let (v, shape) = floats(py, &t, "trace")?;
            if !(v.is_empty() || (shape.len() == 3 && shape[1] == 4 && shape[2] == 4)) {
                return Err(bad("trace", "is not a list of 4x4 matrices"));
            }
            Some(v.chunks_exact(16).map(Matrix4::from_row_slice).collect::<Vec<_>>())
        }
    };
    let singular = match optional(item(d, "singular_values")?) {
        None => None,
        Some(v) => Some(floats(py, &v, "singular_values")?.0),
    };
    let obs = item(d, "observability")?;
    let obs = obs.cast::<PyDict>().map_err(|_| bad("observability", "is not a dict"))?;
    let axis: Vec<f64> = item(obs, "dominant_axis")?.extract().map_err(|_| bad("observability", "has no axis"))?;
    if axis.len() != 3 || axis.iter().any(|v| !v.is_finite()) {
        return Err(bad("observability", "dominant_axis is not 3 finite numbers"));
    }
    let observability = PyObservability {
        rotating_motions: item(obs, "rotating_motions")?.extract().map_err(|_| bad("observability", "bad count"))?,
        axis_spread_deg: finite_number(&item(obs, "axis_spread_deg")?, "observability.axis_spread_deg")?,
        dominant_axis: (axis[0], axis[1], axis[2]),
    };
    // Older dicts have no findings.
    let findings = match d.get_item("findings").ok().flatten().and_then(optional) {
        None => Vec::new(),
        Some(list) => list
            .try_iter()
            .map_err(|_| bad("findings", "is not a list"))?
            .map(|f| f.ok().as_ref().and_then(FindingRow::from_dict))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| bad("findings", "has an entry without severity, code and message strings"))?,
    };
    let to_py_err = |_| bad("observability", "could not be stored");
    let cal = PyCalibration {
        x,
        y,
        scale,
        scale_sigma,
        setup,
        method,
        iterations,
        n_poses,
        n_motions: pairs.len(),
        robust: robust.map(Box::new),
        refinement: refinement.map(Box::new),
        findings,
        pixels: pixels.map(Box::new),
        live: None,
        motion_pairs: PyOnceLock::new(),
        residuals: PyOnceLock::new(),
        pose_residuals: PyOnceLock::new(),
        trace: PyOnceLock::new(),
        singular_values: PyOnceLock::new(),
        observability: PyOnceLock::new(),
        diagnostics: PyOnceLock::new(),
    };
    // Fresh cells: `set` cannot find them full.
    let _ = cal.motion_pairs.set(py, pairs);
    let _ = cal.residuals.set(py, Py::new(py, PyResiduals::new(rot, trans)).map_err(to_py_err)?);
    let pose = match pose_residuals {
        Some((rot, trans)) => Some(Py::new(py, PyResiduals::new(rot, trans)).map_err(to_py_err)?),
        None => None,
    };
    let _ = cal.pose_residuals.set(py, pose);
    let _ = cal.trace.set(py, trace);
    let _ = cal.singular_values.set(py, singular);
    let _ = cal.observability.set(py, Py::new(py, observability).map_err(to_py_err)?);
    Ok(cal)
}

/// A JSON-ready dict of `cal`, tagged with the current [`FORMAT`].
pub(crate) fn to_dict<'py>(cal: &PyCalibration, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let tolist = |obj: Bound<'py, PyAny>| obj.call_method0("tolist");
    d.set_item("format", FORMAT)?;
    d.set_item("X", tolist(cal.x(py).into_any())?)?;
    match cal.y(py) {
        Some(y) => d.set_item("Y", tolist(y.into_any())?)?,
        None => d.set_item("Y", py.None())?,
    }
    d.set_item("scale", cal.scale)?;
    d.set_item("scale_sigma", cal.scale_sigma)?;
    d.set_item("setup", cal.setup.as_deref())?;
    d.set_item("method", &cal.method)?;
    d.set_item("iterations", cal.iterations)?;
    d.set_item("n_poses", cal.n_poses)?;
    d.set_item("n_motions", cal.n_motions)?;
    d.set_item("translation_mm", tolist(cal.translation_mm(py).into_any())?)?;
    d.set_item("quaternion_wxyz", tolist(cal.quaternion_wxyz(py).into_any())?)?;
    d.set_item("motion_pairs", tolist(cal.motion_pairs(py)?.into_any())?)?;
    let res = cal.residuals(py)?;
    let res = res.bind(py).get();
    let rd = PyDict::new(py);
    rd.set_item("rotation_deg", PyList::new(py, &res.rotation)?)?;
    rd.set_item("translation_mm", PyList::new(py, &res.translation)?)?;
    rd.set_item("summary", summary_dict(py, res)?)?;
    d.set_item("residuals", rd)?;
    match cal.pose_residuals(py)? {
        Some(p) => {
            let p = p.bind(py).get();
            let pd = PyDict::new(py);
            pd.set_item("rotation_deg", PyList::new(py, &p.rotation)?)?;
            pd.set_item("translation_mm", PyList::new(py, &p.translation)?)?;
            pd.set_item("summary", summary_dict(py, p)?)?;
            d.set_item("pose_residuals", pd)?;
        }
        None => d.set_item("pose_residuals", py.None())?,
    }
    match cal.trace(py)? {
        Some(t) => d.set_item("trace", tolist(t.into_any())?)?,
        None => d.set_item("trace", py.None())?,
    }
    match cal.singular_values(py)? {
        Some(s) => d.set_item("singular_values", tolist(s.into_any())?)?,
        None => d.set_item("singular_values", py.None())?,
    }
    d.set_item("observability", cal.observability(py)?.bind(py).get().to_dict(py)?)?;
    match &cal.robust {
        Some(r) => d.set_item("robust", r.to_dict(py)?)?,
        None => d.set_item("robust", py.None())?,
    }
    match &cal.refinement {
        Some(r) => d.set_item("refinement", r.to_dict(py)?)?,
        None => d.set_item("refinement", py.None())?,
    }
    match &cal.pixels {
        Some(p) => d.set_item("reprojection", p.to_dict(py)?)?,
        None => d.set_item("reprojection", py.None())?,
    }
    let findings: Vec<_> = cal.findings.iter().map(|f| f.to_dict(py)).collect::<PyResult<_>>()?;
    d.set_item("findings", PyList::new(py, findings)?)?;
    Ok(d)
}
