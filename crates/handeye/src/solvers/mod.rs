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
use nalgebra::{Isometry3, Matrix3, UnitQuaternion};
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
                "rotation and translation from one Kronecker-product linear system (Andreff, Horaud, Espiau, IJRR 20(3), 2001)"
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
                "closed-form fixed point of the same iteration: its dominant generalized eigenvector (Zhang, Zhang, Yang, IJCARS 2017)"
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
    /// Stop when the unit dual quaternion of X changes by less than this (8-vector norm, the dual
    /// part in units of the data's mean motion translation, so the rule does not depend on units).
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

/// Runs the robot-world method `method` on absolute pairs `(M_i, C_i)` with `M_i X C_i = Y`.
///
/// The solvers are given the equation as OpenCV writes it, `C_i X' = Y' inv(M_i)` with
/// `X' = inv(Y)` and `Y' = inv(X)`: the estimators are not invariant to how the equation is
/// written (their translation residuals live in the camera frame this way), and this is the form
/// the Shah and Li implementations users compare against use.
pub fn solve_robot_world(method: Method, poses: &[(Isometry3<f64>, Isometry3<f64>)]) -> Result<Solution> {
    let pairs: Vec<(Isometry3<f64>, Isometry3<f64>)> = poses.iter().map(|(m, c)| (*c, m.inverse())).collect();
    let flipped = match method {
        Method::Shah => shah::Shah.solve(&pairs)?,
        Method::Li => li::Li.solve(&pairs)?,
        _ => {
            return Err(Error::invalid(
                Location::whole("method"),
                format!("{method} is not a robot-world method"),
                "use shah or li",
            ))
        }
    };
    let y_prime = flipped.y.ok_or_else(|| Error::internal(format!("{method} returned no Y")))?;
    Ok(Solution { y: Some(flipped.x.inverse()), ..Solution::closed_form(y_prime.inverse()) })
}

/// The data's own length scale: the mean translation of the robot motions (1 if they do not
/// translate). Decisions that compare a translation with a rotation (the sign rule, stopping
/// rules, fit comparisons) measure translations in it, so that they do not depend on whether the
/// caller's data are in metres or millimetres. The estimators themselves work in the caller's
/// units, as the papers (and OpenCV) do.
pub(crate) fn length_scale(motions: &[Motion]) -> f64 {
    let mean = motions.iter().map(|m| m.a.translation.vector.norm()).sum::<f64>() / motions.len().max(1) as f64;
    if mean.is_finite() && mean > 0.0 {
        mean
    } else {
        1.0
    }
}

/// Motion pairs with consistent signs.
pub(crate) struct SignedPairs {
    /// `(a, b)` per motion.
    pub pairs: Vec<(DualQuat, DualQuat)>,
    /// Whether the scalar parts could not decide the pair's sign.
    pub ambiguous: Vec<bool>,
}

/// Below this |product of real scalar parts| (both rotations above about 151 deg) the real part
/// leaves the sign to noise.
const AMBIGUOUS_REAL: f64 = 0.25 * 0.25;
/// The dual scalar part decides instead when the translation along the axis is at least this
/// fraction of the motion's translation, for both A and B...
const DECISIVE_ALONG_AXIS: f64 = 0.1;
/// ...and the motion translates by at least this fraction of the length scale.
const DECISIVE_TRANSLATION: f64 = 1e-3;

/// Dual quaternions `(a, b)` of each motion with consistent signs; `length` is the data's length
/// scale ([`length_scale`]), used only to judge whether a translation is large enough to tell.
///
/// `q` and `-q` are the same transform, but `a x = x b` holds for one relative sign only. For a
/// consistent pair both scalar parts agree (screw congruence: `a_r.w = b_r.w` is the rotation
/// angle, `a_d.w = b_d.w` the translation along the axis), so `b` is negated when `a_r.w b_r.w < 0`
/// (both seeds' rule), never by forcing `w >= 0` on each. Near 180 deg the real scalars vanish;
/// then the dual ones decide if the motion translates along its axis enough to tell, and
/// otherwise the pair is marked ambiguous for [`solve_with_signs`].
pub(crate) fn signed_pairs(motions: &[Motion], length: f64) -> SignedPairs {
    let mut pairs = Vec::with_capacity(motions.len());
    let mut ambiguous = Vec::with_capacity(motions.len());
    for m in motions {
        let (pair, unsure) = signed_pair(m, length);
        pairs.push(pair);
        ambiguous.push(unsure);
    }
    SignedPairs { pairs, ambiguous }
}

/// One motion's dual quaternions under the sign rule of [`signed_pairs`], and whether the rule
/// could not decide.
pub(crate) fn signed_pair(m: &Motion, length: f64) -> ((DualQuat, DualQuat), bool) {
    let a = DualQuat::from_isometry(&m.a);
    let mut b = DualQuat::from_isometry(&m.b);
    let real = a.real.w * b.real.w;
    let (flip, unsure) = if real.abs() >= AMBIGUOUS_REAL {
        (real < 0.0, false)
    } else {
        let telling = |q: &DualQuat| {
            let half_t = q.dual.norm(); // |t| / 2
            half_t >= 0.5 * DECISIVE_TRANSLATION * length && q.dual.w.abs() >= DECISIVE_ALONG_AXIS * half_t
        };
        if telling(&a) && telling(&b) {
            (a.dual.w * b.dual.w < 0.0, false)
        } else {
            (real < 0.0, true)
        }
    };
    if flip {
        b = b.neg();
    }
    // Both together to a.w >= 0, so that rotation vectors taken from the pair have angles in
    // [0, pi] as OpenCV's Rodrigues gives them; the pair's equations are unchanged.
    (if a.real.w < 0.0 { (a.neg(), b.neg()) } else { (a, b) }, unsure)
}

/// Re-signs each ambiguous `b` to agree with `q_X* a q_X` for the rotation of the estimate `x`
/// (for the right rotation that dot product is +-1, so it decides even where the scalar parts
/// cannot); returns whether any changed.
fn realign_signs(signed: &mut SignedPairs, x: &Isometry3<f64>) -> bool {
    let xq = x.rotation.quaternion();
    let mut changed = false;
    for ((a, b), _) in signed.pairs.iter_mut().zip(&signed.ambiguous).filter(|(_, &amb)| amb) {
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
/// pair k agrees with the signed pairs l when `sum_l (a_k . a_l)(b_k . b_l) = a_k^T S b_k > 0`,
/// `S = sum_l a_l b_l^T`. Two passes, O(M): the decisive pairs first, then the rest against the
/// grown S. Returns whether the signs are anchored to unambiguous pairs; if every pair was
/// ambiguous, the one with the largest rotation anchors the rest and the common sign is open.
fn sign_by_axis_geometry(signed: &mut SignedPairs) -> (bool, Vec<usize>) {
    let pairs = &mut signed.pairs;
    let mut decided: Vec<bool> = signed.ambiguous.iter().map(|&amb| !amb).collect();
    let anchored = decided.iter().any(|&d| d);
    if !anchored {
        let anchor =
            (0..pairs.len()).max_by(|&i, &j| pairs[i].0.real.imag().norm().total_cmp(&pairs[j].0.real.imag().norm()));
        if let Some(k) = anchor {
            decided[k] = true;
        }
    }
    let outer = |(a, b): &(DualQuat, DualQuat)| a.real.imag() * b.real.imag().transpose();
    let mut s: Matrix3<f64> = pairs.iter().zip(&decided).filter(|(_, &d)| d).map(|(p, _)| outer(p)).sum();
    let mut undecided = Vec::new();
    for last_pass in [false, true] {
        let snapshot = s;
        let norm = snapshot.norm();
        for (k, pair) in pairs.iter_mut().enumerate() {
            if decided[k] {
                continue;
            }
            let (a, b) = (pair.0.real.imag(), pair.1.real.imag());
            let score = a.dot(&(snapshot * b));
            let decisive = score.abs() > 1e-3 * norm * a.norm() * b.norm();
            if decisive || last_pass {
                if score < 0.0 {
                    pair.1 = pair.1.neg();
                }
                decided[k] = true;
                s += outer(pair);
                if !decisive {
                    // Perpendicular to every signed axis: the geometry says nothing about it.
                    undecided.push(k);
                }
            }
        }
    }
    (anchored, undecided)
}

/// Ambiguous pairs whose sign neither the scalar parts nor the axis geometry decide are tried
/// both ways, up to this many (2^n solves).
const MAX_ENUMERATED_SIGNS: usize = 8;

/// Sum over motions of the rotation residuals (rad) and the translation residuals in units of
/// `length`, for the (metric) estimate `x`.
fn misfit(motions: &[Motion], x: &Isometry3<f64>, length: f64) -> f64 {
    let r = crate::residuals::motion_residuals(motions, x);
    r.rotation.iter().sum::<f64>() + r.translation.iter().sum::<f64>() / length
}

fn several_solutions(count: usize) -> Error {
    Error::DegenerateMotion {
        reason: format!(
            "the motions admit more than one X: {count} motion(s) rotate by about 180 deg about axes \
             perpendicular to the others', with too little translation along them to tell the \
             solutions apart; record motions with other rotation angles (e.g. 30-120 deg)"
        ),
    }
}

/// Signs every pair (`length`: the data's length scale) and solves with `solve_signed`. Pairs
/// whose scalar parts cannot decide their sign are signed by the geometry of the rotation axes
/// ([`sign_by_axis_geometry`]); when no pair anchors that, both common signs are solved and the
/// better fit kept. Finally the ambiguous pairs are re-signed by the estimate of X until the
/// signs stop changing (at most four passes).
pub(crate) fn solve_with_signs<T>(
    motions: &[Motion],
    length: f64,
    mut solve_signed: impl FnMut(&[(DualQuat, DualQuat)]) -> Result<T>,
    estimate: impl Fn(&T) -> Result<Isometry3<f64>>,
) -> Result<T> {
    let mut signed = signed_pairs(motions, length);
    if !signed.ambiguous.iter().any(|&amb| amb) {
        return solve_signed(&signed.pairs);
    }
    let (anchored, undecided) = sign_by_axis_geometry(&mut signed);
    if undecided.len() > MAX_ENUMERATED_SIGNS {
        return Err(several_solutions(undecided.len()));
    }
    // Candidate sign sets: every combination of the undecided pairs, and, when nothing anchors
    // the signs, both common signs. Each is solved and judged by its fit to the motions.
    let mut flips: Vec<Vec<usize>> = (0..1usize << undecided.len())
        .map(|mask| undecided.iter().enumerate().filter(|(bit, _)| mask >> bit & 1 == 1).map(|(_, &k)| k).collect())
        .collect();
    if !anchored {
        let all: Vec<usize> = (0..signed.pairs.len()).collect();
        let complements: Vec<Vec<usize>> =
            flips.iter().map(|f| all.iter().copied().filter(|k| !f.contains(k)).collect()).collect();
        flips.extend(complements);
    }
    // (misfit, X, the pairs as signed, the solver's result) per candidate sign set.
    type Candidate<T> = (f64, Isometry3<f64>, Vec<(DualQuat, DualQuat)>, T);
    let mut candidates: Vec<Candidate<T>> = Vec::new();
    for flip in &flips {
        let mut pairs = signed.pairs.clone();
        for &k in flip {
            pairs[k].1 = pairs[k].1.neg();
        }
        if let Ok(t) = solve_signed(&pairs) {
            let x = estimate(&t)?;
            candidates.push((misfit(motions, &x, length), x, pairs, t));
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut candidates = candidates.into_iter();
    let Some((best_fit, best_x, best_pairs, best)) = candidates.next() else {
        return solve_signed(&signed.pairs); // every candidate failed: report the solver's own error
    };
    // Another sign set that fits about as well but gives a different X: the data do not decide.
    let tolerance = 1.5 * best_fit + 1e-9 * motions.len() as f64;
    for (fit, x, _, _) in candidates {
        let differs = crate::geometry::quat::angle_between(x.rotation.quaternion(), best_x.rotation.quaternion())
            > 1e-6
            || (x.translation.vector - best_x.translation.vector).norm() > 1e-6 * length;
        if fit <= tolerance && differs {
            return Err(several_solutions(undecided.len().max(1)));
        }
    }
    signed.pairs = best_pairs;
    let mut current = best;
    for _ in 0..4 {
        if !realign_signs(&mut signed, &estimate(&current)?) {
            break;
        }
        current = solve_signed(&signed.pairs)?;
    }
    Ok(current)
}
