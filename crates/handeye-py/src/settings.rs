//! One reader for the dicts of settings (`robust=`, `refine=`, `pixels=`), parameterised by the
//! option's name, so that every error names the dict and the key the caller wrote.

use handeye::refine::Loss;
use handeye::{Error, Location};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyString};

/// The rule a `(deg, mm)` noise pair obeys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoiseRule {
    /// Both positive (a camera's noise sets the weights).
    Positive,
    /// Both zero or more (a robot's noise may be left out).
    NonNegative,
    /// Both positive, or both zero for exact robot poses (the pixel refinement).
    PositiveOrExact,
}

/// A dict of settings: its argument's name and its keys (with their descriptions).
pub struct Settings {
    /// The argument, e.g. `"refine"`; errors name `refine["key"]`.
    pub name: &'static str,
    /// The Python constant that lists the keys, e.g. `"handeye.REFINE_KEYS"`.
    keys_name: &'static str,
    keys: fn() -> Vec<(&'static str, String)>,
}

pub const ROBUST: Settings =
    Settings { name: "robust", keys_name: "handeye.ROBUST_KEYS", keys: crate::keys::robust_keys };
pub const REFINE: Settings =
    Settings { name: "refine", keys_name: "handeye.REFINE_KEYS", keys: crate::keys::refine_keys };
pub const PIXELS: Settings =
    Settings { name: "pixels", keys_name: "handeye.PIXEL_KEYS", keys: crate::keys::pixel_keys };

impl Settings {
    /// The location of one key: `name["key"]`.
    pub fn location(&self, key: &str) -> Location {
        Location::whole(&format!("{}[{key:?}]", self.name))
    }

    /// The value of `key` is wrong.
    pub fn bad(&self, key: &str, what: &str, remedy: &str) -> Error {
        Error::invalid(self.location(key), what, remedy)
    }

    /// The (key, value) entries of `value`, which must be a dict with string keys; `accepted`
    /// says what the argument may be, e.g. "a dict" or "None, a bool or a dict".
    pub fn entries<'py>(
        &self,
        value: &Bound<'py, PyAny>,
        accepted: &str,
    ) -> Result<Vec<(String, Bound<'py, PyAny>)>, Error> {
        let d = value.cast::<PyDict>().map_err(|_| {
            Error::invalid(
                Location::whole(self.name),
                format!("is {value}, not {accepted}"),
                format!("pass {accepted} of settings (the keys are in {})", self.keys_name),
            )
        })?;
        d.iter()
            .map(|(key, value)| {
                let key: String = key.extract().map_err(|_| {
                    Error::invalid(
                        Location::whole(self.name),
                        format!("has a key that is not a string ({key})"),
                        format!("use the keys of {}", self.keys_name),
                    )
                })?;
                Ok((key, value))
            })
            .collect()
    }

    /// `key` is not one of the settings.
    pub fn unknown(&self, key: &str) -> Error {
        let keys = (self.keys)();
        Error::invalid(
            Location::whole(self.name),
            format!("has an unknown key {key:?}"),
            format!("use one of: {}", crate::keys::names(&keys).join(", ")),
        )
    }

    /// A number (not a bool).
    pub fn number(&self, key: &str, value: &Bound<'_, PyAny>) -> Result<f64, Error> {
        if value.is_instance_of::<PyBool>() {
            return Err(self.bad(key, "is a bool, not a number", "give a number"));
        }
        value.extract::<f64>().map_err(|_| self.bad(key, &format!("is {value}, not a number"), "give a number"))
    }

    /// A non-negative integer (not a bool).
    pub fn count(&self, key: &str, value: &Bound<'_, PyAny>) -> Result<usize, Error> {
        if value.is_instance_of::<PyBool>() {
            return Err(self.bad(key, "is a bool, not an integer", "give a non-negative integer"));
        }
        value
            .extract::<usize>()
            .map_err(|_| self.bad(key, &format!("is {value}, not a non-negative integer"), "give one"))
    }

    /// A positive iteration count.
    pub fn iterations(&self, key: &str, value: &Bound<'_, PyAny>) -> Result<usize, Error> {
        if value.is_instance_of::<PyBool>() {
            return Err(self.bad(key, "is a bool", "give a positive integer"));
        }
        value
            .extract::<usize>()
            .ok()
            .filter(|&n| n >= 1)
            .ok_or_else(|| self.bad(key, &format!("is {value}"), "give a positive integer, e.g. 50"))
    }

    /// A string (`example` shows one accepted).
    pub fn string(&self, key: &str, value: &Bound<'_, PyAny>, example: &str) -> Result<String, Error> {
        value.extract().map_err(|_| self.bad(key, "is not a string", &format!("give {example:?}")))
    }

    /// A robust loss by name.
    pub fn loss(&self, key: &str, value: &Bound<'_, PyAny>) -> Result<Loss, Error> {
        let s = self.string(key, value, "huber")?;
        Loss::from_name(&s)
            .map_err(|_| self.bad(key, &format!("is {s:?}"), &format!("use one of {}", Loss::NAMES.join(", "))))
    }

    /// `(deg, mm)` as `(rad, m)`, or None.
    pub fn noise(&self, key: &str, value: &Bound<'_, PyAny>, rule: NoiseRule) -> Result<Option<(f64, f64)>, Error> {
        if value.is_none() {
            return Ok(None);
        }
        // Any two-element sequence: a tuple, a list (as JSON and the command line give), an array.
        let not_pair = || {
            self.bad(key, &format!("is {value}, not a pair"), "give (rotation in degrees, translation in mm), or None")
        };
        if value.is_instance_of::<PyString>() {
            return Err(not_pair());
        }
        let items: Vec<Bound<'_, PyAny>> =
            value.try_iter().map_err(|_| not_pair())?.collect::<PyResult<_>>().map_err(|_| not_pair())?;
        let [rot, trans] = items.as_slice() else { return Err(not_pair()) };
        let (deg, mm) = (self.number(key, rot)?, self.number(key, trans)?);
        let finite = deg.is_finite() && mm.is_finite();
        let (ok, kind) = match rule {
            NoiseRule::Positive => (deg > 0.0 && mm > 0.0, "two finite positive numbers"),
            NoiseRule::NonNegative => (deg >= 0.0 && mm >= 0.0, "two finite non-negative numbers"),
            NoiseRule::PositiveOrExact => (
                (deg > 0.0 && mm > 0.0) || (deg == 0.0 && mm == 0.0),
                "two finite positive numbers, or (0, 0) for exact poses",
            ),
        };
        if !(finite && ok) {
            return Err(self.bad(key, &format!("is ({deg}, {mm})"), &format!("give {kind}, degrees and mm")));
        }
        Ok(Some((deg.to_radians(), mm * 1e-3)))
    }

    /// A core error that names its option fields (one, or several joined by ", ") renamed to
    /// the keys as the caller wrote them (`names`: field, then the key here); other errors as
    /// they are.
    pub fn renamed(&self, error: Error, names: &[(&str, &str)]) -> Error {
        let key_of = |field: &str| names.iter().find(|(f, _)| *f == field).map(|(_, key)| self.location(key).argument);
        crate::errors::renamed(error, key_of)
    }
}
