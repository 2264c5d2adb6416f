//! numpy <-> nalgebra at the boundary, with shape checks that name the argument.

use handeye::{Error, Location};
use nalgebra::Matrix4;
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

fn shape_text(shape: &[usize]) -> String {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    format!("an array of shape ({})", dims.join(", "))
}

/// A batch `(N, 4, 4)` of row-major matrices.
pub fn matrices(array: &PyReadonlyArrayDyn<'_, f64>, argument: &str) -> Result<Vec<Matrix4<f64>>, Error> {
    let view = array.as_array();
    let shape = view.shape();
    if shape.len() != 3 || shape[1] != 4 || shape[2] != 4 {
        return Err(Error::ShapeMismatch {
            location: Location::whole(argument),
            expected: "an array of shape (N, 4, 4) of homogeneous transforms".into(),
            got: shape_text(shape),
            remedy: if shape == [4, 4] {
                "a single 4x4 matrix is one pose: pass a stack of them, e.g. np.stack(poses) (at least 3)".into()
            } else if shape.len() == 3 && shape[1] == 3 && shape[2] == 4 {
                "add the last row [0, 0, 0, 1] to each 3x4 matrix".into()
            } else {
                "pass one 4x4 row-major homogeneous matrix per pose".into()
            },
        });
    }
    // C-contiguous input (the usual case) is read as rows of 16 numbers; other layouts by index.
    if let Some(flat) = view.as_slice() {
        return Ok(flat.chunks_exact(16).map(Matrix4::from_row_slice).collect());
    }
    Ok((0..shape[0]).map(|k| Matrix4::from_fn(|r, c| view[[k, r, c]])).collect())
}

/// Any array-like `(N, 4, 4)` as row-major matrices (see [`float_array`] and [`matrices`]).
pub fn batch(py: Python<'_>, value: &Bound<'_, PyAny>, argument: &str) -> Result<Vec<Matrix4<f64>>, Error> {
    // A contiguous float64 (N, 4, 4) array (the usual case) is copied out whole: no borrow of it
    // outlives the copy, so numpy's borrow tracking is not needed (it cost more than the copy:
    // 2.45 k -> 1.65 k instructions per array of 10 poses under callgrind).
    if let Ok(arr) = value.cast::<numpy::PyArrayDyn<f64>>() {
        let shape = arr.shape();
        // C order only: to_vec copies the memory as laid out, and a Fortran-ordered array is
        // contiguous too.
        if shape.len() == 3 && shape[1] == 4 && shape[2] == 4 && arr.is_c_contiguous() {
            if let Ok(flat) = arr.to_vec() {
                return Ok(flat.chunks_exact(16).map(Matrix4::from_row_slice).collect());
            }
        }
    }
    matrices(&float_array(py, value, argument)?, argument)
}

/// The `(robot_poses, camera_poses)` arguments of a calibration, each an array-like `(N, 4, 4)`
/// (see [`batch`]), named so in errors.
#[allow(clippy::type_complexity)]
pub fn pose_pair(
    py: Python<'_>,
    robot_poses: &Bound<'_, PyAny>,
    camera_poses: &Bound<'_, PyAny>,
) -> Result<(Vec<Matrix4<f64>>, Vec<Matrix4<f64>>), Error> {
    Ok((batch(py, robot_poses, "robot_poses")?, batch(py, camera_poses, "camera_poses")?))
}

/// One row-major `(4, 4)` matrix.
pub fn matrix(array: &PyReadonlyArrayDyn<'_, f64>, argument: &str) -> Result<Matrix4<f64>, Error> {
    let view = array.as_array();
    let shape = view.shape();
    if shape != [4, 4] {
        return Err(Error::ShapeMismatch {
            location: Location::whole(argument),
            expected: "an array of shape (4, 4)".into(),
            got: shape_text(shape),
            remedy: "pass one 4x4 row-major homogeneous matrix".into(),
        });
    }
    Ok(Matrix4::from_fn(|r, c| view[[r, c]]))
}

/// A `(4, 4)` float64 array, row-major.
pub fn matrix_to_py<'py>(py: Python<'py>, m: &Matrix4<f64>) -> Bound<'py, PyArray2<f64>> {
    PyArray2::from_owned_array(py, Array2::from_shape_fn((4, 4), |(r, c)| m[(r, c)]))
}

/// A `(K, 4, 4)` float64 array.
pub fn matrices_to_py<'py>(py: Python<'py>, ms: &[Matrix4<f64>]) -> Bound<'py, PyArray3<f64>> {
    let arr = numpy::ndarray::Array3::from_shape_fn((ms.len(), 4, 4), |(k, r, c)| ms[k][(r, c)]);
    PyArray3::from_owned_array(py, arr)
}

/// A 1-D float64 array.
pub fn vector_to_py<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}

/// `(M, 2)` int64 index pairs.
pub fn pairs_to_py<'py>(py: Python<'py>, pairs: &[(usize, usize)]) -> Bound<'py, PyArray2<i64>> {
    PyArray2::from_owned_array(
        py,
        Array2::from_shape_fn((pairs.len(), 2), |(k, c)| {
            let v = if c == 0 { pairs[k].0 } else { pairs[k].1 };
            v as i64
        }),
    )
}

/// Any array-like as a read-only float64 array: float64 ndarrays as they are (no copy), anything
/// else through `numpy.asarray(value, dtype=float64)`.
pub fn float_array<'py>(
    py: Python<'py>,
    value: &Bound<'py, PyAny>,
    argument: &str,
) -> Result<PyReadonlyArrayDyn<'py, f64>, Error> {
    if let Ok(arr) = value.cast::<numpy::PyArrayDyn<f64>>() {
        return Ok(arr.readonly());
    }
    let complex = py.import("numpy").and_then(|np| np.call_method1("iscomplexobj", (value,))?.extract::<bool>());
    if complex.unwrap_or(false) {
        return Err(Error::invalid(
            Location::whole(argument),
            "is complex",
            "pass real numbers (the imaginary part would be dropped silently otherwise)",
        ));
    }
    let converted = py
        .import("numpy")
        .and_then(|np| {
            let kwargs = pyo3::types::PyDict::new(py);
            kwargs.set_item("dtype", "float64")?;
            np.call_method("asarray", (value,), Some(&kwargs))
        })
        .and_then(|a| Ok(a.cast_into::<numpy::PyArrayDyn<f64>>()?.readonly()));
    converted.map_err(|e| {
        Error::invalid(
            Location::whole(argument),
            format!("cannot be read as an array of numbers ({})", e.value(py)),
            "pass a numpy array (or nested lists) of floats",
        )
    })
}
