//! What a refinement reports to Python (`Calibration.refinement`, and `Calibration.reprojection`
//! for a calibration from the pixels), kept by `to_dict`.

use handeye::refine::reprojection::PixelFit;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// What the refinement reports: the 6 x 6 covariance of X (row-major), the noise model behind
/// the weights, the loss and each observation's weight.
#[derive(Clone, Debug)]
pub(crate) struct Refined {
    pub(crate) covariance_x: Vec<f64>,
    /// The covariance of every parameter, row-major: 12 x 12 over poses (X then Y), 6 x 6 over
    /// motions (empty when stored before it was recorded).
    pub(crate) covariance: Vec<f64>,
    pub(crate) noise_rotation_deg: f64,
    pub(crate) noise_translation_mm: f64,
    /// Per axis: rotation about x, y, z (deg), translation along x, y, z (mm).
    pub(crate) noise_axes: Vec<f64>,
    pub(crate) robot_noise_rotation_deg: f64,
    pub(crate) robot_noise_translation_mm: f64,
    pub(crate) noise_estimated: bool,
    pub(crate) chi2_per_dof: Option<f64>,
    pub(crate) loss: String,
    pub(crate) iterations: usize,
    /// Whether the last Levenberg-Marquardt round met its stopping rule (None: stored before
    /// this was recorded).
    pub(crate) converged: Option<bool>,
    /// Per pose (or motion) of the caller: its weight in the refinement, None if left out.
    pub(crate) weights: Vec<Option<f64>>,
    pub(crate) small_sample_factor: f64,
    /// Per block (X's rotation, X's translation, Y's rotation, Y's translation): how much its
    /// sigma was widened because the residuals spread more than the noise model says.
    pub(crate) misfit: Vec<f64>,
    /// Degrees of freedom behind the estimated noise (infinite when stated or not recorded).
    pub(crate) noise_dof: f64,
    /// "independent" (per pose) or "accumulating" (odometry: X from the steps between poses).
    pub(crate) camera_errors: String,
    /// Von Neumann's ratios of the pose residuals in time order (rotation, translation), where tested.
    pub(crate) serial_ratios: Option<(f64, f64)>,
}

impl Refined {
    /// `total`: how many poses (or motions) the caller gave.
    pub(crate) fn of(r: &handeye::refine::Refinement, total: usize) -> Self {
        let mut weights = vec![None; total];
        for (&i, &w) in r.indices.iter().zip(&r.weights) {
            if let Some(slot) = weights.get_mut(i) {
                *slot = Some(w);
            }
        }
        let c = r.covariance_x();
        let n = r.covariance.nrows();
        Refined {
            covariance_x: (0..36).map(|k| c[(k / 6, k % 6)]).collect(),
            covariance: (0..n * n).map(|k| r.covariance[(k / n, k % n)]).collect(),
            noise_rotation_deg: r.noise.camera_rotation.to_degrees(),
            noise_translation_mm: r.noise.camera_translation * 1e3,
            noise_axes: r
                .noise
                .camera_axes
                .iter()
                .enumerate()
                .map(|(k, v)| if k < 3 { v.to_degrees() } else { v * 1e3 })
                .collect(),
            robot_noise_rotation_deg: r.noise.robot_rotation.to_degrees(),
            robot_noise_translation_mm: r.noise.robot_translation * 1e3,
            noise_estimated: r.noise.estimated,
            chi2_per_dof: Some(r.noise.chi2_per_dof),
            loss: r.loss.as_str().to_owned(),
            iterations: r.iterations,
            converged: Some(r.converged),
            weights,
            small_sample_factor: r.small_sample_factor,
            misfit: r.misfit.clone(),
            noise_dof: r.noise_dof,
            camera_errors: r.camera_errors.as_str().to_owned(),
            serial_ratios: r.serial.map(|s| (s.rotation, s.translation)),
        }
    }

    /// The noise model in the core's units, as the prediction of a pose needs it.
    pub(crate) fn noise_model(&self) -> handeye::refine::NoiseModel {
        let axes: [f64; 6] = std::array::from_fn(|k| {
            let v = self.noise_axes.get(k).copied().unwrap_or(0.0);
            if k < 3 {
                v.to_radians()
            } else {
                v * 1e-3
            }
        });
        handeye::refine::NoiseModel {
            camera_rotation: self.noise_rotation_deg.to_radians(),
            camera_translation: self.noise_translation_mm * 1e-3,
            camera_axes: axes,
            robot_rotation: self.robot_noise_rotation_deg.to_radians(),
            robot_translation: self.robot_noise_translation_mm * 1e-3,
            estimated: self.noise_estimated,
            chi2_per_dof: self.chi2_per_dof.unwrap_or(1.0),
        }
    }

    pub(crate) fn sigma(&self, k: usize) -> f64 {
        self.covariance_x.get(7 * k).copied().unwrap_or(f64::NAN).max(0.0).sqrt()
    }

    pub(crate) fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rd = PyDict::new(py);
        let rows: Vec<&[f64]> = self.covariance_x.chunks(6).collect();
        rd.set_item("covariance_x", PyList::new(py, rows)?)?;
        // Not recorded (a file written before it was, read back): null, as such files are read.
        if self.covariance.is_empty() {
            rd.set_item("covariance", py.None())?;
        } else {
            let n = (self.covariance.len() as f64).sqrt().round() as usize;
            let rows: Vec<&[f64]> = self.covariance.chunks(n.max(1)).collect();
            rd.set_item("covariance", PyList::new(py, rows)?)?;
        }
        rd.set_item("noise_rotation_deg", self.noise_rotation_deg)?;
        rd.set_item("noise_translation_mm", self.noise_translation_mm)?;
        rd.set_item("noise_axes_deg_mm", PyList::new(py, &self.noise_axes)?)?;
        rd.set_item("robot_noise_rotation_deg", self.robot_noise_rotation_deg)?;
        rd.set_item("robot_noise_translation_mm", self.robot_noise_translation_mm)?;
        rd.set_item("noise_estimated", self.noise_estimated)?;
        rd.set_item("chi2_per_dof", self.chi2_per_dof)?;
        rd.set_item("loss", &self.loss)?;
        rd.set_item("iterations", self.iterations)?;
        rd.set_item("converged", self.converged)?;
        rd.set_item("weights", PyList::new(py, &self.weights)?)?;
        rd.set_item("small_sample_factor", self.small_sample_factor)?;
        rd.set_item("misfit", PyList::new(py, &self.misfit)?)?;
        rd.set_item("noise_dof", Some(self.noise_dof).filter(|v| v.is_finite()))?;
        rd.set_item("camera_errors", &self.camera_errors)?;
        rd.set_item("serial_ratios", self.serial_ratios)?;
        Ok(rd)
    }
}

/// One image of a calibration from the pixels.
#[derive(Clone, Debug)]
pub(crate) struct ViewRow {
    pub(crate) rms_start_px: f64,
    pub(crate) rms_final_px: f64,
    pub(crate) rms_fitted_px: f64,
    pub(crate) correction_deg: f64,
    pub(crate) correction_mm: f64,
    pub(crate) statistic: f64,
    pub(crate) used: bool,
    pub(crate) points: usize,
}

/// What the pixel refinement reports: its noise model, the camera it ended with, and each image.
#[derive(Clone, Debug)]
pub(crate) struct PixelReport {
    pub(crate) pixel_sigma_px: f64,
    pub(crate) robot_noise_deg_mm: (f64, f64),
    pub(crate) pixel_noise_estimated: bool,
    pub(crate) robot_noise_estimated: bool,
    pub(crate) chi2_per_dof: f64,
    pub(crate) camera_model: String,
    /// 3 x 3, row-major.
    pub(crate) camera_matrix: Vec<f64>,
    pub(crate) distortion: Vec<f64>,
    /// One sigma of fx, fy, cx, cy and the refined coefficients; empty when not refined.
    pub(crate) intrinsics_sigma: Vec<f64>,
    pub(crate) intrinsics_refined: bool,
    /// BIC's chi-square drop from refining the intrinsics, and its penalty (mode "auto").
    pub(crate) intrinsics_test: Option<(f64, f64)>,
    pub(crate) iterations: usize,
    pub(crate) converged: bool,
    pub(crate) views: Vec<ViewRow>,
}

impl PixelReport {
    pub(crate) fn of(fit: &PixelFit) -> Self {
        let k = fit.camera.matrix();
        let n = fit.covariance.nrows();
        PixelReport {
            pixel_sigma_px: fit.pixel_sigma,
            robot_noise_deg_mm: (fit.robot_sigma.0.to_degrees(), fit.robot_sigma.1 * 1e3),
            pixel_noise_estimated: fit.estimated.0,
            robot_noise_estimated: fit.estimated.1,
            chi2_per_dof: fit.chi2_per_dof,
            camera_model: fit.camera.model.as_str().to_owned(),
            camera_matrix: (0..9).map(|i| k[(i / 3, i % 3)]).collect(),
            distortion: fit.camera.dist.clone(),
            intrinsics_sigma: (12..n).map(|i| fit.covariance[(i, i)].max(0.0).sqrt()).collect(),
            intrinsics_refined: fit.intrinsics_refined,
            intrinsics_test: fit.intrinsics_test,
            iterations: fit.iterations,
            converged: fit.converged,
            views: fit
                .views
                .iter()
                .map(|v| ViewRow {
                    rms_start_px: v.rms_start,
                    rms_final_px: v.rms_final,
                    rms_fitted_px: v.rms_fitted,
                    correction_deg: v.correction.0.to_degrees(),
                    correction_mm: v.correction.1 * 1e3,
                    statistic: v.statistic,
                    used: v.used,
                    points: v.points,
                })
                .collect(),
        }
    }

    pub(crate) fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("pixel_sigma_px", self.pixel_sigma_px)?;
        d.set_item("robot_noise_deg_mm", self.robot_noise_deg_mm)?;
        d.set_item("pixel_noise_estimated", self.pixel_noise_estimated)?;
        d.set_item("robot_noise_estimated", self.robot_noise_estimated)?;
        d.set_item("chi2_per_dof", self.chi2_per_dof)?;
        d.set_item("camera_model", &self.camera_model)?;
        let rows: Vec<&[f64]> = self.camera_matrix.chunks(3).collect();
        d.set_item("camera_matrix", PyList::new(py, rows)?)?;
        d.set_item("distortion", PyList::new(py, &self.distortion)?)?;
        d.set_item("intrinsics_sigma", PyList::new(py, &self.intrinsics_sigma)?)?;
        d.set_item("intrinsics_refined", self.intrinsics_refined)?;
        d.set_item("intrinsics_test", self.intrinsics_test)?;
        d.set_item("iterations", self.iterations)?;
        d.set_item("converged", self.converged)?;
        let views = self
            .views
            .iter()
            .map(|v| {
                let e = PyDict::new(py);
                e.set_item("rms_start_px", v.rms_start_px)?;
                e.set_item("rms_final_px", v.rms_final_px)?;
                e.set_item("rms_fitted_px", v.rms_fitted_px)?;
                e.set_item("correction_deg", v.correction_deg)?;
                e.set_item("correction_mm", v.correction_mm)?;
                e.set_item("statistic", v.statistic)?;
                e.set_item("used", v.used)?;
                e.set_item("points", v.points)?;
                Ok(e)
            })
            .collect::<PyResult<Vec<_>>>()?;
        d.set_item("views", PyList::new(py, views)?)?;
        Ok(d)
    }

    /// Reads what [`PixelReport::to_dict`] wrote; `None` names the first bad key.
    pub(crate) fn from_dict(d: &Bound<'_, PyDict>) -> Result<Self, String> {
        fn get<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str) -> Result<T, String> {
            d.get_item(key)
                .ok()
                .flatten()
                .ok_or_else(|| format!("{key} is missing"))?
                .extract::<T>()
                .map_err(|_| format!("{key} has the wrong type"))
        }
        // Pairs come back from JSON as lists.
        let pair = |key: &str| -> Result<Option<(f64, f64)>, String> {
            let v: Option<Vec<f64>> = get(d, key)?;
            match v.as_deref() {
                None => Ok(None),
                Some([a, b]) => Ok(Some((*a, *b))),
                Some(_) => Err(format!("{key} is not a pair of numbers")),
            }
        };
        let matrix: Vec<Vec<f64>> = get(d, "camera_matrix")?;
        if matrix.len() != 3 || matrix.iter().any(|r| r.len() != 3) {
            return Err("camera_matrix is not 3 x 3".into());
        }
        let list = d.get_item("views").ok().flatten().ok_or("views is missing")?;
        let mut views = Vec::new();
        for v in list.try_iter().map_err(|_| "views is not a list")? {
            let v = v.map_err(|_| "views is not a list")?;
            let v = v.cast::<PyDict>().map_err(|_| "views has an entry that is not a dict")?;
            views.push(ViewRow {
                rms_start_px: get(v, "rms_start_px")?,
                rms_final_px: get(v, "rms_final_px")?,
                rms_fitted_px: get(v, "rms_fitted_px")?,
                correction_deg: get(v, "correction_deg")?,
                correction_mm: get(v, "correction_mm")?,
                statistic: get(v, "statistic")?,
                used: get(v, "used")?,
                points: get(v, "points")?,
            });
        }
        Ok(PixelReport {
            pixel_sigma_px: get(d, "pixel_sigma_px")?,
            robot_noise_deg_mm: pair("robot_noise_deg_mm")?.ok_or("robot_noise_deg_mm is null")?,
            pixel_noise_estimated: get(d, "pixel_noise_estimated")?,
            robot_noise_estimated: get(d, "robot_noise_estimated")?,
            chi2_per_dof: get(d, "chi2_per_dof")?,
            camera_model: get(d, "camera_model")?,
            camera_matrix: matrix.concat(),
            distortion: get(d, "distortion")?,
            intrinsics_sigma: get(d, "intrinsics_sigma")?,
            intrinsics_refined: get(d, "intrinsics_refined")?,
            intrinsics_test: pair("intrinsics_test")?,
            iterations: get(d, "iterations")?,
            converged: get(d, "converged")?,
            views,
        })
    }
}
