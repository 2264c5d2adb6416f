//! Hand-eye solvers. One file per published method, each citing its paper and equations.
//! Methods for `A X = X B` implement [`Solver`] on relative motions; robot-world methods for
//! `A_i X = Y B_i` implement [`RobotWorldSolver`] on absolute pose pairs.

pub mod andreff;
pub mod chou_kamel;
pub mod daniilidis;
pub mod horaud_dornaika;
pub mod li;
pub mod park_martin;
pub mod shah;
pub mod translation;
pub mod tsai_lenz;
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
    /// Tsai and Lenz 1989: rotation from modified Rodrigues vectors, then translation.
    TsaiLenz,
    /// Park and Martin 1994: rotation on SO(3) from rotation logarithms, then translation.
    ParkMartin,
    /// Horaud and Dornaika 1995: rotation as a quaternion eigenvector, then translation.
    HoraudDornaika,
    /// Andreff, Horaud and Espiau 2001: one linear (Kronecker) system.
    Andreff,
    /// The same linear system with the camera translation scale unknown.
    AndreffScale,
    /// Chou and Kamel 1991: quaternion least squares for the rotation, then translation.
    ChouKamel,
    /// Daniilidis 1999, dual-quaternion SVD (seed 001 sec. 3.3).
    Daniilidis,
    /// Zhang, Zhang, Yang 2017, two-step iteration (seed 000 eqs. 26-35).
    Zhang,
    /// The closed-form limit of the same iteration (dominant generalized eigenvector).
    ZhangClosedForm,
    /// Shah 2013: robot-world/hand-eye `A X = Y B` by the Kronecker product.
    Shah,
    /// Li, Wang, Wu 2010: robot-world/hand-eye `A X = Y B`, one linear system.
    Li,
}

impl Method {
    /// Every method, in documentation order.
    pub const ALL: [Method; 11] = [
        Method::TsaiLenz,
        Method::ParkMartin,
        Method::HoraudDornaika,
        Method::Andreff,
        Method::AndreffScale,
        Method::ChouKamel,
        Method::Daniilidis,
        Method::Zhang,
        Method::ZhangClosedForm,
        Method::Shah,
        Method::Li,
    ];

    /// The name used in the Python API and the CLI.
    pub fn as_str(&self) -> &'static str {
        match self {
            Method::TsaiLenz => "tsai_lenz",
            Method::ParkMartin => "park_martin",
            Method::HoraudDornaika => "horaud_dornaika",
            Method::Andreff => "andreff",
            Method::AndreffScale => "andreff_scale",
            Method::ChouKamel => "chou_kamel",
            Method::Daniilidis => "daniilidis",
            Method::Zhang => "zhang",
            Method::ZhangClosedForm => "zhang_closed_form",
            Method::Shah => "shah",
            Method::Li => "li",
        }
    }

    /// Whether the method iterates (and so reports an iteration count).
    pub fn is_iterative(&self) -> bool {
        matches!(self, Method::Zhang)
    }

    /// Whether the method solves robot-world/hand-eye `A_i X = Y B_i` from absolute poses
    /// (and so also returns Y).
    pub fn is_robot_world(&self) -> bool {
        matches!(self, Method::Shah | Method::Li)
    }

    /// One line: what the method is, and its reference.
    pub fn description(&self) -> &'static str {
        match self {
            Method::TsaiLenz => {
                "rotation from modified Rodrigues vectors, then translation by least squares (Tsai, Lenz, IEEE TRA 5(3), 1989)"
            }
            Method::ParkMartin => {
                "rotation on SO(3) from rotation logarithms, then translation (Park, Martin, IEEE TRA 10(5), 1994)"
            }
            Method::HoraudDornaika => {
                "rotation as the quaternion eigenvector, then translation (Horaud, Dornaika, IJRR 14(3), 1995)"
            }
            Method::Andreff => {
                "one linear system by the Kronecker product, translation refit with the rotation (Andreff, Horaud, Espiau, 3DIM 1999 / IJRR 20(3), 2001)"
            }
            Method::AndreffScale => {
                "the Kronecker system with the camera translation scale unknown; also returns the scale (Andreff, Horaud, Espiau 2001)"
            }
            Method::ChouKamel => {
                "quaternion least squares (SVD) for the rotation, then translation (Chou, Kamel, IJRR 10(3), 1991)"
            }
            Method::Daniilidis => {
                "dual-quaternion SVD, rotation and translation together (Daniilidis, IJRR 18(3), 1999; seed 001 sec. 3.3)"
            }
            Method::Zhang => {
                "two-step iteration on the dual-quaternion real and dual parts (Zhang, Zhang, Yang, IJCARS 2017, eqs. 26-35)"
            }
            Method::ZhangClosedForm => {
                "closed-form fixed point of the Zhang-Zhang-Yang iteration (dominant generalized eigenvector)"
            }
            Method::Shah => {
                "robot-world/hand-eye A X = Y B by the Kronecker product; returns X and Y (Shah, J. Mech. Robot. 5(3), 2013)"
            }
            Method::Li => {
                "robot-world/hand-eye A X = Y B as one linear system; returns X and Y (Li, Wang, Wu, Int. J. Phys. Sci. 5(10), 2010)"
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
    /// Y of `A_i X = Y B_i` (robot-world methods).
    pub y: Option<Isometry3<f64>>,
    /// Scale of the camera translations (`andreff_scale`): metric = scale x given.
    pub scale: Option<f64>,
}

impl Solution {
    /// A solution holding X only.
    pub fn closed_form(x: Isometry3<f64>) -> Self {
        Self { x, iterations: None, trace: Vec::new(), y: None, scale: None }
    }
}

/// A hand-eye solver for `A X = X B`.
pub trait Solver {
    /// Estimates X from at least two motions. The caller has checked observability.
    fn solve(&self, motions: &[Motion], options: &SolveOptions) -> Result<Solution>;
}

/// A robot-world/hand-eye solver for `A_i X = Y B_i` from absolute pose pairs `(A_i, B_i)`.
pub trait RobotWorldSolver {
    /// Estimates X and Y (in [`Solution::y`]). The caller has checked observability.
    fn solve(&self, pairs: &[(Isometry3<f64>, Isometry3<f64>)]) -> Result<Solution>;
}

/// Runs the `A X = X B` method `method` on `motions`.
pub fn solve(method: Method, motions: &[Motion], options: &SolveOptions) -> Result<Solution> {
    match method {
        Method::TsaiLenz => tsai_lenz::TsaiLenz.solve(motions, options),
        Method::ParkMartin => park_martin::ParkMartin.solve(motions, options),
        Method::HoraudDornaika => horaud_dornaika::HoraudDornaika.solve(motions, options),
        Method::Andreff => andreff::Andreff { free_scale: false }.solve(motions, options),
        Method::AndreffScale => andreff::Andreff { free_scale: true }.solve(motions, options),
        Method::ChouKamel => chou_kamel::ChouKamel.solve(motions, options),
        Method::Daniilidis => daniilidis::Daniilidis.solve(motions, options),
        Method::Zhang => zhang::Zhang { closed_form: false }.solve(motions, options),
        Method::ZhangClosedForm => zhang::Zhang { closed_form: true }.solve(motions, options),
        Method::Shah | Method::Li => Err(Error::invalid(
            Location::whole("method"),
            format!("{method} solves A X = Y B and needs absolute poses, not relative motions"),
            "call calibrate with robot and camera poses",
        )),
    }
}

/// Runs the robot-world method `method` on absolute pose pairs `(A_i, B_i)`, `A_i X = Y B_i`.
pub fn solve_robot_world(method: Method, pairs: &[(Isometry3<f64>, Isometry3<f64>)]) -> Result<Solution> {
    match method {
        Method::Shah => shah::Shah.solve(pairs),
        Method::Li => li::Li.solve(pairs),
        _ => Err(Error::invalid(
            Location::whole("method"),
            format!("{method} is not a robot-world method"),
            "use shah or li",
        )),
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
            let b = if a.real.w * b.real.w + a.dual.w * b.dual.w < 0.0 { b.neg() } else { b };
            // Both together to a.w >= 0, so that rotation vectors taken from the pair have angles
            // in [0, pi] as OpenCV's Rodrigues gives them; the pair's equations are unchanged.
            if a.real.w < 0.0 {
                (a.neg(), b.neg())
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

/// Re-signs each ambiguous `b` to agree with `q_X* a q_X` for the rotation of the estimate `x`
/// (for the right rotation that dot product is +-1, so it decides even where the scalar parts
/// cannot); returns whether any changed.
pub(crate) fn realign_signs(pairs: &mut [(DualQuat, DualQuat)], x: &Isometry3<f64>) -> bool {
    let xq = x.rotation.quaternion();
    let mut changed = false;
    for (a, b) in pairs.iter_mut() {
        if !is_ambiguous(a, b) {
            continue;
        }
        let predicted = xq.conjugate() * a.real * xq;
        if predicted.coords.dot(&b.real.coords) < 0.0 {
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
