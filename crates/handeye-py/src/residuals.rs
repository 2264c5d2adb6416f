//! `handeye.Residuals`: per-motion (or per-pose) disagreements, in degrees and millimetres.

use crate::convert;
use handeye::residuals::Summary;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

pub(crate) fn summary_dict<'py>(py: Python<'py>, r: &PyResiduals) -> PyResult<Bound<'py, PyDict>> {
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
    pub(crate) rotation: Vec<f64>,
    pub(crate) translation: Vec<f64>,
}

impl PyResiduals {
    pub(crate) fn new(rotation_deg: Vec<f64>, translation_mm: Vec<f64>) -> Self {
        Self { rotation: rotation_deg, translation: translation_mm }
    }

    /// The library's residuals (radians, metres) in the report units (degrees, millimetres).
    pub(crate) fn from_library(r: &handeye::residuals::Residuals) -> Self {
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
    pub(crate) fn __repr__(&self) -> String {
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
