//! `Calibration.diagnostics`: the findings in words, with the numbers behind them.

use crate::convert;
use handeye::findings::{screw_findings, screw_report, Finding, Severity};
use handeye::Calibration;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// One finding as stored and serialized: `(severity, code, message)`.
#[derive(Clone, Debug, PartialEq)]
pub struct FindingRow {
    pub severity: String,
    pub code: String,
    pub message: String,
}

impl FindingRow {
    pub fn of(f: &Finding) -> Self {
        Self { severity: f.severity.as_str().to_owned(), code: f.code.to_owned(), message: f.message.clone() }
    }

    fn is_warning(&self) -> bool {
        self.severity == Severity::Warning.as_str()
    }

    pub fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("severity", &self.severity)?;
        d.set_item("code", &self.code)?;
        d.set_item("message", &self.message)?;
        Ok(d)
    }

    pub fn from_dict(d: &Bound<'_, PyAny>) -> Option<Self> {
        let get = |k: &str| d.get_item(k).ok()?.extract::<String>().ok();
        Some(Self { severity: get("severity")?, code: get("code")?, message: get("message")? })
    }
}

/// The findings on `cal` (cheap ones: no per-motion screw check).
pub fn quick_findings(cal: &Calibration) -> Vec<FindingRow> {
    handeye::findings::findings(cal).iter().map(FindingRow::of).collect()
}

/// Screw congruence per motion, as Python sees it.
struct ScrewData {
    angle_deg: Vec<f64>,
    along_axis_mm: Vec<f64>,
    flagged: Vec<(usize, usize)>,
    suspect_poses: Vec<usize>,
}

/// What the data say about X: findings (each a dict with `severity` "warning" or "note", a stable
/// `code` and a `message` that says what to do), and the numbers behind them. The per-motion screw
/// congruence is computed for results of this session; a Calibration restored with `from_dict`
/// keeps its findings but not the per-motion arrays (None).
#[pyclass(frozen, module = "handeye", name = "Diagnostics")]
pub struct PyDiagnostics {
    findings: Vec<FindingRow>,
    screw: Option<ScrewData>,
    singular_values: Option<Vec<f64>>,
    axis_spread_deg: f64,
    largest_rotation_deg: Option<f64>,
    rotating_motions: usize,
}

impl PyDiagnostics {
    /// From a live calibration: the quick findings plus the screw report's.
    pub fn live(cal: &Calibration, quick: &[FindingRow], singular_values: Option<Vec<f64>>) -> Self {
        let report = screw_report(&cal.motions);
        let mut findings = quick.to_vec();
        let screw = screw_findings(&report, cal);
        let at = if screw.iter().any(|f| f.severity == Severity::Warning) { 0 } else { findings.len() };
        findings.splice(at..at, screw.iter().map(FindingRow::of));
        let pair = |k: usize| (cal.motions[k].from, cal.motions[k].to);
        Self {
            findings,
            screw: Some(ScrewData {
                angle_deg: report.angle_defects.iter().map(|a| a.to_degrees()).collect(),
                along_axis_mm: report.along_axis_defects.iter().map(|d| d * 1e3).collect(),
                flagged: report.flagged.iter().map(|&k| pair(k)).collect(),
                suspect_poses: report.suspect_poses,
            }),
            singular_values,
            axis_spread_deg: cal.observability.axis_spread.to_degrees(),
            largest_rotation_deg: Some(cal.observability.largest_rotation.to_degrees()),
            rotating_motions: cal.observability.rotating_motions,
        }
    }

    /// From a restored calibration: its stored findings and observability only.
    pub fn restored(
        findings: &[FindingRow],
        singular_values: Option<Vec<f64>>,
        axis_spread_deg: f64,
        rotating_motions: usize,
    ) -> Self {
        Self {
            findings: findings.to_vec(),
            screw: None,
            singular_values,
            axis_spread_deg,
            largest_rotation_deg: None,
            rotating_motions,
        }
    }

    fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        for f in &self.findings {
            out.push(format!("{}: {}", f.severity, f.message));
        }
        if out.is_empty() {
            out.push("no findings".to_owned());
        }
        out
    }
}

#[pymethods]
impl PyDiagnostics {
    /// Every finding, warnings first: dicts with `severity`, `code`, `message`.
    #[getter]
    fn findings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.findings.iter().map(|f| f.to_dict(py)).collect::<PyResult<Vec<_>>>()?)
    }
    /// The warning messages alone (empty when the data raise no doubt).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.findings.iter().filter(|f| f.is_warning()).map(|f| f.message.clone()).collect()
    }
    /// The codes of every finding, e.g. ["narrow_axes", "uncertainty"].
    #[getter]
    fn codes(&self) -> Vec<String> {
        self.findings.iter().map(|f| f.code.clone()).collect()
    }
    /// (8,) singular values of Daniilidis' stacked system for the motions, largest first.
    #[getter]
    fn singular_values<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.singular_values.as_ref().map(|s| convert::vector_to_py(py, s.clone()))
    }
    /// sigma_1 / sigma_6 of that system (its rank is 6 for usable data): large means weak.
    #[getter]
    fn condition(&self) -> Option<f64> {
        let s = self.singular_values.as_ref()?;
        (s.len() >= 6 && s[5] > 0.0).then(|| s[0] / s[5])
    }
    /// Spread of the camera rotation axes (degrees; for two axes, the angle between them).
    #[getter]
    fn axis_spread_deg(&self) -> f64 {
        self.axis_spread_deg
    }
    /// The largest camera rotation among the motions (degrees); None when restored.
    #[getter]
    fn largest_rotation_deg(&self) -> Option<f64> {
        self.largest_rotation_deg
    }
    /// Motions that rotate the camera by more than 1 degree.
    #[getter]
    fn rotating_motions(&self) -> usize {
        self.rotating_motions
    }
    /// (M,) |angle of A - angle of B| per motion, degrees (the screw congruence; 0 for exact data).
    #[getter]
    fn screw_angle_defect_deg<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.screw.as_ref().map(|s| convert::vector_to_py(py, s.angle_deg.clone()))
    }
    /// (M,) |d of A - d of B| per motion, mm, `d = t . n` the translation along the screw axis
    /// (equal for any X, Chen 1991); NaN where not compared (rotations under 10 or over 170
    /// degrees, whose axes are too uncertain).
    #[getter]
    fn screw_along_axis_defect_mm<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.screw.as_ref().map(|s| convert::vector_to_py(py, s.along_axis_mm.clone()))
    }
    /// (K, 2) pose pairs of the motions whose screws disagree far beyond the rest.
    #[getter]
    fn flagged_motions<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<i64>>> {
        self.screw.as_ref().map(|s| convert::pairs_to_py(py, &s.flagged))
    }
    /// Poses in more than half of whose motions a flag falls (the likely culprits).
    #[getter]
    fn suspect_poses(&self) -> Option<Vec<usize>> {
        self.screw.as_ref().map(|s| s.suspect_poses.clone())
    }
    /// As a JSON-ready dict (findings and the summary numbers; not the per-motion arrays).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("findings", self.findings(py)?)?;
        d.set_item("condition", self.condition())?;
        d.set_item("axis_spread_deg", self.axis_spread_deg)?;
        d.set_item("largest_rotation_deg", self.largest_rotation_deg)?;
        d.set_item("rotating_motions", self.rotating_motions)?;
        d.set_item("flagged_motions", self.screw.as_ref().map(|s| s.flagged.clone()))?;
        d.set_item("suspect_poses", self.suspect_poses())?;
        Ok(d)
    }
    fn __str__(&self) -> String {
        self.lines().join("\n")
    }
    fn __repr__(&self) -> String {
        let warnings = self.findings.iter().filter(|f| f.is_warning()).count();
        format!("Diagnostics({warnings} warnings, {} findings)", self.findings.len())
    }
}
