//! Hand-eye solvers for `A X = X B`. One file per published method; all implement [`Solver`].

pub mod daniilidis;
pub mod zhang;

use crate::error::{Error, Location, Result};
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
            Error::invalid(
                Location::whole("method"),
                format!("unknown method {s:?}"),
                format!("use one of {}", names.join(", ")),
            )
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

/// Dual quaternions `(a, b)` of each motion with consistent signs, and whether each sign is
/// ambiguous.
///
/// `q` and `-q` are the same transform, but `a x = x b` holds for one relative sign only. For a
/// consistent pair both scalar parts agree (screw congruence: `a_r.w = b_r.w` is the rotation
/// angle, `a_d.w = b_d.w` the translation along the axis), so `b` is negated when
/// `a_r.w b_r.w + a_d.w b_d.w < 0` (both seeds use the real part alone; the dual part keeps the
/// rule sound near 180 deg, where the real scalars vanish). Never by forcing `w >= 0` on each.
/// When both products are too small to trust, the pair is marked ambiguous for [`sign_motions`].
pub(crate) fn signed_pairs(motions: &[Motion]) -> Vec<(DualQuat, DualQuat)> {
    motions
        .iter()
        .map(|m| {
            let a = DualQuat::from_isometry(&m.a);
            let b = DualQuat::from_isometry(&m.b);
            if a.real.w * b.real.w + a.dual.w * b.dual.w < 0.0 {
                (a, b.neg())
            } else {
                (a, b)
            }
        })
        .collect()
}

/// Below these products of scalar parts the sign of a pair is left to noise: real parts of
/// `|w| < 0.25` (rotations above about 151 deg) and dual parts of `|w| < 1 mm` (half the translation
/// along the axis, in metres).
const AMBIGUOUS_REAL: f64 = 0.25 * 0.25;
const AMBIGUOUS_DUAL: f64 = 1e-3 * 1e-3;

/// Whether the scalar-part rule cannot be trusted for this (signed) pair.
pub(crate) fn is_ambiguous(a: &DualQuat, b: &DualQuat) -> bool {
    (a.real.w * b.real.w).abs() < AMBIGUOUS_REAL && (a.dual.w * b.dual.w).abs() < AMBIGUOUS_DUAL
}

/// Re-signs each ambiguous `b` to agree with `x* a x` for the estimate `x` (8-vector dot
/// product of the dual quaternions); returns whether any changed.
pub(crate) fn realign_signs(pairs: &mut [(DualQuat, DualQuat)], x: &Isometry3<f64>) -> bool {
    let xq = DualQuat::from_isometry(x);
    let mut changed = false;
    for (a, b) in pairs.iter_mut() {
        if !is_ambiguous(a, b) {
            continue;
        }
        let predicted = xq.conjugate().mul(a).mul(&xq);
        if predicted.to_vec8_wxyz().dot(&b.to_vec8_wxyz()) < 0.0 {
            *b = b.neg();
            changed = true;
        }
    }
    changed
}

/// Signs the ambiguous pairs by the geometry of the rotation axes: for consistently signed pairs
/// `vec(b_k) . vec(b_l) = vec(a_k) . vec(a_l)` (B's vector parts are A's rotated by `R_X^T`), so
/// the sign of an ambiguous pair follows from its inner products with pairs already signed.
/// Pairs are signed greedily, the most decisive first. Returns whether the signs are anchored to
/// unambiguous pairs; if every pair was ambiguous, one of them anchors the rest and the common
/// sign is still open.
fn sign_by_axis_geometry(pairs: &mut [(DualQuat, DualQuat)], ambiguous: &[bool]) -> bool {
    let mut decided: Vec<bool> = ambiguous.iter().map(|&amb| !amb).collect();
    let anchored = decided.iter().any(|&d| d);
    if !anchored {
        let anchor =
            (0..pairs.len()).max_by(|&i, &j| pairs[i].0.real.imag().norm().total_cmp(&pairs[j].0.real.imag().norm()));
        if let Some(k) = anchor {
            decided[k] = true;
        }
    }
    loop {
        let mut best: Option<(usize, f64)> = None;
        for k in (0..pairs.len()).filter(|&k| !decided[k]) {
            let (ak, bk) = (pairs[k].0.real.imag(), pairs[k].1.real.imag());
            let score: f64 = (0..pairs.len())
                .filter(|&l| decided[l])
                .map(|l| ak.dot(&pairs[l].0.real.imag()) * bk.dot(&pairs[l].1.real.imag()))
                .sum();
            if best.is_none_or(|(_, s)| score.abs() > s.abs()) {
                best = Some((k, score));
            }
        }
        let Some((k, score)) = best else { break };
        if score < 0.0 {
            pairs[k].1 = pairs[k].1.neg();
        }
        decided[k] = true;
    }
    anchored
}

/// Sum over motions of the rotation residual (rad) and translation residual (m) of `x`.
fn misfit(motions: &[Motion], x: &Isometry3<f64>) -> f64 {
    let r = crate::residuals::motion_residuals(motions, x);
    r.rotation.iter().sum::<f64>() + r.translation.iter().sum::<f64>()
}

/// Signs every pair and solves with `solve_signed`. Pairs whose scalar parts cannot decide
/// their sign are signed by the geometry of the rotation axes ([`sign_by_axis_geometry`]); when
/// no pair anchors that, both common signs are solved and the better fit kept. Finally the
/// ambiguous pairs are re-signed by the estimate of X until the signs stop changing.
pub(crate) fn solve_with_signs<T>(
    motions: &[Motion],
    mut solve_signed: impl FnMut(&[(DualQuat, DualQuat)]) -> Result<T>,
    estimate: impl Fn(&T) -> Result<Isometry3<f64>>,
) -> Result<T> {
    let mut pairs = signed_pairs(motions);
    let ambiguous: Vec<bool> = pairs.iter().map(|(a, b)| is_ambiguous(a, b)).collect();
    if !ambiguous.iter().any(|&amb| amb) {
        return solve_signed(&pairs);
    }
    let anchored = sign_by_axis_geometry(&mut pairs, &ambiguous);
    let mut current = solve_signed(&pairs);
    if !anchored {
        let flipped: Vec<(DualQuat, DualQuat)> = pairs.iter().map(|(a, b)| (*a, b.neg())).collect();
        if let Ok(alternative) = solve_signed(&flipped) {
            let better = match &current {
                Ok(c) => misfit(motions, &estimate(&alternative)?) < misfit(motions, &estimate(c)?),
                Err(_) => true,
            };
            if better {
                current = Ok(alternative);
                pairs = flipped;
            }
        }
    }
    let mut current = current?;
    for _ in 0..4 {
        if !realign_signs(&mut pairs, &estimate(&current)?) {
            break;
        }
        current = solve_signed(&pairs)?;
    }
    Ok(current)
}
