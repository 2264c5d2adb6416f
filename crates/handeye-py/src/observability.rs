//! `handeye.Observability`: how well the rotation axes cover directions.

use pyo3::prelude::*;
use pyo3::types::PyDict;

/// How well the camera rotation axes cover directions (what makes X determinable).
///
/// `rotating_motions`: motions that rotate the camera by more than 1 degree.
/// `axis_spread_deg`: spread of their rotation axes (for two axes, the angle between them).
/// `dominant_axis`: the dominant rotation axis, camera frame (sign arbitrary).
#[pyclass(frozen, module = "handeye", name = "Observability")]
pub struct PyObservability {
    #[pyo3(get)]
    pub(crate) rotating_motions: usize,
    #[pyo3(get)]
    pub(crate) axis_spread_deg: f64,
    #[pyo3(get)]
    pub(crate) dominant_axis: (f64, f64, f64),
}

#[pymethods]
impl PyObservability {
    /// As a JSON-ready dict.
    pub(crate) fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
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
