//! From absolute pose pairs to relative motions `(A, B)` with `A X = X B`.
//!
//! Conventions (`docs/conventions.md`): `T_a_b` maps points from frame b to frame a.
//! - Eye-in-hand, `X = flange_T_camera`: `A_ij = inv(base_T_flange[i]) base_T_flange[j]`,
//!   `B_ij = camera_T_target[i] inv(camera_T_target[j])`.
//! - Eye-to-hand, `X = base_T_camera`: the same with `base_T_flange` replaced by its inverse,
//!   `A_ij = base_T_flange[i] inv(base_T_flange[j])`.

use crate::error::{Error, Location, Result};
use crate::geometry::rotation::{checked_rotation, RotationDefect};
use crate::geometry::se3::isometry;
use crate::geometry::DualQuat;
use nalgebra::{Isometry3, Matrix3, Matrix4, Vector3};
use std::fmt;
use std::str::FromStr;

/// Where the camera is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setup {
    /// Camera on the robot flange; `X = flange_T_camera`.
    EyeInHand,
    /// Camera fixed in the world, target on the flange; `X = base_T_camera`.
    EyeToHand,
}

impl Setup {
    /// The name used in files and the Python API.
    pub fn as_str(&self) -> &'static str {
        match self {
            Setup::EyeInHand => "eye_in_hand",
            Setup::EyeToHand => "eye_to_hand",
        }
    }
}

impl fmt::Display for Setup {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Setup {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "eye_in_hand" => Ok(Setup::EyeInHand),
            "eye_to_hand" => Ok(Setup::EyeToHand),
            _ => Err(Error::invalid(
                Location::whole("setup"),
                format!("unknown setup {s:?}"),
                "use \"eye_in_hand\" (camera on the flange) or \"eye_to_hand\" (camera fixed, target on the flange)",
            )),
        }
    }
}

/// Which relative motions to form from N absolute poses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairSelection {
    /// `(i, i+1)`: N-1 motions, in recording order.
    Consecutive,
    /// Every `(i, j)` with `i < j`: N(N-1)/2 motions (what OpenCV uses).
    All,
}

impl PairSelection {
    /// The name used in the Python API.
    pub fn as_str(&self) -> &'static str {
        match self {
            PairSelection::Consecutive => "consecutive",
            PairSelection::All => "all",
        }
    }
}

impl FromStr for PairSelection {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "all" => Ok(PairSelection::All),
            "consecutive" => Ok(PairSelection::Consecutive),
            _ => Err(Error::invalid(
                Location::whole("pairs"),
                format!("unknown pair selection {s:?}"),
                "use \"all\" (every i < j) or \"consecutive\" (i, i+1)",
            )),
        }
    }
}

/// Whether the camera translations are in the robot's unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CameraScale {
    /// Metric camera poses (a calibrated camera and a target of known size): the default.
    #[default]
    Metric,
    /// Camera translations known up to one factor, estimated with X.
    Estimate,
}

impl CameraScale {
    /// Names as the bindings and the command line accept them.
    pub const NAMES: [&'static str; 2] = ["metric", "estimate"];

    /// The name, as in [`CameraScale::NAMES`].
    pub fn as_str(self) -> &'static str {
        match self {
            CameraScale::Metric => "metric",
            CameraScale::Estimate => "estimate",
        }
    }
}

impl FromStr for CameraScale {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "metric" => Ok(CameraScale::Metric),
            "estimate" => Ok(CameraScale::Estimate),
            _ => Err(Error::invalid(
                Location::whole("scale"),
                format!("unknown scale {s:?}"),
                "use \"metric\" (camera translations in the robot's unit: the default) or \"estimate\" (a monocular \
                 camera or a target of unknown size: the camera's scale is estimated with X)",
            )),
        }
    }
}

/// One relative motion pair with `A X = X B`, and the absolute poses it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Robot-side motion `A`.
    pub a: Isometry3<f64>,
    /// Camera-side motion `B`.
    pub b: Isometry3<f64>,
    /// Index of the first absolute pose (or of the motion itself when given directly).
    pub from: usize,
    /// Index of the second absolute pose (equal to `from` when given directly).
    pub to: usize,
}

/// Default tolerance on `||R^T R - I||_F` below which a rotation block is projected onto SO(3)
/// rather than rejected. Seed 000's `I + [dv]x` perturbation with `|dv| < 0.035` gives at most
/// `sqrt(2) |dv|^2 = 1.7e-3`.
pub const DEFAULT_ROTATION_TOLERANCE: f64 = 1e-2;

/// Tolerance on the last row of a homogeneous matrix.
const BOTTOM_ROW_TOLERANCE: f64 = 1e-9;

/// Longest translation accepted, in the poses' length unit (metres by the conventions; 1e9 m is
/// far beyond any robot cell in any unit people use). Longer ones are corrupt or wrongly scaled,
/// and their squares, which residuals and solvers form, would overflow.
pub const MAX_TRANSLATION: f64 = 1e9;

/// Checks one 4x4 homogeneous matrix and returns it as a rigid transform.
pub fn pose_from_matrix(m: &Matrix4<f64>, location: Location, rotation_tolerance: f64) -> Result<Isometry3<f64>> {
    checked_pose(m, || location, rotation_tolerance)
}

/// [`pose_from_matrix`] with the location made only for an error (a pose list's checks then
/// allocate nothing per pose).
fn checked_pose(
    m: &Matrix4<f64>,
    location: impl FnOnce() -> Location,
    rotation_tolerance: f64,
) -> Result<Isometry3<f64>> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(
            location(),
            "contains NaN or infinity",
            "replace it with finite values (remove or re-measure the pose)",
        ));
    }
    let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)] - 1.0];
    if bottom.iter().any(|v| v.abs() > BOTTOM_ROW_TOLERANCE) {
        return Err(Error::invalid(
            location(),
            format!("last row is [{}, {}, {}, {}], not [0, 0, 0, 1]", m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]),
            "pass 4x4 homogeneous rigid transforms, row-major (translation in the last column); \
             if your matrices are column-major, transpose them",
        ));
    }
    // Element by element: a view's into_owned goes through nalgebra's generic iterator path.
    let r = Matrix3::from_fn(|i, j| m[(i, j)]);
    let t = Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]);
    if t.amax() > MAX_TRANSLATION {
        return Err(Error::invalid(
            location(),
            format!("translation [{:e}, {:e}, {:e}] is longer than {MAX_TRANSLATION:e}", t.x, t.y, t.z),
            "give translations in metres (one length unit for all poses); the value looks corrupt or wrongly scaled",
        ));
    }
    let rotation =
        checked_rotation(&r, rotation_tolerance).map_err(|d| rotation_error(location(), d, rotation_tolerance))?;
    Ok(isometry(rotation, t))
}

fn rotation_error(location: Location, defect: RotationDefect, tolerance: f64) -> Error {
    match defect {
        RotationDefect::NotFinite => {
            Error::invalid(location, "rotation contains NaN or infinity", "re-measure this pose")
        }
        RotationDefect::Reflection { det } => Error::invalid(
            location,
            format!("rotation block has determinant {det:.6} <= 0 (a reflection, not a rotation)"),
            "check for a mirrored axis or a left-handed frame in the source of this pose",
        ),
        RotationDefect::NotOrthonormal { error, scale } => {
            let hint = if (scale - 1.0).abs() > 1e-3 && error > 0.0 {
                format!("it looks scaled by {scale:.6}; remove the scale (units belong in the translation only)")
            } else {
                "was it built from angles in degrees, or from a non-unit quaternion?".to_owned()
            };
            Error::invalid(
                location,
                format!("rotation block is not orthonormal (|R^T R - I| = {error:.3e} > tolerance {tolerance:.1e})"),
                hint,
            )
        }
    }
}

/// Checks every matrix of `poses`, naming `argument` and the index in any error.
pub fn poses_from_matrices(
    poses: &[Matrix4<f64>],
    argument: &str,
    rotation_tolerance: f64,
) -> Result<Vec<Isometry3<f64>>> {
    // Sized up front: collecting Results hides the length, and the vector would grow by copies.
    let mut out = Vec::with_capacity(poses.len());
    for (i, m) in poses.iter().enumerate() {
        out.push(checked_pose(m, || Location::at(argument, i), rotation_tolerance)?);
    }
    Ok(out)
}

/// Index pairs `(i, j)` of the motions to form from `n` poses.
pub fn pair_indices(n: usize, pairs: PairSelection) -> Vec<(usize, usize)> {
    match pairs {
        PairSelection::Consecutive => (1..n).map(|j| (j - 1, j)).collect(),
        PairSelection::All => {
            // Sized up front: flat_map hides the length, and the vector would grow by copies.
            let mut out = Vec::with_capacity(n * n.saturating_sub(1) / 2);
            for i in 0..n {
                out.extend((i + 1..n).map(|j| (i, j)));
            }
            out
        }
    }
}

/// Relative motions from absolute poses (`base_T_flange[i]`, `camera_T_target[i]`).
pub fn motions_from_poses(
    base_t_flange: &[Isometry3<f64>],
    camera_t_target: &[Isometry3<f64>],
    setup: Setup,
    pairs: PairSelection,
) -> Result<Vec<Motion>> {
    motions_for_pairs(base_t_flange, camera_t_target, setup, &pair_indices(base_t_flange.len(), pairs))
}

/// Relative motions between the given pose index pairs `(i, j)`, `i, j < N` (pairs out of range
/// are left out).
pub fn motions_for_pairs(
    base_t_flange: &[Isometry3<f64>],
    camera_t_target: &[Isometry3<f64>],
    setup: Setup,
    pairs: &[(usize, usize)],
) -> Result<Vec<Motion>> {
    if base_t_flange.len() != camera_t_target.len() {
        return Err(Error::ShapeMismatch {
            location: Location::whole("camera_poses"),
            expected: format!("as many poses as robot_poses ({})", base_t_flange.len()),
            got: format!("{}", camera_t_target.len()),
            remedy: "give one camera pose per robot pose, in the same order".into(),
        });
    }
    // Eye-to-hand is eye-in-hand with the robot poses inverted (ARCHITECTURE.md).
    let robot: Vec<Isometry3<f64>> = match setup {
        Setup::EyeInHand => base_t_flange.to_vec(),
        Setup::EyeToHand => base_t_flange.iter().map(|t| t.inverse()).collect(),
    };
    let camera_inv: Vec<Isometry3<f64>> = camera_t_target.iter().map(|t| t.inverse()).collect();
    let robot_inv: Vec<Isometry3<f64>> = robot.iter().map(|t| t.inverse()).collect();
    let n = robot.len();
    // Sized up front: the filter hides the length from collect, which would grow the vector.
    let mut out = Vec::with_capacity(pairs.len());
    for &(i, j) in pairs.iter().filter(|&&(i, j)| i < n && j < n) {
        out.push(Motion { a: robot_inv[i] * robot[j], b: camera_t_target[i] * camera_inv[j], from: i, to: j });
    }
    Ok(out)
}

/// Motions given directly as `A[k]`, `B[k]`.
pub fn motions_from_pairs(a: &[Isometry3<f64>], b: &[Isometry3<f64>]) -> Result<Vec<Motion>> {
    if a.len() != b.len() {
        return Err(Error::ShapeMismatch {
            location: Location::whole("B"),
            expected: format!("as many motions as A ({})", a.len()),
            got: format!("{}", b.len()),
            remedy: "give one camera motion B[k] per robot motion A[k]".into(),
        });
    }
    Ok(a.iter().zip(b).enumerate().map(|(k, (a, b))| Motion { a: *a, b: *b, from: k, to: k }).collect())
}

/// Absolute pairs `(M_i, C_i)` of robot-world/hand-eye calibration, `M_i X C_i = Y` for every
/// pose: eye-in-hand `M_i = base_T_flange[i]` (Y = base_T_target); eye-to-hand
/// `M_i = inv(base_T_flange[i])` (Y = flange_T_target); `C_i = camera_T_target[i]`.
pub fn robot_world_pairs(
    base_t_flange: &[Isometry3<f64>],
    camera_t_target: &[Isometry3<f64>],
    setup: Setup,
) -> Vec<(Isometry3<f64>, Isometry3<f64>)> {
    base_t_flange
        .iter()
        .zip(camera_t_target)
        .map(|(r, c)| {
            let m = match setup {
                Setup::EyeInHand => *r,
                Setup::EyeToHand => r.inverse(),
            };
            (m, *c)
        })
        .collect()
}

/// Below this |product of real scalar parts| (both rotations above about 151 deg) the real part
/// leaves the sign to noise.
const AMBIGUOUS_REAL: f64 = 0.25 * 0.25;
/// The dual scalar part decides instead when the translation along the axis is at least this
/// fraction of the motion's translation, for both A and B...
const DECISIVE_ALONG_AXIS: f64 = 0.1;
/// ...and the motion translates by at least this fraction of the length scale.
const DECISIVE_TRANSLATION: f64 = 1e-3;

/// One motion's dual quaternions `(a, b)` with consistent signs, and whether the rule could not
/// decide; `length` is the data's length scale, used only to judge whether a translation is large
/// enough to tell. `q` and `-q` are the same transform, but `a x = x b` holds for one relative sign
/// only: `b` is negated when `a_r.w b_r.w < 0` (screw congruence; both seeds' rule), and near half
/// turns, where the real scalars vanish, by the dual ones when the motion translates along its
/// axis enough to tell. The undecided pairs are resolved by `solvers::signs`.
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
