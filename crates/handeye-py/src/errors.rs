//! The one place where library errors become Python exceptions (classes in `handeye.errors`).

use handeye::Error;
use pyo3::prelude::*;
use pyo3::types::PyAnyMethods;

fn class_name(error: &Error) -> &'static str {
    match error {
        Error::InvalidInput { .. } | Error::ShapeMismatch { .. } => "InvalidInputError",
        Error::InsufficientData { .. } | Error::DegenerateMotion { .. } => "DegenerateMotionError",
        Error::NotConverged { .. } => "ConvergenceError",
        Error::Internal { .. } => "InternalError",
    }
}

/// Converts a library error into the matching `handeye.errors` exception, with the argument and
/// index as attributes where the error has them.
pub fn to_py(py: Python<'_>, error: Error) -> PyErr {
    let build = || -> PyResult<PyErr> {
        let module = py.import("handeye.errors")?;
        let class = module.getattr(class_name(&error))?;
        let exc = class.call1((error.to_string(),))?;
        let location = match &error {
            Error::InvalidInput { location, .. } | Error::ShapeMismatch { location, .. } => Some(location),
            _ => None,
        };
        if let Some(loc) = location {
            exc.setattr("argument", loc.argument.as_str())?;
            exc.setattr("index", loc.index)?;
        }
        Ok(PyErr::from_value(exc))
    };
    build().unwrap_or_else(|e| e)
}

/// `result.or_py(py)?`: a library result, its error as the matching Python exception ([`to_py`]).
pub trait OrPy<T> {
    fn or_py(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> OrPy<T> for Result<T, Error> {
    fn or_py(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}
