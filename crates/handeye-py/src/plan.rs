//! `handeye._core.PoseModel` (X, Y, their covariance and the noise model, to plan from) and the
//! planner's functions (crates/handeye/src/plan/mod.rs); `handeye.suggest_poses`
//! (python/handeye/plan.py) is the user's entry point.

use crate::convert;
use crate::errors::OrPy;
use handeye::information::PoseModel;
use handeye::motion::pose_from_matrix;
use handeye::{Error, Location, Setup};
use nalgebra::{Isometry3, Matrix4, Matrix6};
use numpy::ndarray::Array2;
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::str::FromStr;

/// Robot poses `(M, 4, 4)` as rigid transforms, named `argument[k]` in errors.
fn isometries(py: Python<'_>, value: &Bound<'_, PyAny>, argument: &str) -> Result<Vec<Isometry3<f64>>, Error> {
    let ms = convert::batch(py, value, argument)?;
    ms.iter().enumerate().map(|(k, m)| pose_from_matrix(m, Location::at(argument, k), 1e-2)).collect()
}

/// Per-axis sigmas of a 6 x 6 covariance of X: rotation (deg), translation (mm).
fn sigmas(c: &Matrix6<f64>) -> (Vec<f64>, Vec<f64>) {
    let s = |k: usize| c[(k, k)].max(0.0).sqrt();
    ((0..3).map(|k| s(k).to_degrees()).collect(), (3..6).map(|k| s(k) * 1e3).collect())
}

fn rows<'py>(py: Python<'py>, values: &[Vec<f64>]) -> Bound<'py, PyArray2<f64>> {
    let width = values.first().map_or(3, |v| v.len());
    PyArray2::from_owned_array(py, Array2::from_shape_fn((values.len(), width), |(i, j)| values[i][j]))
}

/// X and Y with their covariance and the noise model: what the next pose is planned from.
#[pyclass(frozen, module = "handeye._core", name = "PoseModel")]
pub struct PyPoseModel {
    inner: PoseModel,
}

impl PyPoseModel {
    /// Wraps a model.
    pub fn new(inner: PoseModel) -> Self {
        Self { inner }
    }
}

#[pymethods]
impl PyPoseModel {
    /// (4, 4) X.
    #[getter(X)]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::matrix_to_py(py, &self.inner.x.to_homogeneous())
    }
    /// (4, 4) Y: base_T_target (eye-in-hand) or flange_T_target (eye-to-hand).
    #[getter(Y)]
    fn y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::matrix_to_py(py, &self.inner.y.to_homogeneous())
    }
    /// "eye_in_hand" or "eye_to_hand".
    #[getter]
    fn setup(&self) -> &'static str {
        self.inner.setup.as_str()
    }
    /// (12, 12) covariance of (w_x, v_x, w_y, v_y): radians and metres.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let c = &self.inner.covariance;
        PyArray2::from_owned_array(py, Array2::from_shape_fn((12, 12), |(i, j)| c[(i, j)]))
    }
    /// (3,) one sigma of X's rotation per axis, degrees.
    #[getter]
    fn sigma_rotation_deg(&self) -> Vec<f64> {
        sigmas(&self.inner.covariance_x()).0
    }
    /// (3,) one sigma of X's translation per axis, millimetres.
    #[getter]
    fn sigma_translation_mm(&self) -> Vec<f64> {
        sigmas(&self.inner.covariance_x()).1
    }

    /// (M, 4, 4) camera_T_target that X and Y predict for robot poses base_T_flange (M, 4, 4).
    fn predicted_camera_poses<'py>(
        &self,
        py: Python<'py>,
        candidates: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let cands = isometries(py, candidates, "candidates").or_py(py)?;
        let predicted: Vec<Matrix4<f64>> =
            cands.iter().map(|c| self.inner.predicted_camera(c).to_homogeneous()).collect();
        Ok(convert::matrices_to_py(py, &predicted))
    }

    /// Greedy D-optimal choice of k candidates (M, 4, 4) from the model and the robot poses
    /// `recorded` (N, 4, 4) it was estimated from; `allowed`: (M,) bool or None. A dict of
    /// indices, predicted sigmas (k, 3) after each, gains (nats), the current sigmas (the model's)
    /// and the planned ones (the planner's prediction for the recorded poses); `planning_noise`:
    /// "typical" or "calibration" (crates/handeye/src/plan/mod.rs, `PlanningNoise`).
    #[pyo3(signature = (recorded, candidates, k=1, allowed=None, planning_noise="calibration"))]
    fn suggest<'py>(
        &self,
        py: Python<'py>,
        recorded: &Bound<'py, PyAny>,
        candidates: &Bound<'py, PyAny>,
        k: usize,
        allowed: Option<Vec<bool>>,
        planning_noise: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let choice = handeye::plan::PlanningNoise::from_str(planning_noise).or_py(py)?;
        let recorded = isometries(py, recorded, "robot_poses").or_py(py)?;
        let cands = isometries(py, candidates, "candidates").or_py(py)?;
        let model = &self.inner;
        let s =
            py.detach(|| handeye::plan::suggest(model, &recorded, &cands, k, allowed.as_deref(), choice)).or_py(py)?;
        let (rot, trans): (Vec<Vec<f64>>, Vec<Vec<f64>>) = s.predicted_covariance_x.iter().map(sigmas).unzip();
        let (now_r, now_t) = sigmas(&s.current_covariance_x);
        let (planned_r, planned_t) = sigmas(&s.planned_covariance_x);
        let d = PyDict::new(py);
        d.set_item("indices", s.indices.clone())?;
        d.set_item("predicted_sigma_rotation_deg", rows(py, &rot))?;
        d.set_item("predicted_sigma_translation_mm", rows(py, &trans))?;
        d.set_item("gains", s.gains.clone())?;
        d.set_item("sigma_rotation_deg", now_r)?;
        d.set_item("sigma_translation_mm", now_t)?;
        d.set_item("planned_sigma_rotation_deg", planned_r)?;
        d.set_item("planned_sigma_translation_mm", planned_t)?;
        Ok(d)
    }
}

/// The planning model of poses (N, 4, 4) calibrated with `calibrate`'s options.
#[pyfunction]
#[pyo3(signature = (robot_poses, camera_poses, *, setup, method="robust", inner_method="daniilidis", robust=None, pairs="all", max_iterations=None, tolerance=1e-10, rotation_tolerance=1e-2, refine=None, check=true))]
#[allow(clippy::too_many_arguments)]
pub fn pose_model(
    py: Python<'_>,
    robot_poses: &Bound<'_, PyAny>,
    camera_poses: &Bound<'_, PyAny>,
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
) -> PyResult<PyPoseModel> {
    let prepared = (|| -> Result<_, Error> {
        let setup = Setup::from_str(setup)?;
        let opts = crate::options(
            py,
            method,
            inner_method,
            robust,
            pairs,
            None,
            max_iterations,
            tolerance,
            rotation_tolerance,
            false,
            refine,
            check,
        )?;
        let (robot, camera) = convert::pose_pair(py, robot_poses, camera_poses)?;
        Ok((setup, opts, robot, camera))
    })();
    let (setup, opts, robot, camera) = prepared.or_py(py)?;
    let model = py.detach(|| handeye::plan::model_from_poses(&robot, &camera, setup, &opts)).or_py(py)?;
    Ok(PyPoseModel::new(model))
}

/// Greedy choice of k candidates (M, 4, 4) by the spread of the robot's rotation axes over the
/// recorded robot poses (N >= 1, (N, 4, 4)): the first poses, before they determine X
/// (crates/handeye/src/plan/spread.rs). A dict of indices and the axis scatter's eigenvalues
/// (k, 3), ascending, after each.
#[pyfunction]
#[pyo3(signature = (recorded, candidates, *, setup, k=1, allowed=None))]
pub fn spread_poses<'py>(
    py: Python<'py>,
    recorded: &Bound<'py, PyAny>,
    candidates: &Bound<'py, PyAny>,
    setup: &str,
    k: usize,
    allowed: Option<Vec<bool>>,
) -> PyResult<Bound<'py, PyDict>> {
    let setup = Setup::from_str(setup).or_py(py)?;
    let recorded = isometries(py, recorded, "robot_poses").or_py(py)?;
    let cands = isometries(py, candidates, "candidates").or_py(py)?;
    let s = py.detach(|| handeye::plan::suggest_spread(&recorded, setup, &cands, k, allowed.as_deref())).or_py(py)?;
    let spread: Vec<Vec<f64>> = s.spread.iter().map(|e| e.to_vec()).collect();
    let d = PyDict::new(py);
    d.set_item("indices", s.indices.clone())?;
    d.set_item("spread", rows(py, &spread))?;
    Ok(d)
}

/// `count` seeded robot poses around `start` (4, 4): rotated about the flange's axes (about
/// `pivot`, a flange-frame point in metres, when given) by up to `rotation_deg`, shifted in the
/// base frame by up to `translation_mm` per axis.
#[pyfunction]
#[pyo3(signature = (start, *, rotation_deg=25.0, translation_mm=100.0, count=500, seed=0, pivot=None))]
pub fn candidate_poses<'py>(
    py: Python<'py>,
    start: &Bound<'py, PyAny>,
    rotation_deg: f64,
    translation_mm: f64,
    count: usize,
    seed: u64,
    pivot: Option<[f64; 3]>,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    let run = || -> Result<Vec<Matrix4<f64>>, Error> {
        let m = convert::matrix(&convert::float_array(py, start, "start")?, "start")?;
        let start = pose_from_matrix(&m, Location::whole("start"), 1e-2)?;
        let pivot = pivot.map(nalgebra::Vector3::from);
        let poses = handeye::plan::candidate_poses(
            &start,
            rotation_deg.to_radians(),
            translation_mm * 1e-3,
            count,
            seed,
            pivot,
        )?;
        Ok(poses.iter().map(|p| p.to_homogeneous()).collect())
    };
    let poses = run().or_py(py)?;
    Ok(convert::matrices_to_py(py, &poses))
}
