//! `handeye.Calibration`, `handeye.Residuals` and `handeye.Observability`: Python classes backed
//! by Rust. A calibration computed here keeps its motions and computes residuals, pose indices,
//! the iteration trace, singular values and observability on first access, so that a caller who
//! wants only X pays for nothing else. One restored by `from_dict` holds the stored values.

use crate::convert;
use crate::diagnostics::{FindingRow, PyDiagnostics};
use crate::robust::PyRobustReport;
use handeye::residuals::Summary;
use handeye::{Calibration, Error, Location};
use nalgebra::{Matrix3, Matrix4, Matrix6, Rotation3, UnitQuaternion};
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList};

/// What the refinement reports: the 6 x 6 covariance of X (row-major), the noise model behind
/// the weights, the loss and each observation's weight.
#[derive(Clone, Debug)]
struct Refined {
    covariance_x: Vec<f64>,
    noise_rotation_deg: f64,
    noise_translation_mm: f64,
    /// Per axis: rotation about x, y, z (deg), translation along x, y, z (mm).
    noise_axes: Vec<f64>,
    robot_noise_rotation_deg: f64,
    robot_noise_translation_mm: f64,
    noise_estimated: bool,
    chi2_per_dof: Option<f64>,
    loss: String,
    iterations: usize,
    /// Per pose (or motion) of the caller: its weight in the refinement, None if left out.
    weights: Vec<Option<f64>>,
    small_sample_factor: f64,
}

impl Refined {
    /// `total`: how many poses (or motions) the caller gave.
    fn of(r: &handeye::refine::Refinement, total: usize) -> Self {
        let mut weights = vec![None; total];
        for (&i, &w) in r.indices.iter().zip(&r.weights) {
            if let Some(slot) = weights.get_mut(i) {
                *slot = Some(w);
            }
        }
        let c = r.covariance_x();
        Refined {
            covariance_x: (0..36).map(|k| c[(k / 6, k % 6)]).collect(),
            noise_rotation_deg: r.noise.camera_rotation.to_degrees(),
            noise_translation_mm: r.noise.camera_translation * 1e3,
            noise_axes: r
                .noise
                .camera_axes
                .iter()
                .enumerate()
                .map(|(k, v)| if k < 3 { v.to_degrees() } else { v * 1e3 })
                .collect(),
            robot_noise_rotation_deg: r.noise.robot_rotation.to_degrees(),
            robot_noise_translation_mm: r.noise.robot_translation * 1e3,
            noise_estimated: r.noise.estimated,
            chi2_per_dof: Some(r.noise.chi2_per_dof),
            loss: r.loss.as_str().to_owned(),
            iterations: r.iterations,
            weights,
            small_sample_factor: r.small_sample_factor,
        }
    }

    fn sigma(&self, k: usize) -> f64 {
        self.covariance_x.get(7 * k).copied().unwrap_or(f64::NAN).max(0.0).sqrt()
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rd = PyDict::new(py);
        rd.set_item("covariance_x", PyList::new(py, &self.covariance_x)?)?;
        rd.set_item("noise_rotation_deg", self.noise_rotation_deg)?;
        rd.set_item("noise_translation_mm", self.noise_translation_mm)?;
        rd.set_item("noise_axes_deg_mm", PyList::new(py, &self.noise_axes)?)?;
        rd.set_item("robot_noise_rotation_deg", self.robot_noise_rotation_deg)?;
        rd.set_item("robot_noise_translation_mm", self.robot_noise_translation_mm)?;
        rd.set_item("noise_estimated", self.noise_estimated)?;
        rd.set_item("chi2_per_dof", self.chi2_per_dof)?;
        rd.set_item("loss", &self.loss)?;
        rd.set_item("iterations", self.iterations)?;
        rd.set_item("weights", PyList::new(py, &self.weights)?)?;
        rd.set_item("small_sample_factor", self.small_sample_factor)?;
        Ok(rd)
    }
}

/// Format tag written by `to_dict` and required by `from_dict`.
pub const FORMAT: &str = "handeye.calibration/1";

fn summary_dict<'py>(py: Python<'py>, r: &PyResiduals) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (rot, trans) = (Summary::of(&r.rotation), Summary::of(&r.translation));
    d.set_item("rotation_deg_rms", rot.rms)?;
    d.set_item("rotation_deg_median", rot.median)?;
    d.set_item("rotation_deg_max", rot.max)?;
    d.set_item("translation_mm_rms", trans.rms)?;
    d.set_item("translation_mm_median", trans.median)?;
    d.set_item("translation_mm_max", trans.max)?;
    Ok(d)
}

/// Per-motion disagreement between `A @ X` and `X @ B`.
///
/// `rotation_deg`: geodesic angle between the rotations of A X and X B, degrees, one per motion.
/// `translation_mm`: norm of the difference of their translations, millimetres, one per motion.
#[pyclass(frozen, module = "handeye", name = "Residuals")]
pub struct PyResiduals {
    rotation: Vec<f64>,
    translation: Vec<f64>,
}

impl PyResiduals {
    fn new(rotation_deg: Vec<f64>, translation_mm: Vec<f64>) -> Self {
        Self { rotation: rotation_deg, translation: translation_mm }
    }

    /// The library's residuals (radians, metres) in the report units (degrees, millimetres).
    fn from_library(r: &handeye::residuals::Residuals) -> Self {
        Self::new(
            r.rotation.iter().map(|v| v.to_degrees()).collect(),
            r.translation.iter().map(|v| v * 1000.0).collect(),
        )
    }
}

#[pymethods]
impl PyResiduals {
    /// (M,) rotation residuals in degrees (a new array on each access).
    #[getter]
    fn rotation_deg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector_to_py(py, self.rotation.clone())
    }
    /// (M,) translation residuals in millimetres (a new array on each access).
    #[getter]
    fn translation_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        convert::vector_to_py(py, self.translation.clone())
    }
    /// Root mean square of the rotation residuals (deg).
    #[getter]
    fn rotation_deg_rms(&self) -> f64 {
        Summary::of(&self.rotation).rms
    }
    /// Median rotation residual (deg).
    #[getter]
    fn rotation_deg_median(&self) -> f64 {
        Summary::of(&self.rotation).median
    }
    /// Largest rotation residual (deg).
    #[getter]
    fn rotation_deg_max(&self) -> f64 {
        Summary::of(&self.rotation).max
    }
    /// Root mean square of the translation residuals (mm).
    #[getter]
    fn translation_mm_rms(&self) -> f64 {
        Summary::of(&self.translation).rms
    }
    /// Median translation residual (mm).
    #[getter]
    fn translation_mm_median(&self) -> f64 {
        Summary::of(&self.translation).median
    }
    /// Largest translation residual (mm).
    #[getter]
    fn translation_mm_max(&self) -> f64 {
        Summary::of(&self.translation).max
    }
    /// rms, median and max of both residuals, as a dict.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        summary_dict(py, self)
    }
    fn __len__(&self) -> usize {
        self.rotation.len()
    }
    fn __repr__(&self) -> String {
        let (r, t) = (Summary::of(&self.rotation), Summary::of(&self.translation));
        format!(
            "Residuals(rotation_deg rms={:.4} max={:.4}, translation_mm rms={:.4} max={:.4}, motions={})",
            r.rms,
            r.max,
            t.rms,
            t.max,
            self.rotation.len()
        )
    }
}

/// How well the camera rotation axes cover directions (what makes X determinable).
///
/// `rotating_motions`: motions that rotate the camera by more than 1 degree.
/// `axis_spread_deg`: spread of their rotation axes (for two axes, the angle between them).
/// `dominant_axis`: the dominant rotation axis, camera frame (sign arbitrary).
#[pyclass(frozen, module = "handeye", name = "Observability")]
pub struct PyObservability {
    #[pyo3(get)]
    rotating_motions: usize,
    #[pyo3(get)]
    axis_spread_deg: f64,
    #[pyo3(get)]
    dominant_axis: (f64, f64, f64),
}

#[pymethods]
impl PyObservability {
    /// As a JSON-ready dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("rotating_motions", self.rotating_motions)?;
        d.set_item("axis_spread_deg", self.axis_spread_deg)?;
        let (x, y, z) = self.dominant_axis;
        d.set_item("dominant_axis", vec![x, y, z])?;
        Ok(d)
    }
    fn __repr__(&self) -> String {
        format!(
            "Observability(rotating_motions={}, axis_spread_deg={:.3})",
            self.rotating_motions, self.axis_spread_deg
        )
    }
}

/// The result of a calibration.
///
/// Attributes:
///     X: (4, 4) float64: flange_T_camera (eye-in-hand), base_T_camera (eye-to-hand), or the X of
///         A X = X B for `solve_axxb` (setup None). Translation in metres.
///     setup: "eye_in_hand", "eye_to_hand" or None.
///     method: the method's name ("robust" or a solver's).
///     robust: `RobustReport` of what method="robust" selected and rejected, else None;
///         pose_inliers / motion_inliers: its per-pose and per-motion masks, else None.
///     iterations: iterations run (iterative methods), else None.
///     n_poses: absolute pose pairs given (None for `solve_axxb`).
///     n_motions: relative motions used.
///     motion_pairs: (M, 2) int64, the (i, j) pose indices of each motion.
///     residuals: per-motion `Residuals` of A X = X B.
///     trace: (K, 4, 4) X after each iteration (iterative methods), else None.
///     singular_values: (8,) singular values of Daniilidis' 6M x 8 system for these motions,
///         largest first (sigma_1 / sigma_6 is seed 001's condition number).
///     observability: rotation-axis coverage of the motions.
///
/// Everything but X is computed on first access. `to_dict` / `to_json` and `from_dict` /
/// `from_json` round-trip it exactly.
#[pyclass(frozen, module = "handeye", name = "Calibration")]
pub struct PyCalibration {
    x: Matrix4<f64>,
    y: Option<Matrix4<f64>>,
    scale: Option<f64>,
    setup: Option<String>,
    method: String,
    iterations: Option<usize>,
    n_poses: Option<usize>,
    n_motions: usize,
    robust: Option<PyRobustReport>,
    refinement: Option<Refined>,
    findings: Vec<FindingRow>,
    live: Option<Calibration>,
    motion_pairs: PyOnceLock<Vec<(usize, usize)>>,
    residuals: PyOnceLock<Py<PyResiduals>>,
    pose_residuals: PyOnceLock<Option<Py<PyResiduals>>>,
    trace: PyOnceLock<Option<Vec<Matrix4<f64>>>>,
    singular_values: PyOnceLock<Option<Vec<f64>>>,
    observability: PyOnceLock<Py<PyObservability>>,
    diagnostics: PyOnceLock<Py<PyDiagnostics>>,
}

impl PyCalibration {
    /// Wraps a calibration computed by the library.
    pub fn live(cal: Calibration, n_poses: Option<usize>) -> Self {
        Self {
            x: cal.x.to_homogeneous(),
            y: cal.solution.y.map(|y| y.to_homogeneous()),
            scale: cal.solution.scale,
            setup: cal.setup.map(|s| s.as_str().to_owned()),
            method: if cal.robust.is_some() { crate::ROBUST.to_owned() } else { cal.method.as_str().to_owned() },
            iterations: cal.solution.iterations,
            n_poses,
            n_motions: cal.motions.len(),
            robust: cal.robust.as_ref().map(|r| PyRobustReport::from_library(r, cal.method.as_str())),
            refinement: cal.refinement.as_ref().map(|r| Refined::of(r, n_poses.unwrap_or(cal.motions.len()))),
            findings: crate::diagnostics::quick_findings(&cal),
            live: Some(cal),
            motion_pairs: PyOnceLock::new(),
            residuals: PyOnceLock::new(),
            pose_residuals: PyOnceLock::new(),
            trace: PyOnceLock::new(),
            singular_values: PyOnceLock::new(),
            observability: PyOnceLock::new(),
            diagnostics: PyOnceLock::new(),
        }
    }

    /// The warnings among the quick findings (what `calibrate` warns about).
    pub fn warnings(&self) -> impl Iterator<Item = &str> {
        self.findings.iter().filter(|f| f.severity == "warning").map(|f| f.message.as_str())
    }

    fn rotation_quaternion(&self) -> UnitQuaternion<f64> {
        let m = self.x;
        let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r))
    }

    /// The value in `cell`, made from the live calibration on first use. Stored calibrations
    /// have every cell filled by `from_dict`, so an empty cell without one is an internal error.
    fn lazy<'a, T>(
        &self,
        py: Python<'_>,
        cell: &'a PyOnceLock<T>,
        make: impl FnOnce(&Calibration) -> PyResult<T>,
    ) -> PyResult<&'a T> {
        cell.get_or_try_init(py, || match &self.live {
            Some(cal) => make(cal),
            None => Err(pyo3::exceptions::PyRuntimeError::new_err(
                "handeye internal error: a restored Calibration is missing a value; please report it",
            )),
        })
    }
}

#[pymethods]
impl PyCalibration {
    /// (4, 4) float64: the estimate of X (a new array on each access: the result cannot be
    /// changed through it).
    #[getter(X)]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::matrix_to_py(py, &self.x)
    }
    /// (4, 4) float64 Y for robot-world methods ("shah", "li"): base_T_target
    /// (eye-in-hand) or flange_T_target (eye-to-hand); None for the others.
    #[getter(Y)]
    fn y<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.y.as_ref().map(|y| convert::matrix_to_py(py, y))
    }
    /// Scale of the camera translations found by "andreff_scale" (metric = scale x given), else None.
    #[getter]
    fn scale(&self) -> Option<f64> {
        self.scale
    }
    /// "eye_in_hand", "eye_to_hand" or None.
    #[getter]
    fn setup(&self) -> Option<&str> {
        self.setup.as_deref()
    }
    /// The solver's name.
    #[getter]
    fn method(&self) -> &str {
        &self.method
    }
    /// What the robust pipeline selected and rejected (`method="robust"`), else None.
    #[getter]
    fn robust(&self) -> Option<PyRobustReport> {
        self.robust.clone()
    }
    /// (N,) bool: pose i is not an outlier (`method="robust"`), else None.
    #[getter]
    fn pose_inliers<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<bool>>> {
        self.robust.as_ref().map(|r| r.pose_inliers_array(py))
    }
    /// (6, 6) covariance of X from the refinement (`refine=True`), else None: rotation first, in
    /// radians, as a perturbation on the right (`R_X exp([w])`, camera frame for eye-in-hand), then
    /// translation in metres in the frame X maps to (flange or base).
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.refinement.as_ref().map(|r| {
            let m = Matrix6::from_row_slice(&r.covariance_x);
            PyArray2::from_owned_array(py, numpy::ndarray::Array2::from_shape_fn((6, 6), |(i, j)| m[(i, j)]))
        })
    }
    /// (3,) one-sigma uncertainty of X's rotation about its axes, degrees (`refine=True`), else None.
    #[getter]
    fn sigma_rotation_deg<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.refinement.as_ref().map(|r| convert::vector_to_py(py, (0..3).map(|k| r.sigma(k).to_degrees()).collect()))
    }
    /// (3,) one-sigma uncertainty of X's translation, millimetres (`refine=True`), else None.
    #[getter]
    fn sigma_translation_mm<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.refinement.as_ref().map(|r| convert::vector_to_py(py, (3..6).map(|k| r.sigma(k) * 1e3).collect()))
    }
    /// The camera pose noise behind the refinement's weights, estimated from its residuals
    /// unless stated: (rotation deg, translation mm), each the RMS over the three axes (per axis
    /// in `refinement["noise_axes_deg_mm"]`), else None.
    #[getter]
    fn noise_estimate(&self) -> Option<(f64, f64)> {
        self.refinement.as_ref().map(|r| (r.noise_rotation_deg, r.noise_translation_mm))
    }
    /// What the refinement did, as a dict (None without one): `loss`, `iterations`, the noise
    /// model (`noise_rotation_deg`, `noise_translation_mm` of the camera, RMS over axes, and
    /// `noise_axes_deg_mm` per axis of the camera frame: about x, y, z, then along x, y, z;
    /// `robot_noise_*`, `noise_estimated`), `chi2_per_dof` (near 1 when the noise model fits; far above 1, the
    /// stated noise is too small), `weights` (per pose, or motion for `solve_axxb`, in the order
    /// given: its weight, below 1 where a robust loss discounted it, None where the robust
    /// pipeline left it out), `small_sample_factor` (how much the covariance was widened because the
    /// noise was estimated from few residuals) and `covariance_x` (36 numbers, row-major).
    #[getter]
    fn refinement<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.refinement.as_ref().map(|r| r.to_dict(py)).transpose()
    }
    /// (M,) bool: motion k agrees with X (`method="robust"`), else None.
    #[getter]
    fn motion_inliers<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<bool>>> {
        self.robust.as_ref().map(|r| r.motion_inliers_array(py))
    }
    /// Iterations run (iterative methods), else None.
    #[getter]
    fn iterations(&self) -> Option<usize> {
        self.iterations
    }
    /// Absolute pose pairs given (None for `solve_axxb`).
    #[getter]
    fn n_poses(&self) -> Option<usize> {
        self.n_poses
    }
    /// Relative motions used.
    #[getter]
    fn n_motions(&self) -> usize {
        self.n_motions
    }
    /// (M, 2) int64: the (i, j) pose indices of each motion.
    #[getter]
    fn motion_pairs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        Ok(convert::pairs_to_py(py, self.lazy(py, &self.motion_pairs, |c| Ok(c.motion_pairs()))?))
    }
    /// Per-motion residuals of A X = X B.
    #[getter]
    fn residuals(&self, py: Python<'_>) -> PyResult<Py<PyResiduals>> {
        Ok(self.lazy(py, &self.residuals, |c| Py::new(py, PyResiduals::from_library(&c.residuals())))?.clone_ref(py))
    }
    /// Per-pose residuals for robot-world methods ("shah", "li"): the fixed transform each pose
    /// predicts (base_T_flange[i] @ X @ camera_T_target[i] eye-in-hand) against Y; else None.
    #[getter]
    fn pose_residuals(&self, py: Python<'_>) -> PyResult<Option<Py<PyResiduals>>> {
        let made = self.lazy(py, &self.pose_residuals, |c| {
            c.pose_residuals().map(|r| Py::new(py, PyResiduals::from_library(&r))).transpose()
        })?;
        Ok(made.as_ref().map(|r| r.clone_ref(py)))
    }
    /// (K, 4, 4) X after each iteration (iterative methods), else None.
    #[getter]
    fn trace<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray3<f64>>>> {
        let t = self.lazy(py, &self.trace, |c| {
            Ok(c.method.is_iterative().then(|| c.solution.trace.iter().map(|t| t.to_homogeneous()).collect()))
        })?;
        Ok(t.as_ref().map(|ms| convert::matrices_to_py(py, ms)))
    }
    /// (8,) singular values of Daniilidis' system T for these motions, largest first.
    #[getter]
    fn singular_values<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        let s =
            self.lazy(py, &self.singular_values, |c| Ok(Some(handeye::conditioning::singular_values(&c.motions))))?;
        Ok(s.as_ref().map(|v| convert::vector_to_py(py, v.clone())))
    }
    /// What the data say about X, in words (`Diagnostics`): observability, uncertainty, weak
    /// directions and what to record next, rejected or discounted poses, and the motions whose
    /// robot and camera screws cannot be consistent.
    #[getter]
    fn diagnostics(&self, py: Python<'_>) -> PyResult<Py<PyDiagnostics>> {
        let singular = self
            .lazy(py, &self.singular_values, |c| Ok(Some(handeye::conditioning::singular_values(&c.motions))))?
            .clone();
        let made = self.diagnostics.get_or_try_init(py, || {
            let d = match &self.live {
                Some(cal) => PyDiagnostics::live(cal, &self.findings, singular),
                None => {
                    let o = self.observability(py)?;
                    let o = o.bind(py).get();
                    PyDiagnostics::restored(&self.findings, singular, o.axis_spread_deg, o.rotating_motions)
                }
            };
            Py::new(py, d)
        })?;
        Ok(made.clone_ref(py))
    }
    /// Rotation-axis coverage of the motions.
    #[getter]
    fn observability(&self, py: Python<'_>) -> PyResult<Py<PyObservability>> {
        Ok(self
            .lazy(py, &self.observability, |c| {
                let o = &c.observability;
                let a = o.dominant_axis();
                let obs = PyObservability {
                    rotating_motions: o.rotating_motions,
                    axis_spread_deg: o.axis_spread.to_degrees(),
                    dominant_axis: (a.x, a.y, a.z),
                };
                Py::new(py, obs)
            })?
            .clone_ref(py))
    }
    /// (3, 3) rotation of X.
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let m = self.x;
        PyArray2::from_owned_array(py, numpy::ndarray::Array2::from_shape_fn((3, 3), |(r, c)| m[(r, c)]))
    }
    /// (3,) translation of X in metres.
    #[getter]
    fn translation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let m = self.x;
        convert::vector_to_py(py, vec![m[(0, 3)], m[(1, 3)], m[(2, 3)]])
    }
    /// (3,) translation of X in millimetres.
    #[getter]
    fn translation_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let m = self.x;
        convert::vector_to_py(py, vec![m[(0, 3)] * 1e3, m[(1, 3)] * 1e3, m[(2, 3)] * 1e3])
    }
    /// Rotation of X as a Hamilton unit quaternion, order (w, x, y, z), w >= 0.
    #[getter]
    fn quaternion_wxyz<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let q = self.rotation_quaternion();
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        convert::vector_to_py(py, vec![s * q.w, s * q.i, s * q.j, s * q.k])
    }
    /// Rotation of X as a Hamilton unit quaternion, order (x, y, z, w) (ROS, SciPy), w >= 0.
    #[getter]
    fn quaternion_xyzw<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let q = self.rotation_quaternion();
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        convert::vector_to_py(py, vec![s * q.i, s * q.j, s * q.k, s * q.w])
    }

    /// A JSON-ready dict; `Calibration.from_dict` restores it exactly.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let tolist = |obj: Bound<'py, PyAny>| obj.call_method0("tolist");
        d.set_item("format", FORMAT)?;
        d.set_item("X", tolist(self.x(py).into_any())?)?;
        match self.y(py) {
            Some(y) => d.set_item("Y", tolist(y.into_any())?)?,
            None => d.set_item("Y", py.None())?,
        }
        d.set_item("scale", self.scale)?;
        d.set_item("setup", self.setup.as_deref())?;
        d.set_item("method", &self.method)?;
        d.set_item("iterations", self.iterations)?;
        d.set_item("n_poses", self.n_poses)?;
        d.set_item("n_motions", self.n_motions)?;
        d.set_item("translation_mm", tolist(self.translation_mm(py).into_any())?)?;
        d.set_item("quaternion_wxyz", tolist(self.quaternion_wxyz(py).into_any())?)?;
        d.set_item("motion_pairs", tolist(self.motion_pairs(py)?.into_any())?)?;
        let res = self.residuals(py)?;
        let res = res.bind(py).get();
        let rd = PyDict::new(py);
        rd.set_item("rotation_deg", PyList::new(py, &res.rotation)?)?;
        rd.set_item("translation_mm", PyList::new(py, &res.translation)?)?;
        rd.set_item("summary", summary_dict(py, res)?)?;
        d.set_item("residuals", rd)?;
        match self.pose_residuals(py)? {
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
        match self.trace(py)? {
            Some(t) => d.set_item("trace", tolist(t.into_any())?)?,
            None => d.set_item("trace", py.None())?,
        }
        match self.singular_values(py)? {
            Some(s) => d.set_item("singular_values", tolist(s.into_any())?)?,
            None => d.set_item("singular_values", py.None())?,
        }
        d.set_item("observability", self.observability(py)?.bind(py).get().to_dict(py)?)?;
        match &self.robust {
            Some(r) => d.set_item("robust", r.to_dict(py)?)?,
            None => d.set_item("robust", py.None())?,
        }
        match &self.refinement {
            Some(r) => d.set_item("refinement", r.to_dict(py)?)?,
            None => d.set_item("refinement", py.None())?,
        }
        let findings: Vec<_> = self.findings.iter().map(|f| f.to_dict(py)).collect::<PyResult<_>>()?;
        d.set_item("findings", PyList::new(py, findings)?)?;
        Ok(d)
    }

    /// Inverse of `to_dict` (derived entries such as `translation_mm` are recomputed, not read).
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<PyCalibration> {
        stored_from_dict(py, d).map_err(|e| crate::errors::to_py(py, e))
    }

    /// JSON text of `to_dict` (floats written with round-trip precision); keyword arguments go to
    /// `json.dumps`.
    #[pyo3(signature = (**kwargs))]
    fn to_json(&self, py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<String> {
        py.import("json")?.call_method("dumps", (self.to_dict(py)?,), kwargs)?.extract()
    }

    /// Inverse of `to_json`.
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<PyCalibration> {
        let d = py.import("json")?.call_method1("loads", (text,))?;
        PyCalibration::from_dict(py, &d)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let m = self.x;
        let what = match self.setup.as_deref() {
            Some("eye_in_hand") => "flange_T_camera",
            Some("eye_to_hand") => "base_T_camera",
            _ => "X",
        };
        let res = self.residuals(py)?;
        let setup = self.setup.as_deref().map_or("None".to_owned(), |s| format!("'{s}'"));
        let iterations = self.iterations.map_or("None".to_owned(), |n| n.to_string());
        Ok(format!(
            "Calibration({what}: t_mm=({:.3}, {:.3}, {:.3}), method='{}', setup={setup}, motions={}, iterations={iterations}, {})",
            m[(0, 3)] * 1e3,
            m[(1, 3)] * 1e3,
            m[(2, 3)] * 1e3,
            self.method,
            self.n_motions,
            res.bind(py).get().__repr__()
        ))
    }
}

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

fn floats(py: Python<'_>, obj: &Bound<'_, PyAny>, key: &str) -> Result<(Vec<f64>, Vec<usize>), Error> {
    let arr = convert::float_array(py, obj, key)?;
    let view = arr.as_array();
    Ok((view.iter().copied().collect(), view.shape().to_vec()))
}

fn optional<'py>(obj: Bound<'py, PyAny>) -> Option<Bound<'py, PyAny>> {
    (!obj.is_none()).then_some(obj)
}

fn stored_from_dict(py: Python<'_>, obj: &Bound<'_, PyAny>) -> Result<PyCalibration, Error> {
    let d = obj.cast::<PyDict>().map_err(|_| bad("format", "the value is not a dict"))?;
    let format: String = item(d, "format")?.extract().map_err(|_| bad("format", "is not a string"))?;
    if format != FORMAT {
        return Err(bad("format", &format!("is {format:?}, expected {FORMAT:?}")));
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
            let (cov, _) = floats(py, &item(r, "covariance_x")?, "refinement.covariance_x")?;
            if cov.len() != 36 {
                return Err(bad("refinement", "covariance_x is not 36 numbers"));
            }
            let number = |key: &str| -> Result<f64, Error> {
                item(r, key)?.extract().map_err(|_| bad("refinement", &format!("{key} is not a number")))
            };
            // Keys added after the first refinement format are optional, with the meaning the
            // older results had (camera noise only, estimated, least squares).
            let present = |key: &str| r.get_item(key).ok().flatten().filter(|v| !v.is_none());
            let optional_number = |key: &str, default: f64| -> Result<f64, Error> {
                present(key).map_or(Ok(default), |v| {
                    v.extract().map_err(|_| bad("refinement", &format!("{key} is not a number")))
                })
            };
            let noise_axes = match present("noise_axes_deg_mm") {
                Some(w) => floats(py, &w, "refinement.noise_axes_deg_mm")?.0,
                None => Vec::new(),
            };
            let weights: Vec<Option<f64>> = match present("weights") {
                Some(w) => w.extract().map_err(|_| bad("refinement", "weights is not a list of numbers or nulls"))?,
                None => Vec::new(),
            };
            Some(Refined {
                covariance_x: cov,
                noise_rotation_deg: number("noise_rotation_deg")?,
                noise_translation_mm: number("noise_translation_mm")?,
                noise_axes,
                robot_noise_rotation_deg: optional_number("robot_noise_rotation_deg", 0.0)?,
                robot_noise_translation_mm: optional_number("robot_noise_translation_mm", 0.0)?,
                noise_estimated: present("noise_estimated")
                    .map_or(Ok(true), |v| v.extract())
                    .map_err(|_| bad("refinement", "noise_estimated is not a bool"))?,
                chi2_per_dof: present("chi2_per_dof")
                    .map(|v| v.extract())
                    .transpose()
                    .map_err(|_| bad("refinement", "chi2_per_dof is not a number"))?,
                loss: present("loss")
                    .map_or(Ok("squared".to_owned()), |v| v.extract())
                    .map_err(|_| bad("refinement", "loss is not a string"))?,
                iterations: item(r, "iterations")?.extract().map_err(|_| bad("refinement", "bad iterations"))?,
                weights,
                small_sample_factor: optional_number("small_sample_factor", 1.0)?,
            })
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
    if axis.len() != 3 {
        return Err(bad("observability", "dominant_axis is not 3 numbers"));
    }
    let observability = PyObservability {
        rotating_motions: item(obs, "rotating_motions")?.extract().map_err(|_| bad("observability", "bad count"))?,
        axis_spread_deg: item(obs, "axis_spread_deg")?.extract().map_err(|_| bad("observability", "bad spread"))?,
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
        setup,
        method,
        iterations,
        n_poses,
        n_motions: pairs.len(),
        robust,
        refinement,
        findings,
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
