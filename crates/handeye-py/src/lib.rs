//! PyO3 bindings: `handeye._core`. Arrays are copied into nalgebra types while the GIL is held,
//! the solve runs with the GIL released, and results come back as numpy arrays.

mod calibration;
mod convert;
mod diagnostics;
mod doctor;
mod errors;
mod keys;
mod many;
mod observability;
mod pixels;
mod plan;
mod profile;
mod refine;
mod refined;
mod residuals;
mod robust;
mod settings;
mod stored;
mod stream;

use calibration::PyCalibration;
use diagnostics::PyDiagnostics;
use errors::OrPy;
use observability::PyObservability;
use residuals::PyResiduals;
use robust::PyRobustReport;

use handeye::motion::pose_from_matrix;
use handeye::robust::sample::{partners_for, sample_pairs, DEFAULT_MAX_MOTIONS};
use handeye::robust::RobustOptions;
use handeye::{CalibrateOptions, Error, Location, Method, PairSelection, Setup};
use nalgebra::Matrix4;
use numpy::PyReadonlyArrayDyn;
use pyo3::prelude::*;
use std::str::FromStr;

/// Options as the Python API passes them, checked.
#[allow(clippy::too_many_arguments)]
pub(crate) fn options(
    py: Python<'_>,
    method: &str,
    inner_method: &str,
    robust: Option<&Bound<'_, PyAny>>,
    pairs: &str,
    x0: Option<&Bound<'_, PyAny>>,
    max_iterations: Option<&Bound<'_, PyAny>>,
    tolerance: f64,
    rotation_tolerance: f64,
    keep_trace: bool,
    refine: Option<&Bound<'_, PyAny>>,
    check: bool,
) -> Result<CalibrateOptions, Error> {
    let robust_given = robust.is_some_and(|r| !r.is_none());
    let (method, robust) = if method == ROBUST {
        (Method::from_str(inner_method)?, Some(robust::parse_options(robust)?))
    } else {
        if robust_given {
            return Err(Error::invalid(
                Location::whole("robust"),
                format!("robust settings were given with method {method:?}"),
                "use method=\"robust\" (inner_method chooses the solver), or drop robust=",
            ));
        }
        let solver = Method::from_str(method).map_err(|_| {
            let names: Vec<&str> = Method::ALL.iter().map(|m| m.as_str()).collect();
            Error::invalid(
                Location::whole("method"),
                format!("unknown method {method:?}"),
                format!("use one of {ROBUST}, {}", names.join(", ")),
            )
        })?;
        (solver, None)
    };
    let mut o = CalibrateOptions { pairs: PairSelection::from_str(pairs)?, robust, ..CalibrateOptions::plain(method) };
    if !(rotation_tolerance.is_finite() && rotation_tolerance > 0.0) {
        return Err(Error::invalid(
            Location::whole("rotation_tolerance"),
            "must be a positive number",
            "use e.g. 1e-2",
        ));
    }
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(Error::invalid(Location::whole("tolerance"), "must be a non-negative number", "use e.g. 1e-10"));
    }
    o.rotation_tolerance = rotation_tolerance;
    o.solve.max_iterations = check_iterations(max_iterations)?;
    o.solve.tolerance = tolerance;
    o.solve.keep_trace = keep_trace;
    o.refine = refine::parse_refine(refine, o.robust.is_some())?;
    o.check = check;
    if let Some(x0) = x0 {
        let m = convert::matrix(&convert::float_array(py, x0, "x0")?, "x0")?;
        o.solve.initial_rotation = Some(pose_from_matrix(&m, Location::whole("x0"), rotation_tolerance)?.rotation);
    }
    Ok(o)
}

/// The method `calibrate` and `solve_axxb` use when none is named.
pub const DEFAULT_METHOD: &str = "robust";

/// The method name of the robust pipeline (seed 001), which wraps an inner solver.
pub const ROBUST: &str = "robust";

/// A warm start only means something to an iterative method; say so rather than drop it silently.
pub(crate) fn warn_if_x0_unused(py: Python<'_>, opts: &CalibrateOptions) -> PyResult<()> {
    if opts.solve.initial_rotation.is_some() && !opts.method.is_iterative() {
        let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
        PyErr::warn(
            py,
            category.as_any(),
            c"x0 is used only by iterative methods (\"zhang\"); this method ignores it",
            1,
        )?;
    }
    Ok(())
}

/// Issues a warning for each warning among the result's findings: `handeye.ConvergenceWarning`
/// for a refinement that did not converge, `handeye.WeakDataWarning` for weak but usable data;
/// then hands the result on.
pub(crate) fn warned(py: Python<'_>, cal: PyCalibration) -> PyResult<PyCalibration> {
    issue_warnings(py, &cal, "")?;
    Ok(cal)
}

/// The warnings of [`warned`], each message after `prefix`.
pub(crate) fn issue_warnings(py: Python<'_>, cal: &PyCalibration, prefix: &str) -> PyResult<()> {
    if cal.warnings().next().is_none() {
        return Ok(()); // the common case: no import, no lookup
    }
    let errors = py.import("handeye.errors")?;
    for (code, message) in cal.warnings() {
        let name = if code == "not_converged" { "ConvergenceWarning" } else { "WeakDataWarning" };
        let category = errors.getattr(name)?;
        let text = std::ffi::CString::new(format!("{prefix}{message}").replace('\0', " ")).unwrap_or_default();
        PyErr::warn(py, &category, &text, 1)?;
    }
    Ok(())
}

/// `max_iterations` as given from Python (None means the default, 100), checked.
fn check_iterations(max_iterations: Option<&Bound<'_, PyAny>>) -> Result<usize, Error> {
    let Some(value) = max_iterations else { return Ok(100) };
    let n: Option<i64> = if value.is_instance_of::<pyo3::types::PyBool>() { None } else { value.extract().ok() };
    n.and_then(|n| usize::try_from(n).ok()).filter(|&n| n >= 1).ok_or_else(|| {
        Error::invalid(
            Location::whole("max_iterations"),
            format!("is {value}, must be an integer from 1 to 2**63 - 1"),
            "use e.g. 100",
        )
    })
}

/// Hand-eye calibration from absolute poses.
///
/// Args:
///     robot_poses: (N, 4, 4) base_T_flange, metres (the robot's forward kinematics).
///     camera_poses: (N, 4, 4) camera_T_target, metres (the target seen by the camera, e.g. from
///         solvePnP: OpenCV's rvec/tvec is camera_T_target).
///     setup: required: "eye_in_hand" (camera on the flange; X = flange_T_camera) or "eye_to_hand"
///         (camera fixed, target on the flange; X = base_T_camera). Never invert inputs by hand.
///     method: one of handeye.METHODS. "robust" (the default) is seed 001's pipeline: movements
///         pre-selected by camera rotation angle, the best-rated movement pairs selected by their
///         rotation axes, RANSAC against bad robot poses, and a final solve with `inner_method` on
///         every movement between good poses (on data without bad poses: the plain solve). Any
///         other name runs that solver on every motion (e.g. "daniilidis", "zhang", "shah").
///     inner_method: the solver inside "robust" (one of handeye.INNER_METHODS).
///     robust: dict of settings of "robust" (keys and defaults in handeye.ROBUST_KEYS), e.g.
///         {"seed": 1, "ransac": False, "min_angle_deg": 15}; unknown keys raise.
///     pairs: "all" (every i < j, N(N-1)/2 motions) or "consecutive" (i, i+1).
///     x0: (4, 4) previous X to warm-start iterative methods (re-calibration).
///     max_iterations, tolerance: iteration cap (default 100) and stopping rule (change of X's unit dual
///         quaternion) of iterative methods.
///     rotation_tolerance: rotation blocks with |R^T R - I|_F up to this are projected onto SO(3);
///         larger deviations raise InvalidInputError.
///     keep_trace: keep X after every iteration in Calibration.trace.
///     refine: None (default: on for method="robust", off for a named solver), True, False, or a
///         dict of settings (handeye.REFINE_KEYS), e.g. {"loss": "huber"} or
///         {"camera_noise_deg_mm": (0.05, 0.5), "robot_noise_deg_mm": (0.01, 0.1)}. Refines X by
///         maximum likelihood over the absolute poses (those the robust pipeline kept), jointly
///         with the target's pose, from the closed-form answer, weighting each pose by its
///         camera and robot noise (stated or estimated); gives Calibration.covariance, the
///         sigma_* attributes and Calibration.refinement.
///     check: check conventions, units and the target size before solving, whatever the method
///         (default True): inverted camera or robot poses, the other setup, millimetres against
///         metres raise InvalidInputError naming the fix. False skips the checks, for callers who
///         know their data are right but unusual.
///     scale: "metric" (default: camera translations in the robot's unit) or "estimate" (a
///         monocular camera, structure from motion, a target of unknown size: the camera's length
///         scale is one more unknown of the whole pipeline, Calibration.scale with metric = scale x
///         given, and Calibration.scale_sigma). Scale-free motions (rotations about the flange
///         origin only) raise DegenerateMotionError.
/// Returns:
///     Calibration.
///
/// Raises:
///     InvalidInputError: bad shapes, NaN/Inf, non-rotations, unknown options, poses that fit
///         another convention, setup or length unit better than the stated one.
///     DegenerateMotionError: the motions cannot determine X (says which part, and what to record).
///     ConvergenceError: an iterative method hit max_iterations.
#[pyfunction]
#[pyo3(signature = (robot_poses, camera_poses, *, setup, method="robust", inner_method="daniilidis", robust=None, pairs="all", x0=None, max_iterations=None, tolerance=1e-10, rotation_tolerance=1e-2, keep_trace=true, refine=None, check=true, scale="metric"))]
#[allow(clippy::too_many_arguments)]
fn calibrate(
    py: Python<'_>,
    robot_poses: &Bound<'_, PyAny>,
    camera_poses: &Bound<'_, PyAny>,
    setup: &str,
    method: &str,
    inner_method: &str,
    robust: Option<&Bound<'_, PyAny>>,
    pairs: &str,
    x0: Option<&Bound<'_, PyAny>>,
    max_iterations: Option<&Bound<'_, PyAny>>,
    tolerance: f64,
    rotation_tolerance: f64,
    keep_trace: bool,
    refine: Option<&Bound<'_, PyAny>>,
    check: bool,
    scale: &str,
) -> PyResult<PyCalibration> {
    let prepared = (|| -> Result<_, Error> {
        let setup = Setup::from_str(setup)?;
        let mut opts = options(
            py,
            method,
            inner_method,
            robust,
            pairs,
            x0,
            max_iterations,
            tolerance,
            rotation_tolerance,
            keep_trace,
            refine,
            check,
        )?;
        opts.scale = handeye::CameraScale::from_str(scale)?;
        let (robot, camera) = convert::pose_pair(py, robot_poses, camera_poses)?;
        Ok((setup, opts, robot, camera))
    })();
    let (setup, opts, robot, camera) = prepared.or_py(py)?;
    warn_if_x0_unused(py, &opts)?;
    let n_poses = robot.len();
    let result = py.detach(|| handeye::calibrate(&robot, &camera, setup, &opts));
    warned(py, PyCalibration::live(result.or_py(py)?, Some(n_poses)))
}

/// Solve A[k] @ X = X @ B[k] for relative motions A, B of shape (M, 4, 4), metres.
///
/// Same methods, options and errors as `calibrate`; the result has setup None.
#[pyfunction]
#[pyo3(name = "solve_axxb", signature = (A, B, *, method="robust", inner_method="daniilidis", robust=None, x0=None, max_iterations=None, tolerance=1e-10, rotation_tolerance=1e-2, keep_trace=true, refine=None))]
#[allow(clippy::too_many_arguments, non_snake_case)]
fn solve_axxb(
    py: Python<'_>,
    A: &Bound<'_, PyAny>,
    B: &Bound<'_, PyAny>,
    method: &str,
    inner_method: &str,
    robust: Option<&Bound<'_, PyAny>>,
    x0: Option<&Bound<'_, PyAny>>,
    max_iterations: Option<&Bound<'_, PyAny>>,
    tolerance: f64,
    rotation_tolerance: f64,
    keep_trace: bool,
    refine: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyCalibration> {
    let prepared = (|| -> Result<_, Error> {
        let opts = options(
            py,
            method,
            inner_method,
            robust,
            "all",
            x0,
            max_iterations,
            tolerance,
            rotation_tolerance,
            keep_trace,
            refine,
            true, // the default of CalibrateOptions::plain, as before
        )?;
        Ok((opts, convert::batch(py, A, "A")?, convert::batch(py, B, "B")?))
    })();
    let (opts, a, b) = prepared.or_py(py)?;
    warn_if_x0_unused(py, &opts)?;
    let result = py.detach(|| handeye::solve_axxb(&a, &b, &opts));
    warned(py, PyCalibration::live(result.or_py(py)?, None))
}

/// `(name, description, iterative)` for every method.
#[pyfunction]
fn methods() -> Vec<(&'static str, &'static str, bool)> {
    Method::ALL.iter().map(|m| (m.as_str(), m.description(), m.is_iterative())).collect()
}

/// Rotation matrix (3, 3) -> unit quaternion `[w, x, y, z]` (Hamilton), with `w >= 0`.
#[pyfunction]
#[pyo3(signature = (rotation, tolerance=1e-2))]
fn rotation_to_quaternion_wxyz(
    py: Python<'_>,
    rotation: PyReadonlyArrayDyn<'_, f64>,
    tolerance: f64,
) -> PyResult<[f64; 4]> {
    let view = rotation.as_array();
    if view.shape() != [3, 3] {
        return Err(errors::to_py(
            py,
            Error::ShapeMismatch {
                location: Location::whole("rotation"),
                expected: "an array of shape (3, 3)".into(),
                got: format!("shape {:?}", view.shape()),
                remedy: "pass one 3x3 rotation matrix".into(),
            },
        ));
    }
    let mut m = Matrix4::identity();
    for r in 0..3 {
        for c in 0..3 {
            m[(r, c)] = view[[r, c]];
        }
    }
    let pose = pose_from_matrix(&m, Location::whole("rotation"), tolerance).or_py(py)?;
    let q = pose.rotation.quaternion();
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    Ok([s * q.w, s * q.i, s * q.j, s * q.k])
}

/// Quaternion `[w, x, y, z]` (Hamilton) -> rotation matrix (3, 3). Its norm must be 1 within
/// `tolerance`; it is then normalised.
#[pyfunction]
#[pyo3(signature = (quaternion, argument="quaternion", tolerance=1e-3))]
fn quaternion_wxyz_to_rotation<'py>(
    py: Python<'py>,
    quaternion: [f64; 4],
    argument: &str,
    tolerance: f64,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let q = nalgebra::Quaternion::new(quaternion[0], quaternion[1], quaternion[2], quaternion[3]);
    let n = q.norm();
    if !n.is_finite() || (n - 1.0).abs() > tolerance {
        return Err(errors::to_py(
            py,
            Error::invalid(
                Location::whole(argument),
                format!("quaternion norm is {n:.6}, not 1"),
                "check the component order (wxyz vs xyzw) and that all four components are given",
            ),
        ));
    }
    let r = nalgebra::UnitQuaternion::from_quaternion(q).to_rotation_matrix().into_inner();
    Ok(numpy::PyArray2::from_owned_array(py, numpy::ndarray::Array2::from_shape_fn((3, 3), |(i, j)| r[(i, j)])))
}

/// Rotation vector (axis times angle, radians; OpenCV's Rodrigues form) -> rotation matrix (3, 3).
#[pyfunction]
#[pyo3(signature = (rotation_vector, argument="rotation_vector"))]
fn rotation_vector_to_matrix<'py>(
    py: Python<'py>,
    rotation_vector: [f64; 3],
    argument: &str,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    if !rotation_vector.iter().all(|v| v.is_finite()) {
        return Err(errors::to_py(
            py,
            Error::invalid(Location::whole(argument), "contains NaN or infinity", "pass a finite rotation vector"),
        ));
    }
    let w = nalgebra::Vector3::from(rotation_vector);
    let r = handeye::geometry::rotation::so3_exp(&w).to_rotation_matrix().into_inner();
    Ok(numpy::PyArray2::from_owned_array(py, numpy::ndarray::Array2::from_shape_fn((3, 3), |(i, j)| r[(i, j)])))
}

/// The checks that run before every method, without calibrating (`handeye doctor`): raises
/// InvalidInputError naming the fix when the poses look inverted, the setup swapped or the units
/// mixed; returns per relative motion (all pairs i < j; for a recording of more than 1000 poses the
/// sample of movements the default calibration forms) the screw congruence defects
/// `(|angle_A - angle_B| deg, |d_A - d_B| mm or NaN)`, `d` the translation along the screw axis,
/// and the motions' (i, j).
#[pyfunction]
#[pyo3(signature = (robot_poses, camera_poses, *, setup, rotation_tolerance=1e-2))]
#[allow(clippy::type_complexity)]
fn check_poses(
    py: Python<'_>,
    robot_poses: &Bound<'_, PyAny>,
    camera_poses: &Bound<'_, PyAny>,
    setup: &str,
    rotation_tolerance: f64,
) -> PyResult<(Vec<(f64, f64)>, Vec<(usize, usize)>)> {
    let run = || -> Result<_, Error> {
        let setup = Setup::from_str(setup)?;
        let (robot, camera) = convert::pose_pair(py, robot_poses, camera_poses)?;
        let (robot, camera) = handeye::calibrate::absolute_poses(&robot, &camera, rotation_tolerance)?;
        handeye::doctor::check_conventions(&robot, &camera, setup)?;
        // Every pair, or for a long recording the sample the default calibration forms (linear).
        let n = robot.len();
        let pairs = match partners_for(n, Some(DEFAULT_MAX_MOTIONS)) {
            Some(k) => sample_pairs(n, k, RobustOptions::default().ransac_options.seed),
            None => handeye::motion::pair_indices(n, PairSelection::All),
        };
        let motions = handeye::motion::motions_for_pairs(&robot, &camera, setup, &pairs)?;
        let defects =
            handeye::doctor::screw_congruence(&motions).into_iter().map(|(a, d)| (a.to_degrees(), d * 1e3)).collect();
        Ok((defects, motions.iter().map(|m| (m.from, m.to)).collect()))
    };
    run().or_py(py)
}

/// Rotation (deg) and translation (mm) difference between two 4x4 rigid transforms.
#[pyfunction]
fn transform_difference(
    py: Python<'_>,
    a: PyReadonlyArrayDyn<'_, f64>,
    b: PyReadonlyArrayDyn<'_, f64>,
) -> PyResult<(f64, f64)> {
    let parse = |arr: &PyReadonlyArrayDyn<'_, f64>, name: &str| -> Result<nalgebra::Isometry3<f64>, Error> {
        pose_from_matrix(&convert::matrix(arr, name)?, Location::whole(name), 1e-2)
    };
    let ta = parse(&a, "a").or_py(py)?;
    let tb = parse(&b, "b").or_py(py)?;
    let angle = handeye::geometry::quat::angle_between(ta.rotation.quaternion(), tb.rotation.quaternion());
    Ok((angle.to_degrees(), (ta.translation.vector - tb.translation.vector).norm() * 1000.0))
}

/// A seeded continuous, endoscope-like sequence (`handeye.sim.continuous_sequence`):
/// `(base_T_flange (N, 4, 4), camera_T_target (N, 4, 4), X (4, 4), outliers (N,) bool)`.
#[pyfunction]
#[pyo3(signature = (seed, setup="eye_in_hand", *, frames=100, step_rotation_deg=2.0, step_translation_mm=5.0, smoothness=0.9, camera_noise=(5e-4, 5e-4), robot_noise=(2e-4, 2e-4), outlier_fraction=0.0, outlier_error=(3.0, 10.0), camera_drift=(0.0, 0.0)))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn continuous_sequence<'py>(
    py: Python<'py>,
    seed: u64,
    setup: &str,
    frames: usize,
    step_rotation_deg: f64,
    step_translation_mm: f64,
    smoothness: f64,
    camera_noise: (f64, f64),
    robot_noise: (f64, f64),
    outlier_fraction: f64,
    outlier_error: (f64, f64),
    camera_drift: (f64, f64),
) -> PyResult<(
    Bound<'py, numpy::PyArray3<f64>>,
    Bound<'py, numpy::PyArray3<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
    Vec<bool>,
)> {
    let setup = Setup::from_str(setup).or_py(py)?;
    let values = [step_rotation_deg, step_translation_mm, smoothness, camera_noise.0, camera_noise.1, robot_noise.0];
    let more = [robot_noise.1, outlier_fraction, outlier_error.0, outlier_error.1, camera_drift.0, camera_drift.1];
    if frames < 2 || !values.iter().chain(&more).all(|v| v.is_finite() && *v >= 0.0) || outlier_fraction > 1.0 {
        return Err(errors::to_py(
            py,
            Error::invalid(
                Location::whole("continuous_sequence"),
                "needs frames >= 2 and finite, non-negative settings (outlier_fraction at most 1)",
                "check the arguments",
            ),
        ));
    }
    let options = handeye::sim::SequenceOptions {
        frames,
        step_rotation: step_rotation_deg.to_radians(),
        step_translation: step_translation_mm * 1e-3,
        smoothness,
        camera_noise,
        robot_noise,
        camera_drift,
        outlier_fraction,
        outlier_error: (outlier_error.0.to_radians(), outlier_error.1 * 1e-3),
    };
    let s = py.detach(|| handeye::sim::continuous_sequence(seed, setup, &options));
    let robot: Vec<Matrix4<f64>> = s.rig.base_t_flange.iter().map(|t| t.to_homogeneous()).collect();
    let camera: Vec<Matrix4<f64>> = s.rig.camera_t_target.iter().map(|t| t.to_homogeneous()).collect();
    Ok((
        convert::matrices_to_py(py, &robot),
        convert::matrices_to_py(py, &camera),
        convert::matrix_to_py(py, &s.rig.x.to_homogeneous()),
        s.outliers,
    ))
}

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCalibration>()?;
    m.add_class::<PyResiduals>()?;
    m.add_class::<PyObservability>()?;
    m.add_class::<PyRobustReport>()?;
    m.add_class::<PyDiagnostics>()?;
    m.add_class::<stream::PyCalibrator>()?;
    m.add_class::<plan::PyPoseModel>()?;
    m.add_function(wrap_pyfunction!(plan::pose_model, m)?)?;
    m.add_function(wrap_pyfunction!(plan::candidate_poses, m)?)?;
    m.add_function(wrap_pyfunction!(plan::spread_poses, m)?)?;
    m.add("DEFAULT_METHOD", DEFAULT_METHOD)?;
    m.add("ROBUST_KEYS", keys::robust_keys())?;
    m.add("REFINE_KEYS", keys::refine_keys())?;
    m.add("PIXEL_KEYS", keys::pixel_keys())?;
    m.add_function(wrap_pyfunction!(pixels::calibrate_pixels, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(solve_axxb, m)?)?;
    m.add_function(wrap_pyfunction!(many::calibrate_many, m)?)?;
    m.add_function(wrap_pyfunction!(profile::profile_calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(rotation_to_quaternion_wxyz, m)?)?;
    m.add_function(wrap_pyfunction!(quaternion_wxyz_to_rotation, m)?)?;
    m.add_function(wrap_pyfunction!(transform_difference, m)?)?;
    m.add_function(wrap_pyfunction!(check_poses, m)?)?;
    m.add_function(wrap_pyfunction!(doctor::convention_readings, m)?)?;
    m.add_function(wrap_pyfunction!(rotation_vector_to_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(continuous_sequence, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
