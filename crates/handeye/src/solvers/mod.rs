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
pub mod signs;
pub mod translation;
pub mod tsai_lenz;
pub mod zhang;

use crate::error::{Error, Location, Result};
use crate::motion::Motion;
use nalgebra::{Isometry3, UnitQuaternion};
use std::fmt;
use std::str::FromStr;

pub(crate) use signs::{signed_pairs, solve_with_signs};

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
