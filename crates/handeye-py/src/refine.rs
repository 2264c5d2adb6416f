//! The `refine=` argument of `calibrate` and `solve_axxb`: None (on for the robust default, off
//! for a named solver), a bool, or a dict of settings, checked key by key.

use handeye::refine::{Loss, RefineOptions};
use handeye::{Error, Location};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

fn bad(key: &str, what: &str, remedy: &str) -> Error {
    Error::invalid(Location::whole(&format!("refine[{key:?}]")), what, remedy)
}

pub(crate) fn number(key: &str, value: &Bound<'_, PyAny>) -> Result<f64, Error> {
    if value.is_instance_of::<PyBool>() {
        return Err(bad(key, "is a bool, not a number", "give a number"));
    }
    value.extract::<f64>().map_err(|_| bad(key, &format!("is {value}, not a number"), "give a number"))
}

/// `(deg, mm)` as `(rad, m)`, or None.
/// Camera noise must be positive (it sets the weights); robot noise may be zero.
pub(crate) fn noise(key: &str, value: &Bound<'_, PyAny>, positive: bool) -> Result<Option<(f64, f64)>, Error> {
    if value.is_none() {
        return Ok(None);
    }
    // Any two-element sequence: a tuple, a list (as JSON and the command line give), an array.
    let not_pair =
        || bad(key, &format!("is {value}, not a pair"), "give (rotation in degrees, translation in mm), or None");
    if value.is_instance_of::<pyo3::types::PyString>() {
        return Err(not_pair());
    }
    let items: Vec<Bound<'_, PyAny>> =
        value.try_iter().map_err(|_| not_pair())?.collect::<PyResult<_>>().map_err(|_| not_pair())?;
    let [rot, trans] = items.as_slice() else { return Err(not_pair()) };
    let (deg, mm) = (number(key, rot)?, number(key, trans)?);
    let ok = |v: f64| v.is_finite() && if positive { v > 0.0 } else { v >= 0.0 };
    if !(ok(deg) && ok(mm)) {
        let kind = if positive { "positive" } else { "non-negative" };
        return Err(bad(key, &format!("is ({deg}, {mm})"), &format!("give two finite {kind} numbers, degrees and mm")));
    }
    Ok(Some((deg.to_radians(), mm * 1e-3)))
}

/// The refinement settings `refine` asks for; `robust` says whether the robust default runs
/// (which refines unless told not to).
pub fn parse_refine(refine: Option<&Bound<'_, PyAny>>, robust: bool) -> Result<Option<RefineOptions>, Error> {
    let Some(value) = refine.filter(|v| !v.is_none()) else {
        return Ok(robust.then(RefineOptions::default));
    };
    if value.is_instance_of::<PyBool>() {
        return Ok(value.extract::<bool>().unwrap_or(false).then(RefineOptions::default));
    }
    let d = value.cast::<PyDict>().map_err(|_| {
        Error::invalid(
            Location::whole("refine"),
            format!("is {value}, not None, a bool or a dict"),
            "pass refine=True, refine=False or a dict of settings (handeye.REFINE_KEYS)",
        )
    })?;
    let mut o = RefineOptions::default();
    for (key, value) in d.iter() {
        let key: String = key.extract().map_err(|_| {
            Error::invalid(Location::whole("refine"), "has a key that is not a string", "use handeye.REFINE_KEYS")
        })?;
        match key.as_str() {
            "loss" => {
                let s: String = value.extract().map_err(|_| bad(&key, "is not a string", "give 'huber'"))?;
                o.loss = Loss::from_name(&s)
                    .map_err(|_| bad(&key, &format!("is {s:?}"), &format!("use one of {}", Loss::NAMES.join(", "))))?;
            }
            "loss_scale" => o.loss_scale = number(&key, &value)?,
            "camera_noise_deg_mm" => o.camera_noise = noise(&key, &value, true)?,
            "robot_noise_deg_mm" => o.robot_noise = noise(&key, &value, false)?,
            "max_iterations" => {
                if value.is_instance_of::<PyBool>() {
                    return Err(bad(&key, "is a bool", "give a positive integer"));
                }
                o.max_iterations = value
                    .extract::<usize>()
                    .ok()
                    .filter(|&n| n >= 1)
                    .ok_or_else(|| bad(&key, &format!("is {value}"), "give a positive integer, e.g. 50"))?;
            }
            _ => {
                let known: Vec<&str> = crate::keys::names(&crate::keys::refine_keys());
                return Err(Error::invalid(
                    Location::whole("refine"),
                    format!("has an unknown key {key:?}"),
                    format!("use one of: {}", known.join(", ")),
                ));
            }
        }
    }
    // The loss scale is the one setting left for the library to check; name it as given here.
    o.validate().map_err(|e| match e {
        Error::InvalidInput { location, reason, remedy } => Error::InvalidInput {
            location: Location::whole(&format!("refine[{:?}]", location.argument)),
            reason,
            remedy,
        },
        other => other,
    })?;
    Ok(Some(o))
}
