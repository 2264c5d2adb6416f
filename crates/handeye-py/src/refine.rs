//! The `refine=` argument of `calibrate` and `solve_axxb`: None (on for the robust default, off
//! for a named solver), a bool, or a dict of settings, checked key by key.

use crate::settings::{NoiseRule, REFINE};
use handeye::refine::{CameraErrors, RefineOptions};
use handeye::Error;
use pyo3::prelude::*;
use pyo3::types::PyBool;

/// The fields of `RefineOptions` the core's check names, and their keys in `refine=`.
const CORE_NAMES: [(&str, &str); 5] = [
    ("loss", "loss"),
    ("loss_scale", "loss_scale"),
    ("camera_noise", "camera_noise_deg_mm"),
    ("robot_noise", "robot_noise_deg_mm"),
    ("max_iterations", "max_iterations"),
];

/// The refinement settings `refine` asks for; `robust` says whether the robust default runs
/// (which refines unless told not to).
pub fn parse_refine(refine: Option<&Bound<'_, PyAny>>, robust: bool) -> Result<Option<RefineOptions>, Error> {
    let Some(value) = refine.filter(|v| !v.is_none()) else {
        return Ok(robust.then(RefineOptions::default));
    };
    if value.is_instance_of::<PyBool>() {
        return Ok(value.extract::<bool>().unwrap_or(false).then(RefineOptions::default));
    }
    let mut o = RefineOptions::default();
    for (key, value) in REFINE.entries(value, "None, a bool or a dict")? {
        match key.as_str() {
            "loss" => o.loss = REFINE.loss(&key, &value)?,
            "loss_scale" => o.loss_scale = REFINE.number(&key, &value)?,
            "camera_noise_deg_mm" => o.camera_noise = REFINE.noise(&key, &value, NoiseRule::Positive)?,
            "robot_noise_deg_mm" => o.robot_noise = REFINE.noise(&key, &value, NoiseRule::NonNegative)?,
            "max_iterations" => o.max_iterations = REFINE.iterations(&key, &value)?,
            "camera_errors" => {
                let name = REFINE.string(&key, &value, "auto")?;
                o.camera_errors = CameraErrors::from_name(&name).map_err(|_| {
                    REFINE.bad(&key, &format!("is {name:?}"), &format!("use one of {}", CameraErrors::NAMES.join(", ")))
                })?;
            }
            _ => return Err(REFINE.unknown(&key)),
        }
    }
    // The loss scale's range is the one setting left for the library to check.
    o.validate().map_err(|e| REFINE.renamed(e, &CORE_NAMES))?;
    Ok(Some(o))
}
