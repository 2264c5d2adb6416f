//! Hand-eye solvers for `A X = X B`. One file per published method; all implement [`Solver`].

pub mod daniilidis;
pub mod zhang;

use crate::error::{Error, Location, Result};
use crate::geometry::quat::dot;
use crate::geometry::DualQuat;
use crate::motion::Motion;
use nalgebra::{Isometry3, UnitQuaternion};
use std::fmt;
use std::str::FromStr;

/// The methods this crate implements.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Daniilidis 1999, dual-quaternion SVD (seed 001 sec. 3.3).
    Daniilidis,
    /// Zhang, Zhang, Yang 2017, two-step iteration (seed 000 eqs. 26-35).
    Zhang,
    /// The closed-form limit of the same iteration (dominant generalized eigenvector).
    ZhangClosedForm,
}

impl Method {
    /// Every method, in documentation order.
    pub const ALL: [Method; 3] = [Method::Daniilidis, Method::Zhang, Method::ZhangClosedForm];

    /// The name used in the Python API and the CLI.
    pub fn as_str(&self) -> &'static str {
        match self {
            Method::Daniilidis => "daniilidis",
            Method::Zhang => "zhang",
            Method::ZhangClosedForm => "zhang_closed_form",
        }
    }

    /// Whether the method iterates (and so reports an iteration count).
    pub fn is_iterative(&self) -> bool {
        matches!(self, Method::Zhang)
    }

    /// One line: what the method is, and its reference.
    pub fn description(&self) -> &'static str {
        match self {
            Method::Daniilidis => {
                "dual-quaternion SVD, rotation and translation together (Daniilidis, IJRR 18(3), 1999; seed 001 sec. 3.3)"
            }
            Method::Zhang => {
                "two-step iteration on the dual-quaternion real and dual parts (Zhang, Zhang, Yang, IJCARS 2017, eqs. 26-35)"
            }
            Method::ZhangClosedForm => {
                "closed-form fixed point of the Zhang-Zhang-Yang iteration (dominant generalized eigenvector)"
            }
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Method::ALL.iter().copied().find(|m| m.as_str() == s).ok_or_else(|| {
            let names: Vec<&str> = Method::ALL.iter().map(|m| m.as_str()).collect();
            Error::invalid(Location::whole("method"), format!("unknown method {s:?}"), format!("use one of {}", names.join(", ")))
        })
    }
}

/// Options shared by the solvers; each uses the ones that apply to it.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveOptions {
    /// Initial rotation of X for iterative methods (a warm start from a previous calibration).
    pub initial_rotation: Option<UnitQuaternion<f64>>,
    /// Iteration cap.
    pub max_iterations: usize,
    /// Stop when the unit dual quaternion of X changes by less than this (8-vector norm).
    pub tolerance: f64,
    /// Keep X after every iteration in [`Solution::trace`].
    pub keep_trace: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self { initial_rotation: None, max_iterations: 100, tolerance: 1e-10, keep_trace: true }
    }
}

/// What a solver returns.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The estimate of X.
    pub x: Isometry3<f64>,
    /// Iterations run, for iterative methods.
    pub iterations: Option<usize>,
    /// X after each iteration (iterative methods, when asked for).
    pub trace: Vec<Isometry3<f64>>,
    /// Singular values of the method's linear system, largest first, where it has one.
    pub singular_values: Vec<f64>,
}

/// A hand-eye solver for `A X = X B`.
pub trait Solver {
    /// Estimates X from at least two motions. The caller has checked observability.
    fn solve(&self, motions: &[Motion], options: &SolveOptions) -> Result<Solution>;
}

/// Runs `method` on `motions`.
pub fn solve(method: Method, motions: &[Motion], options: &SolveOptions) -> Result<Solution> {
    match method {
        Method::Daniilidis => daniilidis::Daniilidis.solve(motions, options),
        Method::Zhang => zhang::Zhang { closed_form: false }.solve(motions, options),
        Method::ZhangClosedForm => zhang::Zhang { closed_form: true }.solve(motions, options),
    }
}

/// Dual quaternions `(a, b)` of each motion with consistent signs.
///
/// `q` and `-q` are the same rotation, but `a x = x b` holds for one relative sign only. For a
/// consistent pair the scalar parts are equal (screw congruence), so `b` is negated when the
/// scalar parts differ in sign (both seeds' rule). Near 180 deg both scalars are near zero and
/// noise decides; [`realign_signs`] then fixes the signs with an estimate of X.
pub(crate) fn signed_pairs(motions: &[Motion]) -> Vec<(DualQuat, DualQuat)> {
    motions
        .iter()
        .map(|m| {
            let a = DualQuat::from_isometry(&m.a);
            let b = DualQuat::from_isometry(&m.b);
            if a.real.w * b.real.w < 0.0 {
                (a, b.neg())
            } else {
                (a, b)
            }
        })
        .collect()
}

/// Below this |scalar part| (rotations above about 151 deg) the scalar sign rule is left to noise.
const AMBIGUOUS_SCALAR: f64 = 0.25;

/// Re-signs each `b` whose scalar part is ambiguous to agree with `x* a x` for the estimate `x`;
/// returns whether any changed. Pairs with clear scalar parts keep the scalar rule's sign.
pub(crate) fn realign_signs(pairs: &mut [(DualQuat, DualQuat)], x: &Isometry3<f64>) -> bool {
    let xq = x.rotation.quaternion();
    let mut changed = false;
    for (a, b) in pairs.iter_mut() {
        if a.real.w.abs().min(b.real.w.abs()) >= AMBIGUOUS_SCALAR {
            continue;
        }
        let predicted = xq.conjugate() * a.real * xq;
        if dot(&predicted, &b.real) < 0.0 {
            *b = b.neg();
            changed = true;
        }
    }
    changed
}
