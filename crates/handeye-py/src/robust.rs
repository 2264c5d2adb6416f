//! `handeye.RobustReport` (what the robust pipeline selected and rejected) and the parsing of
//! the `robust=` options mapping.

use crate::settings::ROBUST;
use handeye::robust::{PairCount, Refit, RobustOptions, RobustReport};
use handeye::{Error, Location};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::str::FromStr;

/// The fields of `RobustOptions` the core's check names, and their keys in `robust=`.
const CORE_NAMES: [(&str, &str); 13] = [
    ("min_angle", "min_angle_deg"),
    ("max_angle", "max_angle_deg"),
    ("pair_count", "pairs"),
    ("max_pairs", "max_pairs"),
    ("exhaustive_frames", "exhaustive_frames"),
    ("ransac", "ransac"),
    ("ransac_options.probability", "probability"),
    ("ransac_options.initial_outlier_rate", "outlier_rate"),
    ("ransac_options.max_samples", "max_samples"),
    ("ransac_options.rotation_threshold", "rotation_threshold_deg"),
    ("ransac_options.translation_threshold", "translation_threshold_mm"),
    ("refit", "refit"),
    ("max_motions", "max_motions"),
];

/// Robust options from the `robust=` mapping (None: the defaults).
pub fn parse_options(robust: Option<&Bound<'_, PyAny>>) -> Result<RobustOptions, Error> {
    let mut o = RobustOptions::default();
    let Some(robust) = robust.filter(|r| !r.is_none()) else { return Ok(o) };
    let r = &ROBUST;
    for (key, value) in r.entries(robust, "None or a dict")? {
        // None derives the threshold from the data; a number must be a positive threshold.
        let optional_threshold = |scale: f64| -> Result<Option<f64>, Error> {
            if value.is_none() {
                Ok(None)
            } else {
                let t = r.number(&key, &value)?;
                if !(t.is_finite() && t > 0.0) {
                    return Err(r.bad(&key, &format!("is {t}"), "give a positive threshold, or None to derive it"));
                }
                Ok(Some(t * scale))
            }
        };
        match key.as_str() {
            "min_angle_deg" => o.min_angle = r.number(&key, &value)?.to_radians(),
            "max_angle_deg" => o.max_angle = r.number(&key, &value)?.to_radians(),
            "pairs" => {
                // Python and numpy integers (anything with __index__ but not a bool) are counts.
                let integral =
                    !value.is_instance_of::<pyo3::types::PyBool>() && value.hasattr("__index__").unwrap_or(false);
                o.pair_count = if integral {
                    PairCount::Count(r.count(
                        &key,
                        &value.call_method0("__index__").map_err(|_| r.bad(&key, "is not an integer", "give one"))?,
                    )?)
                } else {
                    PairCount::Fraction(r.number(&key, &value)?)
                }
            }
            // 0 is Python's "no bound" (None is refused, as it always was).
            "max_pairs" => o.max_pairs = Some(r.count(&key, &value)?).filter(|&n| n > 0),
            "exhaustive_frames" => o.exhaustive_frames = r.count(&key, &value)?,
            "ransac" => {
                o.ransac = value.extract::<bool>().map_err(|_| r.bad(&key, "is not True or False", "give a bool"))?
            }
            "probability" => o.ransac_options.probability = r.number(&key, &value)?,
            "outlier_rate" => o.ransac_options.initial_outlier_rate = r.number(&key, &value)?,
            "max_samples" => o.ransac_options.max_samples = r.count(&key, &value)?,
            "rotation_threshold_deg" => {
                o.ransac_options.rotation_threshold = optional_threshold(std::f64::consts::PI / 180.0)?
            }
            "translation_threshold_mm" => o.ransac_options.translation_threshold = optional_threshold(1e-3)?,
            "seed" => {
                o.ransac_options.seed =
                    value.extract::<u64>().map_err(|_| r.bad(&key, "is not a non-negative integer", "give one"))?
            }
            "max_motions" => {
                o.max_motions = if value.is_none() { None } else { Some(r.count(&key, &value)?) };
            }
            "refit" => {
                let s = r.string(&key, &value, "consensus")?;
                o.refit = Refit::from_str(&s).map_err(|e| r.renamed(e, &CORE_NAMES))?;
            }
            _ => return Err(r.unknown(&key)),
        }
    }
    o.validate().map_err(|e| r.renamed(e, &CORE_NAMES))?;
    Ok(o)
}

/// What the robust pipeline (`method="robust"`, seed 001) selected and rejected.
///
/// Movement indices are rows of `Calibration.motion_pairs`; pose indices are positions in the
/// poses given.
///
/// Attributes:
///     inner_method: the solver of the consensus and the final solve (RANSAC's two-movement samples
///         are solved in closed form).
///     formed, candidates: movements formed; movements left by the angle pre-selection.
///     partners: for a long recording, the partners each pose drew in the sample of movements
///         (stratified by time; robust={"max_motions": ...}); None when every pair was formed.
///     angle_range_deg: the pre-selection range used (widened to [1, 180] when the requested one
///         kept under a quarter of the rotating movements or RANSAC failed on it; see note).
///     exhaustive: whether the pairs were found by the exhaustive search (else the scalable one).
///     selected_motions: (K,) int64, the movements in the selected pairs.
///     selected_pairs: (P, 2) int64, the selected movement pairs, best rated first.
///     pair_ratings: (P,) float64, |a_i . a_j| of each pair (seed 001 eq. 10).
///     condition_before, condition_after: sigma_1 / sigma_6 of the Daniilidis system on the
///         candidates and on the selected movements (seed 001 sec. 4.1).
///     ransac: whether RANSAC ran; samples, samples_required: samples solved and asked for by
///         the adaptive formula (None without RANSAC).
///     rotation_threshold_deg, translation_threshold_mm: the consensus thresholds (None without).
///     motion_inliers: (M,) bool per movement: consistent with X.
///     pose_inliers: (N,) bool per pose: not an outlier (most of its movements agree with X).
///     outlier_poses: (k,) int64, the poses judged bad.
///     refit: "consensus" or "selected"; used: movements in the final solve.
///     note: what the pipeline had to do differently from its settings (e.g. RANSAC found no
///         consensus and every movement was used), else None.
#[pyclass(frozen, module = "handeye", name = "RobustReport")]
#[derive(Clone)]
pub struct PyRobustReport {
    #[pyo3(get)]
    inner_method: String,
    #[pyo3(get)]
    formed: usize,
    #[pyo3(get)]
    partners: Option<usize>,
    #[pyo3(get)]
    candidates: usize,
    #[pyo3(get)]
    angle_range_deg: (f64, f64),
    #[pyo3(get)]
    exhaustive: bool,
    selected: Vec<usize>,
    pairs: Vec<(usize, usize, f64)>,
    #[pyo3(get)]
    condition_before: f64,
    #[pyo3(get)]
    condition_after: f64,
    #[pyo3(get)]
    ransac: bool,
    #[pyo3(get)]
    samples: Option<usize>,
    #[pyo3(get)]
    samples_required: Option<usize>,
    #[pyo3(get)]
    rotation_threshold_deg: Option<f64>,
    #[pyo3(get)]
    translation_threshold_mm: Option<f64>,
    motion_inliers: Vec<bool>,
    pose_inliers: Vec<bool>,
    #[pyo3(get)]
    refit: String,
    #[pyo3(get)]
    used: usize,
    #[pyo3(get)]
    note: Option<String>,
}

impl PyRobustReport {
    pub fn from_library(r: &RobustReport, inner: &str) -> Self {
        let ransac = r.ransac.as_ref();
        Self {
            inner_method: inner.to_owned(),
            formed: r.formed,
            partners: r.partners,
            candidates: r.candidates,
            angle_range_deg: (r.angle_range.0.to_degrees(), r.angle_range.1.to_degrees()),
            exhaustive: r.exhaustive,
            selected: r.selection.motions.clone(),
            pairs: r.selection.pairs.clone(),
            condition_before: r.selection.condition_before,
            condition_after: r.selection.condition_after,
            ransac: ransac.is_some(),
            samples: ransac.map(|f| f.samples),
            samples_required: ransac.map(|f| f.samples_required),
            rotation_threshold_deg: ransac.map(|f| f.rotation_threshold.to_degrees()),
            translation_threshold_mm: ransac.map(|f| f.translation_threshold * 1e3),
            motion_inliers: r.motion_inliers.clone(),
            pose_inliers: r.pose_inliers.clone(),
            refit: r.refit.as_str().to_owned(),
            used: r.used,
            note: r.note.clone(),
        }
    }

    pub fn pose_inliers_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_vec(py, self.pose_inliers.clone())
    }

    pub fn motion_inliers_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_vec(py, self.motion_inliers.clone())
    }

    /// Inverse of `to_dict`, for `Calibration.from_dict`.
    pub fn from_dict(d: &Bound<'_, PyDict>) -> Result<Self, Error> {
        let bad = |key: &str| {
            Error::invalid(
                Location::whole(&format!("calibration dict key \"robust\".{key}")),
                "is missing or has the wrong type",
                "pass a dict written by Calibration.to_dict (or its JSON)",
            )
        };
        fn get<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str) -> Option<T> {
            d.get_item(key).ok().flatten().and_then(|v| v.extract::<T>().ok())
        }
        let rows: Vec<Vec<usize>> = get(d, "selected_pairs").ok_or_else(|| bad("selected_pairs"))?;
        let pairs: Vec<(usize, usize)> = rows
            .iter()
            .map(|r| match r.as_slice() {
                [i, j] => Ok((*i, *j)),
                _ => Err(bad("selected_pairs")),
            })
            .collect::<Result<_, _>>()?;
        let range: Vec<f64> = get(d, "angle_range_deg").ok_or_else(|| bad("angle_range_deg"))?;
        let [lo, hi] = range.as_slice() else { return Err(bad("angle_range_deg")) };
        let ratings: Vec<f64> = get(d, "pair_ratings").ok_or_else(|| bad("pair_ratings"))?;
        if pairs.len() != ratings.len() {
            return Err(bad("pair_ratings"));
        }
        // A stored number is finite (to_dict writes none that is not, but null for infinity).
        let finite =
            |key: &str, values: &[f64]| if values.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(bad(key)) };
        finite("angle_range_deg", &range)?;
        finite("pair_ratings", &ratings)?;
        let rotation_threshold_deg: Option<f64> = get(d, "rotation_threshold_deg").unwrap_or(None);
        let translation_threshold_mm: Option<f64> = get(d, "translation_threshold_mm").unwrap_or(None);
        finite("rotation_threshold_deg", rotation_threshold_deg.as_slice())?;
        finite("translation_threshold_mm", translation_threshold_mm.as_slice())?;
        // Thresholds and condition numbers may be null (JSON has no infinity).
        let float_or_inf = |key: &str| -> Result<f64, Error> {
            let v = d.get_item(key).ok().flatten().ok_or_else(|| bad(key))?;
            if v.is_none() {
                Ok(f64::INFINITY)
            } else {
                v.extract::<f64>().map_err(|_| bad(key))
            }
        };
        Ok(Self {
            inner_method: get(d, "inner_method").ok_or_else(|| bad("inner_method"))?,
            formed: get(d, "formed").ok_or_else(|| bad("formed"))?,
            // Older dicts have no "partners": they predate the sample, and formed every pair.
            partners: get(d, "partners").unwrap_or(None),
            candidates: get(d, "candidates").ok_or_else(|| bad("candidates"))?,
            angle_range_deg: (*lo, *hi),
            exhaustive: get(d, "exhaustive").ok_or_else(|| bad("exhaustive"))?,
            selected: get(d, "selected_motions").ok_or_else(|| bad("selected_motions"))?,
            pairs: pairs.into_iter().zip(ratings).map(|((i, j), s)| (i, j, s)).collect(),
            condition_before: float_or_inf("condition_before")?,
            condition_after: float_or_inf("condition_after")?,
            ransac: get(d, "ransac").ok_or_else(|| bad("ransac"))?,
            samples: get(d, "samples").unwrap_or(None),
            samples_required: get(d, "samples_required").unwrap_or(None),
            rotation_threshold_deg,
            translation_threshold_mm,
            motion_inliers: get(d, "motion_inliers").ok_or_else(|| bad("motion_inliers"))?,
            pose_inliers: get(d, "pose_inliers").ok_or_else(|| bad("pose_inliers"))?,
            refit: get(d, "refit").ok_or_else(|| bad("refit"))?,
            used: get(d, "used").ok_or_else(|| bad("used"))?,
            note: get(d, "note").unwrap_or(None),
        })
    }
}

fn indices<'py>(py: Python<'py>, v: impl Iterator<Item = usize>) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_vec(py, v.map(|k| k as i64).collect())
}

fn finite_or_none(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

#[pymethods]
impl PyRobustReport {
    #[getter]
    fn selected_motions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        indices(py, self.selected.iter().copied())
    }

    #[getter]
    fn selected_pairs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let rows: Vec<Vec<i64>> = self.pairs.iter().map(|&(i, j, _)| vec![i as i64, j as i64]).collect();
        if rows.is_empty() {
            return Ok(numpy::PyArray2::zeros(py, [0, 2], false));
        }
        Ok(PyArray2::from_vec2(py, &rows)?)
    }

    #[getter]
    fn pair_ratings<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.pairs.iter().map(|p| p.2).collect())
    }

    /// The rating s_M of the selected set (seed 001 eq. 11).
    #[getter]
    fn rating(&self) -> f64 {
        self.pairs.iter().map(|p| p.2).sum()
    }

    #[getter]
    fn motion_inliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.motion_inliers_array(py)
    }

    #[getter]
    fn pose_inliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.pose_inliers_array(py)
    }

    #[getter]
    fn outlier_poses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        indices(py, self.pose_inliers.iter().enumerate().filter(|(_, &ok)| !ok).map(|(k, _)| k))
    }

    /// As a JSON-ready dict (infinite condition numbers as None).
    pub fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("inner_method", &self.inner_method)?;
        d.set_item("formed", self.formed)?;
        d.set_item("partners", self.partners)?;
        d.set_item("candidates", self.candidates)?;
        d.set_item("angle_range_deg", vec![self.angle_range_deg.0, self.angle_range_deg.1])?;
        d.set_item("exhaustive", self.exhaustive)?;
        d.set_item("selected_motions", PyList::new(py, &self.selected)?)?;
        let pairs: Vec<Vec<usize>> = self.pairs.iter().map(|&(i, j, _)| vec![i, j]).collect();
        d.set_item("selected_pairs", pairs)?;
        d.set_item("pair_ratings", PyList::new(py, self.pairs.iter().map(|p| p.2))?)?;
        d.set_item("condition_before", finite_or_none(self.condition_before))?;
        d.set_item("condition_after", finite_or_none(self.condition_after))?;
        d.set_item("ransac", self.ransac)?;
        d.set_item("samples", self.samples)?;
        d.set_item("samples_required", self.samples_required)?;
        d.set_item("rotation_threshold_deg", self.rotation_threshold_deg)?;
        d.set_item("translation_threshold_mm", self.translation_threshold_mm)?;
        d.set_item("motion_inliers", PyList::new(py, &self.motion_inliers)?)?;
        d.set_item("pose_inliers", PyList::new(py, &self.pose_inliers)?)?;
        d.set_item("refit", &self.refit)?;
        d.set_item("used", self.used)?;
        d.set_item("note", self.note.as_deref())?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let bad = self.pose_inliers.iter().filter(|&&ok| !ok).count();
        format!(
            "RobustReport(inner_method='{}', candidates={}, selected_motions={}, condition {:.3} -> {:.3}, \
             outlier_poses={bad} of {}, used={})",
            self.inner_method,
            self.candidates,
            self.selected.len(),
            self.condition_before,
            self.condition_after,
            self.pose_inliers.len(),
            self.used
        )
    }
}
