//! `handeye.Calibration`: the result, backed by Rust. A calibration computed here keeps its
//! motions and computes residuals, pose indices, the iteration trace, singular values and
//! observability on first access, so that a caller who wants only X pays for nothing else. One
//! restored by `from_dict` (stored.rs) holds the stored values.

use crate::convert;
use crate::diagnostics::{FindingRow, PyDiagnostics};
use crate::errors::OrPy;
use crate::observability::PyObservability;
use crate::refined::{PixelReport, Refined};
use crate::residuals::PyResiduals;
use crate::robust::PyRobustReport;
use handeye::Calibration;
use nalgebra::{Matrix3, Matrix4, Matrix6, Rotation3, UnitQuaternion};
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyDict;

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
/// One predicted camera pose and the covariance of a measured one's residual against it.
type PredictedPose = (Matrix4<f64>, Matrix6<f64>);
/// Predicted camera poses (N, 4, 4) and their residual covariances (N, 6, 6).
type Predictions<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>);

#[pyclass(frozen, module = "handeye", name = "Calibration")]
pub struct PyCalibration {
    pub(crate) x: Matrix4<f64>,
    pub(crate) y: Option<Matrix4<f64>>,
    pub(crate) scale: Option<f64>,
    pub(crate) scale_sigma: Option<f64>,
    pub(crate) setup: Option<String>,
    pub(crate) method: String,
    pub(crate) iterations: Option<usize>,
    pub(crate) n_poses: Option<usize>,
    pub(crate) n_motions: usize,
    pub(crate) robust: Option<Box<PyRobustReport>>,
    pub(crate) refinement: Option<Box<Refined>>,
    pub(crate) findings: Vec<FindingRow>,
    /// Boxed: the object Python allocates (and zeroes) for every result stays small.
    pub(crate) live: Option<Box<Calibration>>,
    pub(crate) motion_pairs: PyOnceLock<Vec<(usize, usize)>>,
    pub(crate) residuals: PyOnceLock<Py<PyResiduals>>,
    pub(crate) pose_residuals: PyOnceLock<Option<Py<PyResiduals>>>,
    pub(crate) trace: PyOnceLock<Option<Vec<Matrix4<f64>>>>,
    pub(crate) singular_values: PyOnceLock<Option<Vec<f64>>>,
    pub(crate) observability: PyOnceLock<Py<PyObservability>>,
    pub(crate) diagnostics: PyOnceLock<Py<PyDiagnostics>>,
    pub(crate) pixels: Option<Box<PixelReport>>,
}

impl PyCalibration {
    /// Wraps a calibration computed by the library.
    pub fn live(cal: Calibration, n_poses: Option<usize>) -> Self {
        let pixels = cal.pixels.as_ref().map(|p| Box::new(PixelReport::of(p)));
        Self {
            x: cal.x.to_homogeneous(),
            y: cal.solution.y.map(|y| y.to_homogeneous()),
            scale: cal.solution.scale.or(cal.scale.map(|s| s.value)),
            scale_sigma: cal.scale.and_then(|s| s.sigma),
            setup: cal.setup.map(|s| s.as_str().to_owned()),
            method: if cal.robust.is_some() { crate::ROBUST.to_owned() } else { cal.method.as_str().to_owned() },
            iterations: cal.solution.iterations,
            n_poses,
            n_motions: cal.motions.len(),
            robust: cal.robust.as_ref().map(|r| Box::new(PyRobustReport::from_library(r, cal.method.as_str()))),
            refinement: cal.refinement.as_ref().map(|r| Box::new(Refined::of(r, n_poses.unwrap_or(cal.motions.len())))),
            findings: crate::diagnostics::quick_findings(&cal),
            live: Some(Box::new(cal)),
            motion_pairs: PyOnceLock::new(),
            residuals: PyOnceLock::new(),
            pose_residuals: PyOnceLock::new(),
            trace: PyOnceLock::new(),
            singular_values: PyOnceLock::new(),
            observability: PyOnceLock::new(),
            diagnostics: PyOnceLock::new(),
            pixels,
        }
    }

    /// The warnings among the quick findings (what `calibrate` warns about).
    pub fn warnings(&self) -> impl Iterator<Item = (&str, &str)> {
        self.findings.iter().filter(|f| f.severity == "warning").map(|f| (f.code.as_str(), f.message.as_str()))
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
    pub(crate) fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::matrix_to_py(py, &self.x)
    }
    /// (4, 4) float64 Y for robot-world methods ("shah", "li"): base_T_target
    /// (eye-in-hand) or flange_T_target (eye-to-hand); None for the others.
    #[getter(Y)]
    pub(crate) fn y<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.y.as_ref().map(|y| convert::matrix_to_py(py, y))
    }
    /// Scale of the camera translations (metric = scale x given) found with scale="estimate" or
    /// by "andreff_scale", else None.
    #[getter]
    fn scale(&self) -> Option<f64> {
        self.scale
    }
    /// One sigma of `scale` from the refinement's covariance (scale="estimate" with the
    /// refinement), else None.
    #[getter]
    fn scale_sigma(&self) -> Option<f64> {
        self.scale_sigma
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
        self.robust.as_deref().cloned()
    }
    /// (N,) bool: pose i was used in the answer (for a calibration from images: the pixel
    /// refinement kept its robot pose; with `method="robust"`: not an outlier), else None.
    #[getter]
    fn pose_inliers<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<bool>>> {
        if let Some(p) = &self.pixels {
            return Some(PyArray1::from_vec(py, p.views.iter().map(|v| v.used).collect()));
        }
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
    /// noise was estimated from few residuals), `misfit` (per block: X's rotation, X's translation,
    /// then Y's, the factor on its sigma because the residuals spread more than the noise model
    /// says, or, under 12 poses with the per-axis camera noise, than the simpler model says; 1
    /// where they agree), `noise_dof` (degrees of freedom behind an estimated noise, None
    /// when stated), `covariance_x` (X's 6 x 6) and `covariance` (X then Y, 12 x 12;
    /// 6 x 6 for motions).
    #[getter]
    fn refinement<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.refinement.as_ref().map(|r| r.to_dict(py)).transpose()
    }
    /// The camera's view of the target that X and Y predict for each robot pose, with its
    /// uncertainty: `(camera_T_target (N, 4, 4), covariance (N, 6, 6))` for `robot_poses`
    /// (N, 4, 4) base_T_flange. The covariance is that of a measured camera pose's residual
    /// against the prediction (rotation `log(R_measured R_predicted^T)` in radians, then the
    /// translation difference in metres, camera frame): the pose noise of the refinement's model
    /// (times Student's predictive factor `nu / (nu - 2)` when it was estimated with `nu` degrees
    /// of freedom) plus X's and Y's uncertainty carried through the chain. Needs a refinement over poses
    /// (the default); use it to check a new pose, or to plan where the target will appear.
    fn predict<'py>(&self, py: Python<'py>, robot_poses: &Bound<'py, PyAny>) -> PyResult<Predictions<'py>> {
        let run = || -> Result<Vec<PredictedPose>, handeye::Error> {
            let none = || {
                handeye::Error::invalid(
                    handeye::Location::whole("predict"),
                    "this calibration has no refinement over poses with Y and its covariance",
                    "calibrate with the default (refine on) from absolute poses",
                )
            };
            if self.refinement.as_ref().is_some_and(|r| r.camera_errors == "accumulating") {
                return Err(handeye::Error::invalid(
                    handeye::Location::whole("predict"),
                    "this calibration's camera errors accumulate along the path (odometry): X came from the steps \
                     between poses, and a pose's prediction has no fixed uncertainty under that model",
                    "predict from a calibration with refine={\"camera_errors\": \"independent\"} if the poses are \
                     from a target seen in each image",
                ));
            }
            let r = self.refinement.as_ref().filter(|r| r.covariance.len() == 144).ok_or_else(none)?;
            let (y, setup) = match (self.y, self.setup.as_deref()) {
                (Some(y), Some(s)) => (y, s.parse::<handeye::Setup>()?),
                _ => return Err(none()),
            };
            let tol = 1e-6;
            let model = handeye::information::PoseModel {
                setup,
                x: handeye::motion::pose_from_matrix(&self.x, handeye::Location::whole("X"), tol)?,
                y: handeye::motion::pose_from_matrix(&y, handeye::Location::whole("Y"), tol)?,
                covariance: handeye::information::Matrix12::from_row_slice(&r.covariance),
                noise: r.noise_model(),
                noise_dof: r.noise_dof,
            };
            let robot = convert::batch(py, robot_poses, "robot_poses")?;
            let robot = handeye::motion::poses_from_matrices(&robot, "robot_poses", 1e-2)?;
            Ok(robot
                .iter()
                .map(|b| {
                    let (c, s) = model.predict(b);
                    (c.to_homogeneous(), s)
                })
                .collect())
        };
        let (poses, covs): (Vec<_>, Vec<_>) = run().or_py(py)?.into_iter().unzip();
        let n = covs.len();
        let covs = numpy::ndarray::Array3::from_shape_fn((n, 6, 6), |(k, i, j)| covs[k][(i, j)]);
        Ok((convert::matrices_to_py(py, &poses), PyArray3::from_owned_array(py, covs)))
    }
    /// What the pixel refinement did, for a calibration from images
    /// (`handeye.vision.calibrate_from_images`), else None: `pixel_sigma_px` and
    /// `robot_noise_deg_mm` (the noise model, estimated unless stated), `chi2_per_dof`, the camera
    /// it ended with (`camera_model`, `camera_matrix`, `distortion`, `intrinsics_sigma` when
    /// refined), `iterations`, `converged`, and per image (`views`, in the order given):
    /// `rms_start_px` and `rms_final_px` (the board reprojected through robot pose, X and Y,
    /// before and after), `rms_fitted_px` (with the image's fitted robot-pose correction),
    /// `correction_deg`/`correction_mm`, `statistic` (its robot pose against the chain,
    /// chi-square with 6 dof; the largest float where the image cannot be tested, its points
    /// fitting no pose of the board), `used`, `points`.
    #[getter]
    fn reprojection<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.pixels.as_ref().map(|p| p.to_dict(py)).transpose()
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
    pub(crate) fn motion_pairs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        Ok(convert::pairs_to_py(py, self.lazy(py, &self.motion_pairs, |c| Ok(c.motion_pairs()))?))
    }
    /// Per-motion residuals of A X = X B.
    #[getter]
    pub(crate) fn residuals(&self, py: Python<'_>) -> PyResult<Py<PyResiduals>> {
        Ok(self.lazy(py, &self.residuals, |c| Py::new(py, PyResiduals::from_library(&c.residuals())))?.clone_ref(py))
    }
    /// Per-pose residuals for robot-world methods ("shah", "li"): the fixed transform each pose
    /// predicts (base_T_flange[i] @ X @ camera_T_target[i] eye-in-hand) against Y; else None.
    #[getter]
    pub(crate) fn pose_residuals(&self, py: Python<'_>) -> PyResult<Option<Py<PyResiduals>>> {
        let made = self.lazy(py, &self.pose_residuals, |c| {
            c.pose_residuals().map(|r| Py::new(py, PyResiduals::from_library(&r))).transpose()
        })?;
        Ok(made.as_ref().map(|r| r.clone_ref(py)))
    }
    /// (K, 4, 4) X after each iteration (iterative methods), else None.
    #[getter]
    pub(crate) fn trace<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray3<f64>>>> {
        let t = self.lazy(py, &self.trace, |c| {
            Ok(c.method.is_iterative().then(|| c.solution.trace.iter().map(|t| t.to_homogeneous()).collect()))
        })?;
        Ok(t.as_ref().map(|ms| convert::matrices_to_py(py, ms)))
    }
    /// (8,) singular values of Daniilidis' system T for these motions, largest first.
    #[getter]
    pub(crate) fn singular_values<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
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
    pub(crate) fn observability(&self, py: Python<'_>) -> PyResult<Py<PyObservability>> {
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
    pub(crate) fn translation_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let m = self.x;
        convert::vector_to_py(py, vec![m[(0, 3)] * 1e3, m[(1, 3)] * 1e3, m[(2, 3)] * 1e3])
    }
    /// Rotation of X as a Hamilton unit quaternion, order (w, x, y, z), w >= 0.
    #[getter]
    pub(crate) fn quaternion_wxyz<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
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
        crate::stored::to_dict(self, py)
    }

    /// Inverse of `to_dict` (derived entries such as `translation_mm` are recomputed, not read).
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<PyCalibration> {
        crate::stored::from_dict(py, d).or_py(py)
    }

    /// JSON text of `to_dict` (floats written with round-trip precision); keyword arguments go to
    /// `json.dumps`.
    #[pyo3(signature = (**kwargs))]
    fn to_json(&self, py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<String> {
        py.import("json")?.call_method("dumps", (self.to_dict(py)?,), kwargs)?.extract()
    }

    /// Inverse of `to_json`. Text that is not JSON (json.loads' ValueError, or its RecursionError
    /// on absurdly nested brackets) is an InvalidInputError like any other malformed document.
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<PyCalibration> {
        let d = py.import("json")?.call_method1("loads", (text,)).map_err(|e| {
            let malformed = e.is_instance_of::<pyo3::exceptions::PyValueError>(py)
                || e.is_instance_of::<pyo3::exceptions::PyRecursionError>(py);
            if !malformed {
                return e;
            }
            let reason = format!("is not valid JSON ({})", e.value(py));
            crate::errors::to_py(
                py,
                handeye::Error::invalid(
                    handeye::Location::whole("text"),
                    reason,
                    "pass the text Calibration.to_json wrote",
                ),
            )
        })?;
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
