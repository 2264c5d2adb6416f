//! Checks that the motions can determine X at all (Chen 1991; seed 001 sec. 3.3: at least two
//! motions with non-parallel rotation axes). Degenerate data gets an error that says which part
//! of X is undetermined and what to record next, never a confident wrong matrix.

use crate::error::{Error, Result};
use crate::motion::Motion;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Thresholds for [`check_observability`] and [`check_determined`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservabilityOptions {
    /// A motion counts as rotating when its camera rotation exceeds this angle (radians).
    pub min_rotation: f64,
    /// The rotation axes must spread by at least this angle (radians).
    pub min_axis_spread: f64,
    /// After refinement: X counts as undetermined when one sigma of its rotation exceeds this
    /// (radians)...
    pub max_sigma_rotation: f64,
    /// ... or one sigma of its translation exceeds this fraction of the data's length scale
    /// (the camera's mean distance to the target): `tan(5 deg)`, 8.7%, the rotation's limit in
    /// what the camera sees (X's translation off by `t` at distance `d` moves the target in view
    /// as X's rotation off by `t / d` radians does). Between [`WEAK_SIGMA_TRANSLATION`] and this,
    /// X is given with a warning (`crate::findings`, code `weakly_determined`): the data determine
    /// it, loosely, and its sigma says how loosely (refusing there withheld answers a user can
    /// judge, KinHEC's mixed-000142 among them: issue 16, docs/methods.md).
    pub max_sigma_translation: f64,
}

impl Default for ObservabilityOptions {
    fn default() -> Self {
        Self {
            min_rotation: 1f64.to_radians(),
            min_axis_spread: 1f64.to_radians(),
            max_sigma_rotation: 5f64.to_radians(),
            max_sigma_translation: 5f64.to_radians().tan(),
        }
    }
}

/// One sigma of X's translation, as a fraction of the camera's mean distance to the target, above
/// which X counts as weakly determined: answered, with a warning (up to
/// [`ObservabilityOptions::max_sigma_translation`], beyond which it is refused).
pub const WEAK_SIGMA_TRANSLATION: f64 = 0.05;

/// How well the rotation axes of the motions cover directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observability {
    /// Motions whose camera rotation exceeds the threshold.
    pub rotating_motions: usize,
    /// Spread of the rotation axes: `2 atan(sqrt(e2 / e1))` of the axis scatter matrix (radians);
    /// for two equally weighted axes it is exactly the angle between them.
    pub axis_spread: f64,
    /// The axis scatter matrix `sum v v^T` over rotating motions (camera frame).
    pub scatter: Matrix3<f64>,
    /// The largest camera rotation among the motions (radians).
    pub largest_rotation: f64,
}

impl Observability {
    /// Unit direction of the dominant rotation axis, in the camera frame (sign arbitrary).
    pub fn dominant_axis(&self) -> Vector3<f64> {
        dominant_eigenvector(&self.scatter)
    }
}

/// Measures the rotation-axis coverage of the camera motions `B`.
///
/// Each rotating motion contributes `v v^T` with `v` the vector part of its quaternion
/// (`sin(angle/2) axis`), so that small rotations, whose axes are poorly defined, weigh little.
pub fn assess_observability(motions: &[Motion], options: &ObservabilityOptions) -> Observability {
    let min_half_sin = (options.min_rotation * 0.5).sin();
    let mut scatter = Matrix3::zeros();
    let mut rotating = 0;
    let mut largest_half_sin = 0.0f64;
    for m in motions {
        let v = m.b.rotation.quaternion().imag();
        largest_half_sin = largest_half_sin.max(v.norm());
        if v.norm() > min_half_sin {
            rotating += 1;
            scatter += v * v.transpose();
        }
    }
    let [e1, e2, _] = symmetric3_eigenvalues(&scatter);
    let axis_spread = if e1 > 0.0 { 2.0 * (e2.max(0.0) / e1).sqrt().atan() } else { 0.0 };
    let largest_rotation = 2.0 * largest_half_sin.min(1.0).asin();
    Observability { rotating_motions: rotating, axis_spread, scatter, largest_rotation }
}

/// Eigenvalues of a symmetric 3x3 matrix, largest first, in closed form (Smith 1961,
/// "Eigenvalues of a symmetric 3 x 3 matrix", CACM 4(4)).
fn symmetric3_eigenvalues(m: &Matrix3<f64>) -> [f64; 3] {
    let p1 = m[(0, 1)].powi(2) + m[(0, 2)].powi(2) + m[(1, 2)].powi(2);
    let q = m.trace() / 3.0;
    let p2 = (m[(0, 0)] - q).powi(2) + (m[(1, 1)] - q).powi(2) + (m[(2, 2)] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    if p.is_nan() || p <= 1e-300 {
        return [q, q, q];
    }
    let b = (m - Matrix3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let e1 = q + 2.0 * p * phi.cos();
    let e3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    [e1, 3.0 * q - e1 - e3, e3]
}

/// Unit eigenvector of the largest eigenvalue (only wanted for messages and reports).
fn dominant_eigenvector(m: &Matrix3<f64>) -> Vector3<f64> {
    let eig = SymmetricEigen::new(*m);
    let top = (0..3).max_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j])).unwrap_or(0);
    eig.eigenvectors.column(top).into_owned()
}

/// Fails with [`Error::InsufficientData`] or [`Error::DegenerateMotion`] when the motions cannot
/// determine X; otherwise returns the measured [`Observability`].
pub fn check_observability(motions: &[Motion], options: &ObservabilityOptions) -> Result<Observability> {
    if motions.len() < 2 {
        return Err(Error::InsufficientData {
            need: 2,
            got: motions.len(),
            what: "relative motions".into(),
            remedy: "record at least three poses (two motions)".into(),
        });
    }
    let obs = assess_observability(motions, options);
    let min_deg = options.min_rotation.to_degrees();
    if obs.rotating_motions < 2 {
        return Err(Error::InsufficientData {
            need: 2,
            got: obs.rotating_motions,
            what: format!("motions that rotate the camera by more than {min_deg:.3} deg"),
            remedy: "pure translations cannot determine the translation of X: record poses that also \
                     differ in orientation, by 20 deg or more about at least two different axes"
                .into(),
        });
    }
    if obs.axis_spread < options.min_axis_spread {
        let a = obs.dominant_axis();
        return Err(Error::DegenerateMotion {
            reason: format!(
                "all rotation axes are parallel to ({:.3}, {:.3}, {:.3}) in the camera frame, within {:.3} deg \
                 (need {:.3} deg): the translation of X along that axis is undetermined; record motions that \
                 rotate about an axis perpendicular to it, by 20 deg or more",
                a.x,
                a.y,
                a.z,
                obs.axis_spread.to_degrees(),
                options.min_axis_spread.to_degrees()
            ),
        });
    }
    Ok(obs)
}

/// How uncertain an estimate of X is in its least certain directions, as [`check_determined`]
/// reads it (from a refinement's covariance, in `crate::calibrate`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uncertainty {
    /// One sigma (radians) of the least certain rotation and its axis (camera frame).
    pub rotation: (f64, Vector3<f64>),
    /// One sigma (metres) of the least certain translation and its direction.
    pub translation: (f64, Vector3<f64>),
    /// The length the translation limit is a share of (metres).
    pub length: f64,
}

/// Fails with [`Error::DegenerateMotion`] when the refinement's covariance says the data leave
/// part of X undetermined in practice: noise on nearly degenerate motions (axes within a few
/// degrees, as noise scatters exactly parallel ones) gives an answer whose error bar is larger
/// than any use of it. `robot_side` turns the camera-frame rotation axis into the frame X maps
/// to (flange or base), the one the robot is commanded in.
pub fn check_determined(
    uncertainty: impl Into<Uncertainty>,
    robot_side: &nalgebra::UnitQuaternion<f64>,
    frame: &str,
    yardstick: &str,
    options: &ObservabilityOptions,
) -> Result<()> {
    let Uncertainty { rotation: (sigma_r, axis_r), translation: (sigma_t, dir_t), length } = uncertainty.into();
    let limit_t = options.max_sigma_translation * length;
    let fmt = |v: &Vector3<f64>| format!("({:.2}, {:.2}, {:.2})", v.x, v.y, v.z);
    if sigma_r > options.max_sigma_rotation {
        let axis = robot_side * axis_r;
        return Err(Error::DegenerateMotion {
            reason: format!(
                "the data cannot determine X: its rotation about {} ({frame} frame) is uncertain by {:.2} deg \
                 (1 sigma, limit {:.1} deg); record motions that rotate about axes perpendicular to it, by 20 deg \
                 or more",
                fmt(&axis),
                sigma_r.to_degrees(),
                options.max_sigma_rotation.to_degrees()
            ),
        });
    }
    if sigma_t > limit_t {
        let words = &format!("{frame} frame");
        let what = translation_uncertainty(&dir_t, sigma_t, words, options.max_sigma_translation, yardstick, length);
        return Err(Error::DegenerateMotion { reason: format!("the data cannot determine X: {what}") });
    }
    Ok(())
}

/// The length a refinement over absolute poses measures X's translation against.
pub const POSE_YARDSTICK: &str = "the camera's mean distance to the target";
/// The length a refinement over relative motions measures it against.
pub const MOTION_YARDSTICK: &str = "the mean robot translation";

/// "its translation along (x, y, z) (`frame`) is uncertain by ... mm (1 sigma), over `share` of
/// `yardstick` (`length`); record ...": the words of the refusal ([`check_determined`]) and of the
/// warning below it (`crate::findings`, `weakly_determined`).
pub(crate) fn translation_uncertainty(
    dir: &Vector3<f64>,
    sigma: f64,
    frame: &str,
    share: f64,
    yardstick: &str,
    length: f64,
) -> String {
    // A percentage to a tenth, without a trailing ".0" (5%, 8.7%).
    let percent = (share * 1000.0).round() / 10.0;
    format!(
        "its translation along ({:.2}, {:.2}, {:.2}) ({frame}) is uncertain by {:.1} mm (1 sigma), over {percent}% of \
         {yardstick} ({:.0} mm); record motions that rotate about axes perpendicular to it, by 20 deg or more",
        dir.x,
        dir.y,
        dir.z,
        sigma * 1e3,
        length * 1e3
    )
}

/// Another estimate of the same data that a refusal is checked against: what it is (for the
/// note) and how to compute it (only when the first estimate is refused).
pub type Alternative<'a, T> = (&'a str, Box<dyn FnOnce() -> Result<T> + 'a>);

/// [`check_determined`], with a refusal checked before it is given: it must come from the data,
/// not from the estimate. A refinement started from a wrong consensus (RANSAC's X on a bad set of
/// poses) or carrying a wrong noise estimate (bad poses kept inflate it) says "undetermined" of
/// data that determine X; so each of `alternatives` (the plain solve on the same poses refined,
/// every pose refined, ...) is computed in turn and the first that `check_determined` accepts is
/// returned with a note saying which; the first refusal stands only when every alternative is
/// refused too (or fails for a reason of the data). `read` gives an estimate's uncertainty and
/// X's rotation (the robot side of the axis).
pub fn check_determined_verified<T>(
    estimate: T,
    alternatives: Vec<Alternative<'_, T>>,
    read: impl Fn(&T) -> (Uncertainty, nalgebra::UnitQuaternion<f64>),
    frame: &str,
    yardstick: &str,
    options: &ObservabilityOptions,
) -> Result<(T, Option<String>)> {
    let check = |r: &T| {
        let (uncertainty, robot_side) = read(r);
        check_determined(uncertainty, &robot_side, frame, yardstick, options)
    };
    let refusal = match check(&estimate) {
        Ok(()) => return Ok((estimate, None)),
        Err(e) => e,
    };
    for (what, compute) in alternatives {
        let alternative = match compute() {
            Ok(a) => a,
            // A bug is reported, never taken for an answer from the data (issue 14).
            Err(e @ Error::Internal { .. }) => return Err(e),
            Err(_) => continue,
        };
        if check(&alternative).is_ok() {
            let first = match &refusal {
                Error::DegenerateMotion { reason } => reason.clone(),
                other => other.to_string(),
            };
            let note = format!(
                "the refinement from the robust pipeline's estimate said \"{first}\", but {what} determines X: \
                 the refusal came from the estimate, not from the data, and {what} is the answer"
            );
            return Ok((alternative, Some(note)));
        }
    }
    Err(refusal)
}
