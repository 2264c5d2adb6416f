//! PyO3 bindings: `handeye._core`. Arrays are copied into nalgebra types while the GIL is held,
//! the solve runs with the GIL released, and results come back as numpy arrays.

mod convert;
mod errors;

use handeye::motion::pose_from_matrix;
use handeye::{CalibrateOptions, Calibration, Error, Location, Method, PairSelection, Setup};
use nalgebra::Matrix4;
use numpy::PyReadonlyArrayDyn;
use pyo3::prelude::*;
use std::str::FromStr;

/// Options as the Python API passes them.
#[allow(clippy::too_many_arguments)]
fn options(
    method: &str,
    pairs: &str,
    x0: Option<&PyReadonlyArrayDyn<'_, f64>>,
    max_iterations: usize,
    tolerance: f64,
    rotation_tolerance: f64,
    keep_trace: bool,
) -> Result<CalibrateOptions, Error> {
    let mut o = CalibrateOptions {
        method: Method::from_str(method)?,
        pairs: PairSelection::from_str(pairs)?,
        ..CalibrateOptions::default()
    };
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
    if max_iterations == 0 {
        return Err(Error::invalid(Location::whole("max_iterations"), "must be at least 1", "use e.g. 100"));
    }
    o.rotation_tolerance = rotation_tolerance;
    o.solve.max_iterations = max_iterations;
    o.solve.tolerance = tolerance;
    o.solve.keep_trace = keep_trace;
    if let Some(x0) = x0 {
        let m = convert::matrix(x0, "x0")?;
        o.solve.initial_rotation = Some(pose_from_matrix(&m, Location::whole("x0"), rotation_tolerance)?.rotation);
    }
    Ok(o)
}

/// A calibration held on the Rust side; `handeye.Calibration` reads it lazily, so that a
/// caller who wants only X pays for nothing else.
#[pyclass(frozen, module = "handeye._core")]
struct CoreCalibration {
    cal: Calibration,
}

#[pymethods]
impl CoreCalibration {
    /// X as a (4, 4) float64 array.
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        convert::matrix_to_py(py, &self.cal.x.to_homogeneous())
    }

    #[getter]
    fn method(&self) -> &'static str {
        self.cal.method.as_str()
    }

    #[getter]
    fn iterations(&self) -> Option<usize> {
        self.cal.solution.iterations
    }

    /// (M, 2) int64 pose indices of each motion.
    fn motion_pairs<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<i64>> {
        convert::pairs_to_py(py, &self.cal.motion_pairs())
    }

    /// (rotation in degrees, translation in millimetres), one entry per motion.
    fn residuals<'py>(&self, py: Python<'py>) -> (Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray1<f64>>) {
        let r = self.cal.residuals();
        (
            convert::vector_to_py(py, r.rotation.iter().map(|v| v.to_degrees()).collect()),
            convert::vector_to_py(py, r.translation.iter().map(|v| v * 1000.0).collect()),
        )
    }

    /// (K, 4, 4) X after each iteration, or None for closed-form methods.
    fn trace<'py>(&self, py: Python<'py>) -> Option<Bound<'py, numpy::PyArray3<f64>>> {
        self.cal.method.is_iterative().then(|| {
            let ms: Vec<Matrix4<f64>> = self.cal.solution.trace.iter().map(|t| t.to_homogeneous()).collect();
            convert::matrices_to_py(py, &ms)
        })
    }

    /// Singular values of the Daniilidis system T for these motions, largest first (8,).
    fn singular_values<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        convert::vector_to_py(py, handeye::solvers::daniilidis::singular_values(&self.cal.motions))
    }

    /// (rotating motions, axis spread in degrees, dominant axis (x, y, z)).
    fn observability(&self) -> (usize, f64, (f64, f64, f64)) {
        let o = &self.cal.observability;
        let a = o.dominant_axis();
        (o.rotating_motions, o.axis_spread.to_degrees(), (a.x, a.y, a.z))
    }
}

/// Calibrates from absolute poses; see `handeye.calibrate` for the documented interface.
#[pyfunction]
#[pyo3(signature = (robot_poses, camera_poses, setup, method, pairs, x0=None, max_iterations=100, tolerance=1e-10, rotation_tolerance=1e-2, keep_trace=true))]
#[allow(clippy::too_many_arguments)]
fn calibrate<'py>(
    py: Python<'py>,
    robot_poses: PyReadonlyArrayDyn<'py, f64>,
    camera_poses: PyReadonlyArrayDyn<'py, f64>,
    setup: &str,
    method: &str,
    pairs: &str,
    x0: Option<PyReadonlyArrayDyn<'py, f64>>,
    max_iterations: usize,
    tolerance: f64,
    rotation_tolerance: f64,
    keep_trace: bool,
) -> PyResult<CoreCalibration> {
    let prepared = (|| -> Result<_, Error> {
        let setup = Setup::from_str(setup)?;
        let opts = options(method, pairs, x0.as_ref(), max_iterations, tolerance, rotation_tolerance, keep_trace)?;
        let robot = convert::matrices(&robot_poses, "robot_poses")?;
        let camera = convert::matrices(&camera_poses, "camera_poses")?;
        Ok((setup, opts, robot, camera))
    })();
    let (setup, opts, robot, camera) = prepared.map_err(|e| errors::to_py(py, e))?;
    let result = py.detach(|| handeye::calibrate(&robot, &camera, setup, &opts));
    Ok(CoreCalibration { cal: result.map_err(|e| errors::to_py(py, e))? })
}

/// Solves `A X = X B` from relative motions; see `handeye.solve_axxb`.
#[pyfunction]
#[pyo3(signature = (a, b, method, x0=None, max_iterations=100, tolerance=1e-10, rotation_tolerance=1e-2, keep_trace=true))]
#[allow(clippy::too_many_arguments)]
fn solve_axxb<'py>(
    py: Python<'py>,
    a: PyReadonlyArrayDyn<'py, f64>,
    b: PyReadonlyArrayDyn<'py, f64>,
    method: &str,
    x0: Option<PyReadonlyArrayDyn<'py, f64>>,
    max_iterations: usize,
    tolerance: f64,
    rotation_tolerance: f64,
    keep_trace: bool,
) -> PyResult<CoreCalibration> {
    let prepared = (|| -> Result<_, Error> {
        let opts = options(method, "all", x0.as_ref(), max_iterations, tolerance, rotation_tolerance, keep_trace)?;
        Ok((opts, convert::matrices(&a, "A")?, convert::matrices(&b, "B")?))
    })();
    let (opts, a, b) = prepared.map_err(|e| errors::to_py(py, e))?;
    let result = py.detach(|| handeye::solve_axxb(&a, &b, &opts));
    Ok(CoreCalibration { cal: result.map_err(|e| errors::to_py(py, e))? })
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
            },
        ));
    }
    let mut m = Matrix4::identity();
    for r in 0..3 {
        for c in 0..3 {
            m[(r, c)] = view[[r, c]];
        }
    }
    let pose = pose_from_matrix(&m, Location::whole("rotation"), tolerance).map_err(|e| errors::to_py(py, e))?;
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
    let ta = parse(&a, "a").map_err(|e| errors::to_py(py, e))?;
    let tb = parse(&b, "b").map_err(|e| errors::to_py(py, e))?;
    let angle = handeye::geometry::quat::angle_between(ta.rotation.quaternion(), tb.rotation.quaternion());
    Ok((angle.to_degrees(), (ta.translation.vector - tb.translation.vector).norm() * 1000.0))
}

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CoreCalibration>()?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(solve_axxb, m)?)?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(rotation_to_quaternion_wxyz, m)?)?;
    m.add_function(wrap_pyfunction!(quaternion_wxyz_to_rotation, m)?)?;
    m.add_function(wrap_pyfunction!(transform_difference, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
