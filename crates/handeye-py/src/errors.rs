//! The one place where library errors become Python exceptions (classes in `handeye.errors`).

use handeye::{Error, Location};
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

/// A core error that names the fields of its options (one, or several joined by ", ") with each
/// field as the Python caller wrote it (`name_of`; a field it does not know leaves the error as
/// it is, as do other kinds of error).
pub fn renamed(error: Error, name_of: impl Fn(&str) -> Option<String>) -> Error {
    let Error::InvalidInput { location, reason, remedy } = error else { return error };
    let names: Option<Vec<String>> = location.argument.split(", ").map(name_of).collect();
    let location = match names {
        Some(mut names) => {
            names.dedup(); // two fields of one argument, e.g. the (deg, mm) pair's
            Location { argument: names.join(", "), index: location.index }
        }
        None => location,
    };
    Error::InvalidInput { location, reason, remedy }
}
