//! The one error type of the library. Every message names what is wrong and what to do.

use std::fmt;

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Where in the caller's input a problem was found, e.g. `robot_poses[7]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The argument's name as the caller knows it (`robot_poses`, `camera_poses`, `A`, `B`, `x0`).
    pub argument: String,
    /// Index into that argument, when the problem is with one element.
    pub index: Option<usize>,
}

impl Location {
    /// A location for element `index` of `argument`.
    pub fn at(argument: &str, index: usize) -> Self {
        Self { argument: argument.to_owned(), index: Some(index) }
    }
    /// A location for the whole of `argument`.
    pub fn whole(argument: &str) -> Self {
        Self { argument: argument.to_owned(), index: None }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.index {
            Some(i) => write!(f, "{}[{}]", self.argument, i),
            None => write!(f, "{}", self.argument),
        }
    }
}

/// Everything that can go wrong, with enough structure for bindings to map it to exceptions.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A value is not acceptable (NaN, not a rotation, not homogeneous, unknown option, ...).
    #[error("{location}: {reason}; {remedy}")]
    InvalidInput {
        /// Where the value is.
        location: Location,
        /// What is wrong with it.
        reason: String,
        /// What the caller can do about it.
        remedy: String,
    },
    /// Array shapes or lengths that do not fit together.
    #[error("{location}: expected {expected}, got {got}; {remedy}")]
    ShapeMismatch {
        /// Which argument.
        location: Location,
        /// What was expected, in words.
        expected: String,
        /// What was given, in words.
        got: String,
        /// What the caller can do about it.
        remedy: String,
    },
    /// Not enough usable data to determine X.
    #[error("need at least {need} {what}, got {got}; {remedy}")]
    InsufficientData {
        /// How many are needed.
        need: usize,
        /// How many there are.
        got: usize,
        /// What is being counted.
        what: String,
        /// What to record or change.
        remedy: String,
    },
    /// The motions cannot determine X (e.g. all rotation axes parallel).
    #[error("degenerate motions: {reason}")]
    DegenerateMotion {
        /// Which part of X is undetermined and what to record next.
        reason: String,
    },
    /// A failure inside handeye that no input should cause: a solver returning a non-finite X or
    /// Y, no Y where one is due, a linear-algebra routine that did not converge. A bug, never a
    /// verdict on the data; nothing falls back on it silently.
    #[error(
        "internal error: {what}; this is a bug in handeye, not a problem with the data: please report it \
         with the input that caused it"
    )]
    Internal {
        /// What failed, in words.
        what: String,
    },
    /// An iterative method stopped at its cap without meeting its stopping rule.
    #[error(
        "did not converge in {iterations} iterations (last change {change:.3e}); raise max_iterations, \
         loosen tolerance, or use the closed form of the same method"
    )]
    NotConverged {
        /// Iterations run.
        iterations: usize,
        /// Change of the estimate in the last iteration.
        change: f64,
    },
}

impl Error {
    /// Shorthand for [`Error::Internal`].
    pub fn internal(what: impl Into<String>) -> Self {
        Error::Internal { what: what.into() }
    }

    /// Shorthand for [`Error::InvalidInput`].
    pub fn invalid(location: Location, reason: impl Into<String>, remedy: impl Into<String>) -> Self {
        Error::InvalidInput { location, reason: reason.into(), remedy: remedy.into() }
    }
}
