//! Checks that catch wrong conventions and wrong units before any solver runs.
//!
//! Screw congruence (Chen 1991; Daniilidis 1999 sec. 3): `A = X B X^-1` makes A and B the same
//! screw seen from two frames ([`Screw`]), so their rotation angles and their translations along
//! the rotation axis (`d = t . n`) are equal whatever X is. The ratio of the `d` tells whether one
//! side is in millimetres and the other in metres. Inverting every pose of one side keeps the
//! invariants (the motions become conjugate to the inverse motions, with the same angle and `d`), so
//! inverted poses and a swapped setup are told apart by the misfit of the best fit under each
//! reading instead.

use crate::error::{Error, Location, Result};
use crate::geometry::Screw;
use crate::motion::{motions_for_pairs, Motion, Setup};
use crate::residuals::{wxyz, QuotientForm};
use crate::solvers::{solve, Method, SolveOptions};
use nalgebra::Isometry3;

/// Rotation angle and translation along the axis `(theta, d = t . n)` of a motion ([`Screw`]).
fn angle_and_along_axis(t: &Isometry3<f64>) -> (f64, f64) {
    let s = Screw::from_isometry(t);
    (s.angle, s.translation_along_axis)
}

/// Per motion: `|theta_A - theta_B|` (radians) and `|d_A - d_B|` (the data's units), the screw
/// congruence defects; both are zero for exact data whatever X is. `d` is compared only for
/// rotations between 10 and 170 degrees; for others it is NaN.
pub fn screw_congruence(motions: &[Motion]) -> Vec<(f64, f64)> {
    motions
        .iter()
        .map(|m| {
            let (ta, da) = angle_and_along_axis(&m.a);
            let (tb, db) = angle_and_along_axis(&m.b);
            let along = if axis_comparable(ta) && axis_comparable(tb) { (da - db).abs() } else { f64::NAN };
            ((ta - tb).abs(), along)
        })
        .collect()
}

/// Whether a rotation angle gives a usable axis and sign of `d`: between 10 and 170 deg (below,
/// the axis is ill-defined; near 180 deg its sign, and so that of `d`, is left to noise).
fn axis_comparable(theta: f64) -> bool {
    (MIN_AXIS_ANGLE..=std::f64::consts::PI - MIN_AXIS_ANGLE).contains(&theta)
}

/// Smallest rotation whose `d` is compared, radians (10 deg).
const MIN_AXIS_ANGLE: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// How much better (in rotation misfit) another reading must fit before the stated one is called
/// wrong.
const CONVENTION_MARGIN: f64 = 5.0;
/// A length ratio between the two sides beyond which they are taken to use different units.
const UNIT_FACTOR: f64 = 30.0;
/// Fewest motions with comparable `d` that the convention and unit checks need.
pub(crate) const MIN_AXIS_MOTIONS: usize = 4;

fn median(mut v: Vec<f64>) -> Option<f64> {
    median_in_place(&mut v)
}

/// The upper median of the finite values of `v` (which it drops and reorders); `None` if none.
fn median_in_place(v: &mut Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    let middle = v.len() / 2;
    Some(*v.select_nth_unstable_by(middle, f64::total_cmp).1)
}

/// The ratio `d_B / d_A` of the translations along the screw axes over motions whose robot `d` is
/// a sizeable share of its translation and above 1% of the median robot translation: near 1 when
/// both sides use the same length unit and scale. `d` keeps its sign under `A = X B X^-1`, so real
/// ones give positive ratios; `d` that are zero but for noise (a single joint, or a spherical wrist
/// turning about its centre) give ratios of either sign, and then nothing is returned, as the
/// data say nothing about units. Returns the median, the number of motions and the standard
/// error of the median's logarithm (1.25 MAD / sqrt(m)).
pub(crate) fn along_axis_ratio(motions: &[Motion]) -> Option<(f64, usize, f64)> {
    let mut values: Vec<f64> = motions.iter().map(|m| m.a.translation.vector.norm()).collect();
    let typical = median_in_place(&mut values)?;
    values.clear();
    values.extend(motions.iter().filter_map(|m| {
        let da = comparable_along_axis(&m.a)?;
        let db = comparable_along_axis(&m.b)?;
        let big = da.abs() > 0.2 * m.a.translation.vector.norm() && da.abs() > 0.01 * typical;
        big.then_some(db / da)
    }));
    values.retain(|v| v.is_finite() && *v != 0.0);
    let positive = values.iter().filter(|&&r| r > 0.0).count();
    if (positive as f64) < SAME_SIGN * values.len() as f64 {
        return None;
    }
    // The ratios' logarithms, their median, and their deviations from it for the MAD.
    values.iter_mut().for_each(|r| *r = r.abs().ln());
    let n = values.len();
    let mid = median_in_place(&mut values)?;
    values.iter_mut().for_each(|v| *v = (*v - mid).abs());
    let mad = median_in_place(&mut values).unwrap_or(0.0) * 1.4826;
    Some((mid.exp(), n, 1.25 * mad / (n as f64).sqrt()))
}

/// The translation along the screw axis of `t` when its rotation angle is comparable
/// ([`axis_comparable`]), else `None`: [`Screw::from_isometry`]'s `translation_along_axis` without
/// the rest of the screw. The angle test reads `|w| = cos(angle / 2)` (no inverse trigonometry):
/// the angle lies in `[a, pi - a]` when `|w|` lies in `[cos((pi - a) / 2), cos(a / 2)]`.
fn comparable_along_axis(t: &Isometry3<f64>) -> Option<f64> {
    let q = t.rotation.quaternion();
    let w = q.w.abs() / q.norm();
    let (lo, hi) = ((0.5 * (std::f64::consts::PI - MIN_AXIS_ANGLE)).cos(), (0.5 * MIN_AXIS_ANGLE).cos());
    if !(lo..=hi).contains(&w) {
        return None;
    }
    let v = if q.w < 0.0 { -q.imag() } else { q.imag() };
    Some(v.dot(&t.translation.vector) / v.norm())
}

/// Axis spread (radians, 10 deg) below which the fitted scale is not read as a unit factor.
const MIN_SCALE_SPREAD: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// Share of the ratios of `d` that must be positive before they are read as a scale.
const SAME_SIGN: f64 = 0.9;

/// The camera scale that the linear method with an unknown scale finds (Andreff et al. 2001),
/// read as a unit factor only when the median translation sizes agree with it, and unless the
/// robot turns about one common point: then `t_X + s R_X q = p` (robot centre p,
/// camera centre q) holds for any scale s, so the fitted one is no evidence (a spherical wrist).
fn fitted_scale(motions: &[Motion]) -> Option<f64> {
    // Nearly parallel axes (a single joint, say) leave the scale as loose as the rest of X.
    let spread = crate::diagnostics::assess_observability(motions, &Default::default()).axis_spread;
    if about_one_point(motions) || spread < MIN_SCALE_SPREAD {
        return None;
    }
    let quiet = SolveOptions { keep_trace: false, ..SolveOptions::default() };
    let scale = solve(Method::AndreffScale, motions, &quiet).ok()?.scale.filter(|s| s.is_finite() && *s > 0.0)?;
    // Bad poses bend a least-squares scale; a unit mix-up also shows in the plain size of the
    // translations (medians, which bad poses do not move): only when both tell the same factor
    // is it read as one.
    let size = |f: fn(&Motion) -> f64| median(motions.iter().map(f).collect());
    let (a, b) = (size(|m| m.a.translation.vector.norm())?, size(|m| m.b.translation.vector.norm())?);
    let sizes = b / a;
    let agree = (1.0 / scale > UNIT_FACTOR && sizes > UNIT_FACTOR)
        || (1.0 / scale < 1.0 / UNIT_FACTOR && sizes < 1.0 / UNIT_FACTOR);
    let within = (1.0 / UNIT_FACTOR..=UNIT_FACTOR).contains(&(1.0 / scale));
    (agree || within).then_some(scale)
}

/// Whether every robot motion is (nearly) a rotation about one common point p (or line):
/// `t_A = (I - R_A) p`, solved for p by least squares; residuals under 3% of the translations
/// (noise; a recording that orbits a point by hand stays well above).
fn about_one_point(motions: &[Motion]) -> bool {
    let mut h = nalgebra::Matrix3::zeros();
    let mut g = nalgebra::Vector3::zeros();
    for m in motions {
        let k = nalgebra::Matrix3::identity() - m.a.rotation.to_rotation_matrix().into_inner();
        h += k.transpose() * k;
        g += k.transpose() * m.a.translation.vector;
    }
    // A pseudo-inverse: turning about one fixed axis (a single joint) leaves p free along it.
    let Ok(p) = h.svd(true, true).solve(&g, 1e-9 * h.norm()) else { return false };
    let misfit = median(
        motions
            .iter()
            .map(|m| {
                (m.a.translation.vector
                    - (nalgebra::Matrix3::identity() - m.a.rotation.to_rotation_matrix().into_inner()) * p)
                    .norm()
            })
            .collect(),
    );
    let size = median(motions.iter().map(|m| m.a.translation.vector.norm()).collect());
    matches!((misfit, size), (Some(e), Some(t)) if e < 0.03 * t)
}

/// A scale between the two sides beyond this (20%) is reported when the translations along the axes pin it down.
const SCALE_TOLERANCE: f64 = 1.2;
/// ... to this many standard errors.
const SCALE_CONFIDENCE: f64 = 5.0;

/// Pose index pairs for the convention check: for each pose, partners a quarter and half of the
/// recording away (about 1.5 N motions, large ones on a continuous recording, not N^2).
pub(crate) fn sparse_pairs(n: usize) -> Vec<(usize, usize)> {
    // Pose i's partners j > i are i + k and i - k + n for k in (n / 4, n / 2): at most four, sorted
    // and deduplicated per i, which lists the pairs in order without sorting them all.
    let mut out = Vec::with_capacity(2 * n);
    let steps = [n / 4, n / 2];
    for i in 0..n {
        let mut partners = [usize::MAX; 4];
        for (slot, &k) in steps.iter().enumerate().filter(|(_, &k)| k > 0) {
            if i + k < n {
                partners[2 * slot] = i + k;
            }
            if i < k {
                partners[2 * slot + 1] = i + n - k;
            }
        }
        partners.sort_unstable();
        let mut last = usize::MAX;
        for &j in partners.iter().take_while(|&&j| j != usize::MAX) {
            if j != last && j != i {
                out.push((i, j));
                last = j;
            }
        }
    }
    out
}

/// [`sparse_pairs`] by its definition: every (min, max) of (i, (i + k) mod n), sorted, deduplicated.
#[cfg(test)]
fn sparse_pairs_by_definition(n: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for k in [n / 4, n / 2].into_iter().filter(|&k| k > 0) {
        for i in 0..n {
            let j = (i + k) % n;
            if i != j {
                out.push((i.min(j), i.max(j)));
            }
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// Median rotation residual (radians) of the Daniilidis fit for one reading of the poses (a
/// median, so that bad poses do not decide it).
fn rotation_misfit(robot: &[Isometry3<f64>], camera: &[Isometry3<f64>], setup: Setup) -> Option<f64> {
    if robot.len() != camera.len() {
        return None;
    }
    rotation_misfit_on(&motions_for_pairs(robot, camera, setup, &sparse_pairs(robot.len())).ok()?)
}

/// [`rotation_misfit`] on motions already formed.
fn rotation_misfit_on(motions: &[Motion]) -> Option<f64> {
    let x = solve(Method::Daniilidis, motions, &SolveOptions { keep_trace: false, ..SolveOptions::default() }).ok()?.x;
    median_rotation_residual(motions, &x)
}

/// Median over `motions` of the angle between `R_A R_X` and `R_X R_B` (radians).
fn median_rotation_residual(motions: &[Motion], x: &Isometry3<f64>) -> Option<f64> {
    // The residual angle falls as |c| rises, c the cosine of its half (residuals::QuotientForm):
    // the median angle is that of the |c| of the same rank counted from the largest, and only it
    // needs an arctangent.
    let form = QuotientForm::new(x.rotation.quaternion());
    let mut c: Vec<f64> = motions
        .iter()
        .map(|m| form.cosine(&wxyz(m.a.rotation.quaternion()), &wxyz(m.b.rotation.quaternion())).abs())
        .collect();
    if c.is_empty() {
        return None;
    }
    let middle = c.len() / 2;
    let (_, value, _) = c.select_nth_unstable_by(middle, |a, b| b.total_cmp(a));
    let c = value.min(1.0);
    Some(2.0 * (1.0 - c * c).max(0.0).sqrt().atan2(c)).filter(|v| v.is_finite())
}

/// Checks the stated convention and units of absolute poses against the alternatives, and fails
/// with an error that names the fix when the data clearly fit another reading:
/// - robot and camera translations in different units (millimetres against metres), from the
///   ratio of the translations along the screw axes;
/// - camera poses inverted (target_T_camera given for camera_T_target), robot poses inverted
///   (flange_T_base) or the setup swapped: inverting every pose of one side keeps each motion's
///   screw invariants (its motions become conjugate to the inverse motions), so these are told
///   apart by the rotation misfit of the best fit under each reading, which is at noise level for
///   the right one only.
///
/// Silent when the data cannot tell (too few poses or measurable translations along the axes, every reading fitting
/// equally, or the stated one fitting at noise level).
pub fn check_conventions(robot: &[Isometry3<f64>], camera: &[Isometry3<f64>], setup: Setup) -> Result<()> {
    check_conventions_with(robot, camera, setup, true)
}

/// [`check_conventions`], with the unit and scale checks only when `units` (a method that
/// estimates the camera's scale, `andreff_scale`, takes camera poses in any unit).
pub fn check_conventions_with(
    robot: &[Isometry3<f64>],
    camera: &[Isometry3<f64>],
    setup: Setup,
    units: bool,
) -> Result<()> {
    match ConventionCheck::before_solving(robot, camera, setup, units)? {
        Some(check) => check.readings(robot, camera, None),
        None => Ok(()),
    }
}

/// The convention and unit checks in two steps, so that a solver's own X can stand in for the
/// check's fit of the poses as stated (a second solve would cost as much as the solve itself):
/// the unit checks before solving, the reading of the conventions after.
pub(crate) struct ConventionCheck {
    setup: Setup,
    /// The check's movements ([`sparse_pairs`]) under the stated reading.
    motions: Vec<Motion>,
}

impl ConventionCheck {
    /// Forms the check's movements and runs the unit checks (when `units`); `None` when the
    /// poses are too few to tell anything.
    pub(crate) fn before_solving(
        robot: &[Isometry3<f64>],
        camera: &[Isometry3<f64>],
        setup: Setup,
        units: bool,
    ) -> Result<Option<Self>> {
        Self::before_solving_with(robot, camera, setup, units, None)
    }

    /// [`ConventionCheck::before_solving`], taking the sparse motions from `every_pair` when
    /// given: the motions of every pair `(i, j)`, `i < j`, in [`crate::motion::pair_indices`]'s
    /// order (as [`crate::motion::PairSelection::All`] forms them), so none is formed twice.
    pub(crate) fn before_solving_with(
        robot: &[Isometry3<f64>],
        camera: &[Isometry3<f64>],
        setup: Setup,
        units: bool,
        every_pair: Option<&[Motion]>,
    ) -> Result<Option<Self>> {
        let n = robot.len();
        if n < 4 || n != camera.len() {
            return Ok(None);
        }
        let pairs = sparse_pairs(n);
        let motions = match every_pair.and_then(|all| motions_from_every_pair(all, n, &pairs)) {
            Some(motions) => motions,
            None => motions_for_pairs(robot, camera, setup, &pairs)?,
        };
        if units {
            check_units_on(&motions)?;
        }
        Ok(Some(Self { setup, motions }))
    }

    /// The convention check ([`check_readings`]). With `fitted` (an X solved from the same poses
    /// as stated) the poses are accepted when it leaves them within the misfit floor; otherwise,
    /// and whenever it does not, the check's own fit decides as before.
    pub(crate) fn readings(
        &self,
        robot: &[Isometry3<f64>],
        camera: &[Isometry3<f64>],
        fitted: Option<&Isometry3<f64>>,
    ) -> Result<()> {
        if fitted.and_then(|x| median_rotation_residual(&self.motions, x)).is_some_and(|m| m < MISFIT_FLOOR) {
            return Ok(());
        }
        check_readings(robot, camera, self.setup, rotation_misfit_on(&self.motions))
    }
}

/// The motions of `pairs` read from `all`, the motions of every pair of `n` poses in
/// [`crate::motion::pair_indices`]'s order; `None` when `all` is not laid out so.
fn motions_from_every_pair(all: &[Motion], n: usize, pairs: &[(usize, usize)]) -> Option<Vec<Motion>> {
    if all.len() != n * n.saturating_sub(1) / 2 {
        return None;
    }
    // Sized up front: collecting Options hides the length.
    let mut out = Vec::with_capacity(pairs.len());
    for &p in pairs {
        out.push(*all.get(every_pair_index(n, p)).filter(|m| (m.from, m.to) == p)?);
    }
    Some(out)
}

/// Where pair `(i, j)`, `i < j < n`, stands among every pair in [`crate::motion::pair_indices`]'s
/// order: after the `(n - 1) + ... + (n - i)` pairs that start before `i`.
fn every_pair_index(n: usize, (i, j): (usize, usize)) -> usize {
    i * (2 * n - i - 1) / 2 + (j - i - 1)
}

/// The unit check (a factor of 30 or more between the two sides) and the scale check (a
/// smaller factor that the translations along the axes pin down: a wrong target size).
fn check_units_on(motions: &[Motion]) -> Result<()> {
    let (ratio, measured) = length_ratio(motions);
    if let Some(ratio) = ratio {
        // Unit mix-ups are factors of 100 (cm) or 1000 (mm); noise and outliers move the
        // estimates by far less than 30.
        if !(1.0 / UNIT_FACTOR..=UNIT_FACTOR).contains(&ratio) {
            let (bigger, factor) = if ratio > 1.0 { ("camera", ratio) } else { ("robot", 1.0 / ratio) };
            let hint =
                if (300.0..3000.0).contains(&factor) { " (about 1000: millimetres against metres?)" } else { "" };
            return Err(Error::invalid(
                Location::whole("camera_poses"),
                format!(
                    "the {bigger} translations are {factor:.1} times the other side's along the same screw \
                     axes{hint}; robot and camera poses must use one length unit"
                ),
                "convert both to metres (e.g. pass units=\"mm\" when reading a file in millimetres, or divide \
                 the translations by 1000)",
            ));
        }
    }
    // A scale that is not a unit factor: a wrong target size (square size), or camera poses from
    // monocular vision or structure from motion, known only up to scale.
    if let Some((ratio, m, se)) = measured {
        let off = ratio.ln().abs();
        // The ratios of d come from a few motions whose d may be small against the noise, and their
        // standard error from their own spread: the linear fit of the scale over every motion
        // (Andreff et al. 2001), where it can be read, must point the same way by at least half the
        // tolerance before the poses are refused (noise alone put one of 300 noisy 10-pose rigs of
        // benchmarks/classical_parity.py at 1.21 +- 3.2% along the axes, 1.07 by the fit).
        let confirmed = || {
            fitted_scale(motions).is_none_or(|s| {
                let fitted = (1.0 / s).ln();
                fitted * ratio.ln() > 0.0 && fitted.abs() > 0.5 * SCALE_TOLERANCE.ln()
            })
        };
        if off > SCALE_TOLERANCE.ln() && off > SCALE_CONFIDENCE * se && confirmed() {
            return Err(Error::invalid(
                Location::whole("camera_poses"),
                format!(
                    "the camera translations are {ratio:.3} times the robot's along the same screw axes (median of \
                     {m} motions, +-{:.1}%), so no rigid X fits both",
                    100.0 * se
                ),
                "check the calibration target's size (e.g. the square size given to the pose estimation); camera \
                 poses known only up to scale (a monocular camera, structure from motion, a target of unknown size) need \
                 scale=\"estimate\" (command line: --scale estimate), which estimates the scale with X; \
                 method=\"andreff_scale\" is its plain linear solve",
            ));
        }
    }
    Ok(())
}

/// The camera-to-robot length ratio along the same screw axes: the ratio of `d` where enough
/// motions have a clear one (with its count and standard error), else the inverse of the camera
/// scale that the linear method with an unknown scale finds (Andreff et al. 2001).
fn length_ratio(motions: &[Motion]) -> (Option<f64>, Option<(f64, usize, f64)>) {
    let measured = along_axis_ratio(motions).filter(|&(_, m, _)| m >= MIN_AXIS_MOTIONS);
    let ratio = match measured {
        Some((ratio, _, _)) => Some(ratio),
        None => fitted_scale(motions).map(|s| 1.0 / s),
    };
    (ratio, measured)
}

/// What the poses look like under each reading of the conventions, for `handeye doctor`: the
/// median rotation misfit (radians) of the best X as stated, with the camera poses inverted and
/// with the robot poses inverted (the same as the other setup: inverting the robot poses swaps
/// base_T_flange for flange_T_base), the length ratio between the two sides, and the refusal
/// [`check_conventions`] gives, if any. `None` where the data cannot tell.
#[derive(Debug, Clone, PartialEq)]
pub struct Readings {
    /// Misfit of the poses as stated.
    pub stated: Option<f64>,
    /// Misfit with every camera pose inverted (target_T_camera given for camera_T_target).
    pub camera_inverted: Option<f64>,
    /// Misfit with every robot pose inverted, or equally the other setup.
    pub robot_inverted: Option<f64>,
    /// Camera lengths over robot lengths along the same screw axes (1 when both use one unit).
    pub length_ratio: Option<f64>,
    /// The error [`check_conventions`] raises on these poses.
    pub refusal: Option<Error>,
}

/// The [`Readings`] of absolute poses under `setup`.
pub fn readings(robot: &[Isometry3<f64>], camera: &[Isometry3<f64>], setup: Setup) -> Result<Readings> {
    let inverted = |v: &[Isometry3<f64>]| v.iter().map(|t| t.inverse()).collect::<Vec<_>>();
    let length = if robot.len() >= 4 && robot.len() == camera.len() {
        length_ratio(&motions_for_pairs(robot, camera, setup, &sparse_pairs(robot.len()))?).0
    } else {
        None
    };
    Ok(Readings {
        stated: rotation_misfit(robot, camera, setup),
        camera_inverted: rotation_misfit(robot, &inverted(camera), setup),
        robot_inverted: rotation_misfit(&inverted(robot), camera, setup),
        length_ratio: length,
        refusal: check_conventions(robot, camera, setup).err(),
    })
}

/// The convention check: the stated reading (its misfit `stated`) against the camera or robot
/// poses inverted.
fn check_readings(
    robot: &[Isometry3<f64>],
    camera: &[Isometry3<f64>],
    setup: Setup,
    stated: Option<f64>,
) -> Result<()> {
    let Some(stated) = stated else { return Ok(()) };
    if stated < MISFIT_FLOOR {
        return Ok(());
    }
    let inverted = |v: &[Isometry3<f64>]| v.iter().map(|t| t.inverse()).collect::<Vec<_>>();
    // Inverting one side fits exactly when inverting the other does (the second reading then
    // finds the target's pose instead of X), so the two are one finding; inverting both sides
    // cannot be detected at all (it is again consistent, with X and the target's pose swapped).
    let camera_inverted = rotation_misfit(robot, &inverted(camera), setup);
    let robot_inverted = rotation_misfit(&inverted(robot), camera, setup);
    let Some(best) = camera_inverted.into_iter().chain(robot_inverted).reduce(f64::min) else { return Ok(()) };
    if best * CONVENTION_MARGIN < stated {
        let other_setup = match setup {
            Setup::EyeInHand => Setup::EyeToHand,
            Setup::EyeToHand => Setup::EyeInHand,
        };
        return Err(Error::invalid(
            Location::whole("camera_poses"),
            format!(
                "the poses do not fit the stated convention ({}: base_T_flange and camera_T_target): the best X \
                 leaves {:.3} deg of rotation misfit (median), but with the camera poses or the robot poses \
                 inverted it is {:.4} deg",
                setup.as_str(),
                stated.to_degrees(),
                best.to_degrees()
            ),
            format!(
                "invert the camera poses if they are target_T_camera (OpenCV's solvePnP rvec/tvec is already \
                 camera_T_target), or the robot poses if they are flange_T_base, or pass setup=\"{}\" if the camera \
                 is {}",
                other_setup.as_str(),
                if other_setup == Setup::EyeInHand { "on the flange" } else { "fixed in the world" }
            ),
        ));
    }
    Ok(())
}

/// Rotation misfit (median, radians) below which the stated reading is accepted without looking
/// at others: 0.5 deg, well above the noise of usable calibration data.
const MISFIT_FLOOR: f64 = 0.5 * std::f64::consts::PI / 180.0;

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::motion::{motions_from_poses, PairSelection};
    use crate::rng::Rng;
    use crate::sim::exact_rig;

    #[test]
    fn the_sparse_pairs_are_those_of_their_definition() {
        for n in 0..200 {
            assert_eq!(sparse_pairs(n), sparse_pairs_by_definition(n), "n = {n}");
        }
    }

    #[test]
    fn the_median_rotation_residual_is_the_median_angle() {
        use crate::geometry::quat::angle_between;
        let mut rng = Rng::new(12);
        let x = rng.isometry(0.2);
        for count in [1, 2, 7, 20] {
            // Residuals from 1e-7 rad to a half turn.
            let motions: Vec<Motion> = (0..count)
                .map(|k| {
                    let a = rng.isometry(0.3);
                    let size = 10f64.powf(-7.0 + 7.0 * rng.uniform()).min(3.0);
                    let error = Isometry3::rotation(rng.normal_vector(1.0).normalize() * size);
                    Motion { a, b: x.inverse() * a * x * error, from: k, to: k + 1 }
                })
                .collect();
            let mut angles: Vec<f64> = motions
                .iter()
                .map(|m| {
                    angle_between((m.a.rotation * x.rotation).quaternion(), (x.rotation * m.b.rotation).quaternion())
                })
                .collect();
            angles.sort_by(f64::total_cmp);
            let expected = angles[count / 2];
            let got = median_rotation_residual(&motions, &x).unwrap();
            assert!((got - expected).abs() <= 1e-9 + 1e-9 * expected, "{count}: {got} against {expected}");
        }
    }

    #[test]
    fn every_pair_index_finds_each_pair_in_the_all_pairs_order() {
        for n in 2..12 {
            for (k, &pair) in crate::motion::pair_indices(n, PairSelection::All).iter().enumerate() {
                assert_eq!(every_pair_index(n, pair), k, "n = {n}, pair {pair:?}");
            }
        }
    }

    #[test]
    fn the_check_reads_the_same_motions_from_every_pair_as_it_forms() {
        for n in [4, 5, 10, 17] {
            for setup in [Setup::EyeInHand, Setup::EyeToHand] {
                let rig = exact_rig(n as u64, n, setup);
                let (robot, camera) = (&rig.base_t_flange, &rig.camera_t_target);
                let all = motions_from_poses(robot, camera, setup, PairSelection::All).unwrap();
                let formed = ConventionCheck::before_solving_with(robot, camera, setup, true, None).unwrap().unwrap();
                // Read from every pair, not formed again: the same motions.
                let read = motions_from_every_pair(&all, n, &sparse_pairs(n));
                assert_eq!(read.as_ref(), Some(&formed.motions), "n = {n}, {setup:?}");
                let checked =
                    ConventionCheck::before_solving_with(robot, camera, setup, true, Some(&all)).unwrap().unwrap();
                assert_eq!(formed.motions, checked.motions, "n = {n}, {setup:?}");
                // Motions in another layout (consecutive pairs) are not read as every pair.
                let consecutive = motions_from_poses(robot, camera, setup, PairSelection::Consecutive).unwrap();
                assert!(motions_from_every_pair(&consecutive, n, &sparse_pairs(n)).is_none());
                let other = ConventionCheck::before_solving_with(robot, camera, setup, true, Some(&consecutive));
                assert_eq!(formed.motions, other.unwrap().unwrap().motions);
            }
        }
    }

    #[test]
    fn the_along_axis_translation_is_the_screws_where_the_angle_is_comparable() {
        let mut rng = Rng::new(7);
        let (mut compared, mut skipped) = (0, 0);
        for k in 0..2000 {
            // Angles from 0 to 180 deg, so that both sides of both limits are drawn.
            let angle = std::f64::consts::PI * (k as f64 + 0.5) / 2000.0;
            let axis = rng.normal_vector(1.0).normalize();
            // Both signs of the quaternion (q and -q are one rotation; products of poses give either).
            let q = nalgebra::UnitQuaternion::from_scaled_axis(axis * angle);
            let q = if k % 2 == 0 { q } else { nalgebra::UnitQuaternion::new_unchecked(-q.into_inner()) };
            let t = Isometry3::from_parts(nalgebra::Translation3::from(rng.normal_vector(0.3)), q);
            let (theta, d) = angle_and_along_axis(&t);
            match comparable_along_axis(&t) {
                Some(got) => {
                    assert!(axis_comparable(theta), "angle {theta}");
                    assert!((got - d).abs() <= 1e-12 * (1.0 + d.abs()), "{got} against {d}");
                    compared += 1;
                }
                None => {
                    // Only angles within rounding of a limit may disagree with the screw's test.
                    let near_limit =
                        (theta - MIN_AXIS_ANGLE).abs().min((std::f64::consts::PI - MIN_AXIS_ANGLE - theta).abs());
                    assert!(!axis_comparable(theta) || near_limit < 1e-9, "angle {theta}");
                    skipped += 1;
                }
            }
        }
        assert!(compared > 1500 && skipped > 100, "{compared} compared, {skipped} skipped");
    }
}
