//! `handeye._core.Calibrator`: the streaming calibrator (crates/handeye/src/stream.rs). Its
//! `add` and `check` return plain dicts, which `handeye.Calibrator` (python/handeye/stream.py)
//! turns into `Update` and `DriftCheck`.

use crate::calibration::PyCalibration;
use crate::convert;
use crate::errors::{self, OrPy};
use crate::plan::PyPoseModel;
use handeye::stream::{Calibrator, DriftCheck, StreamOptions, Update};
use handeye::{Error, Location, Setup};
use nalgebra::{Isometry3, Matrix4, Vector3};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::str::FromStr;

/// A number or None from Python, as the argument `name` (an error names it).
fn optional_number(value: Option<&Bound<'_, PyAny>>, name: &str, index: usize) -> Result<Option<f64>, Error> {
    let Some(v) = value.filter(|v| !v.is_none()) else { return Ok(None) };
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(Error::invalid(Location::at(name, index), "is a bool", "pass a time in seconds, or None"));
    }
    v.extract::<f64>().map(Some).map_err(|_| {
        Error::invalid(Location::at(name, index), format!("is {v}, not a number"), "pass a time in seconds, or None")
    })
}

/// `(deg, mm)` from Python as `(rad, m)`.
fn pair(value: (f64, f64)) -> (f64, f64) {
    (value.0.to_radians(), value.1 * 1e-3)
}

fn vector_deg(v: &Vector3<f64>) -> Vec<f64> {
    v.iter().map(|a| a.to_degrees()).collect()
}

fn vector_mm(v: &Vector3<f64>) -> Vec<f64> {
    v.iter().map(|a| a * 1e3).collect()
}

fn matrix<'py>(py: Python<'py>, x: &Isometry3<f64>) -> Bound<'py, PyAny> {
    convert::matrix_to_py(py, &x.to_homogeneous()).into_any()
}

/// An `Update` as a dict (degrees and millimetres).
fn update_dict<'py>(py: Python<'py>, u: &Update, stamp: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("index", u.index)?;
    d.set_item("n_poses", u.n_poses)?;
    d.set_item("ready", u.ready)?;
    d.set_item("X", u.x.as_ref().map(|x| matrix(py, x)))?;
    d.set_item("sigma_rotation_deg", u.sigma_rotation.as_ref().map(|v| convert::vector_to_py(py, vector_deg(v))))?;
    d.set_item("sigma_translation_mm", u.sigma_translation.as_ref().map(|v| convert::vector_to_py(py, vector_mm(v))))?;
    d.set_item("outlier", u.outlier)?;
    d.set_item("statistic", u.statistic)?;
    d.set_item("threshold", u.threshold.is_finite().then_some(u.threshold))?;
    d.set_item("message", &u.message)?;
    d.set_item("full_run", u.full_run)?;
    d.set_item("stamp", stamp)?;
    Ok(d)
}

fn drift_dict<'py>(py: Python<'py>, c: &DriftCheck) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("moved", c.moved)?;
    d.set_item("rotation_deg", c.rotation.to_degrees())?;
    d.set_item("translation_mm", c.translation * 1e3)?;
    d.set_item("statistic", c.statistic)?;
    d.set_item("threshold", c.threshold)?;
    d.set_item("n_poses", c.poses)?;
    d.set_item("X_moved", matrix(py, &c.x_moved))?;
    Ok(d)
}

/// One pose or a run of them: a (4, 4) array is one pose, (K, 4, 4) a run.
fn poses(py: Python<'_>, value: &Bound<'_, PyAny>, name: &str) -> Result<Vec<Matrix4<f64>>, Error> {
    let array = convert::float_array(py, value, name)?;
    if array.as_array().ndim() == 2 {
        return Ok(vec![convert::matrix(&array, name)?]);
    }
    convert::matrices(&array, name)
}

/// The streaming calibrator of crates/handeye/src/stream.rs; use `handeye.Calibrator`.
#[pyclass(module = "handeye._core", name = "Calibrator")]
pub struct PyCalibrator {
    inner: Calibrator,
}

#[pymethods]
impl PyCalibrator {
    #[new]
    #[pyo3(signature = (*, setup, method="robust", inner_method="daniilidis", robust=None, pairs="all", max_iterations=None, tolerance=1e-10, rotation_tolerance=1e-2, refine=None, check=true, ready_sigma_deg_mm=(0.1, 1.0), false_alarm=0.01, outlier_probability=1e-3))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        setup: &str,
        method: &str,
        inner_method: &str,
        robust: Option<&Bound<'_, PyAny>>,
        pairs: &str,
        max_iterations: Option<&Bound<'_, PyAny>>,
        tolerance: f64,
        rotation_tolerance: f64,
        refine: Option<&Bound<'_, PyAny>>,
        check: bool,
        ready_sigma_deg_mm: (f64, f64),
        false_alarm: f64,
        outlier_probability: f64,
    ) -> PyResult<Self> {
        let build = || -> Result<Calibrator, Error> {
            let setup = Setup::from_str(setup)?;
            let calibrate = crate::options(
                py,
                method,
                inner_method,
                robust,
                pairs,
                None,
                max_iterations,
                tolerance,
                rotation_tolerance,
                true,
                refine,
                check,
            )?;
            let (ready_rotation, ready_translation) = pair(ready_sigma_deg_mm);
            let options =
                StreamOptions { calibrate, ready_rotation, ready_translation, false_alarm, outlier_probability };
            // The core names its fields; here they are one argument.
            let name_of = |field: &str| field.starts_with("ready_").then(|| "ready_sigma_deg_mm".to_string());
            Calibrator::new(setup, options).map_err(|e| errors::renamed(e, name_of))
        };
        Ok(Self { inner: build().or_py(py)? })
    }

    /// Offers one pose pair; returns the update as a dict.
    #[pyo3(signature = (base_T_flange, camera_T_target, stamp=None))]
    #[allow(non_snake_case)]
    fn add<'py>(
        &mut self,
        py: Python<'py>,
        base_T_flange: &Bound<'py, PyAny>,
        camera_T_target: &Bound<'py, PyAny>,
        stamp: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let index = self.inner.len() + self.inner.refused();
        let prepared = (|| -> Result<_, Error> {
            let robot = convert::matrix(&convert::float_array(py, base_T_flange, "base_T_flange")?, "base_T_flange")?;
            let camera =
                convert::matrix(&convert::float_array(py, camera_T_target, "camera_T_target")?, "camera_T_target")?;
            Ok((robot, camera, optional_number(stamp, "stamp", index)?))
        })();
        let (robot, camera, stamp) = match prepared {
            Ok(p) => p,
            Err(e) => return Err(errors::to_py(py, e)),
        };
        let inner = &mut self.inner;
        let update = py.detach(|| inner.add(&robot, &camera, stamp)).or_py(py)?;
        update_dict(py, &update, stamp)
    }

    /// The state as the last add reported it.
    fn status<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        update_dict(py, &self.inner.status(), self.inner.stamps().last().copied().flatten())
    }

    /// `calibrate` on every pose accepted.
    fn result(&mut self, py: Python<'_>) -> PyResult<PyCalibration> {
        let n = self.inner.len();
        let inner = &mut self.inner;
        let cal = py.detach(|| inner.result()).or_py(py)?;
        crate::warned(py, PyCalibration::live(cal, Some(n)))
    }

    /// The drift test of one pose ((4, 4) arrays) or a run ((K, 4, 4)), as a dict.
    #[allow(non_snake_case)]
    fn check<'py>(
        &self,
        py: Python<'py>,
        base_T_flange: &Bound<'py, PyAny>,
        camera_T_target: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let run = || -> Result<DriftCheck, Error> {
            let robot = poses(py, base_T_flange, "base_T_flange")?;
            let camera = poses(py, camera_T_target, "camera_T_target")?;
            self.inner.check(&robot, &camera)
        };
        drift_dict(py, &run().or_py(py)?)
    }

    /// Forgets every pose and warm-starts from x0 (default: the current X).
    #[pyo3(signature = (x0=None, keep_target=true))]
    fn restart(&mut self, py: Python<'_>, x0: Option<&Bound<'_, PyAny>>, keep_target: bool) -> PyResult<()> {
        let mut run = || -> Result<(), Error> {
            let x0 = x0.filter(|v| !v.is_none()).map(|v| convert::matrix(&convert::float_array(py, v, "x0")?, "x0"));
            let x0 = x0.transpose()?;
            self.inner.restart(x0.as_ref(), keep_target)
        };
        run().or_py(py)
    }

    /// The current X, Y, covariance and noise model for planning, or None without an estimate.
    fn model(&self) -> Option<PyPoseModel> {
        self.inner.model().cloned().map(PyPoseModel::new)
    }

    /// Poses accepted since the start or the last restart.
    #[getter]
    fn n_poses(&self) -> usize {
        self.inner.len()
    }

    /// Poses refused since the start or the last restart.
    #[getter]
    fn refused(&self) -> usize {
        self.inner.refused()
    }

    /// "eye_in_hand" or "eye_to_hand".
    #[getter]
    fn setup(&self) -> &'static str {
        self.inner.setup().as_str()
    }

    /// (N, 4, 4) base_T_flange of the poses accepted.
    #[getter]
    fn robot_poses<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray3<f64>> {
        convert::matrices_to_py(py, self.inner.poses().0)
    }

    /// (N, 4, 4) camera_T_target of the poses accepted.
    #[getter]
    fn camera_poses<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray3<f64>> {
        convert::matrices_to_py(py, self.inner.poses().1)
    }

    /// (N,) bool: the poses flagged as disagreeing with the rest.
    #[getter]
    fn flagged(&self) -> Vec<bool> {
        self.inner.flagged().to_vec()
    }

    /// The stamps given with the accepted poses (None where none was given).
    #[getter]
    fn stamps(&self) -> Vec<Option<f64>> {
        self.inner.stamps().to_vec()
    }

    /// The settings: ready_sigma_deg_mm, false_alarm, outlier_probability.
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = self.inner.options();
        let d = PyDict::new(py);
        d.set_item("ready_sigma_deg_mm", (o.ready_rotation.to_degrees(), o.ready_translation * 1e3))?;
        d.set_item("false_alarm", o.false_alarm)?;
        d.set_item("outlier_probability", o.outlier_probability)?;
        Ok(d)
    }
}
