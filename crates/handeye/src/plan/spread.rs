//! The first poses, before X is determined: spread the robot's rotation axes.
//!
//! [`super::suggest`] needs an estimate of X and Y (and their covariance) to predict what a
//! candidate pose would add; with one or two poses recorded, or poses that rotate about one axis
//! only, there is none. What determines X then is the geometry of the robot motions alone: at
//! least two motions with different rotation axes (seed 001 sec. 4.1: their axes should be far
//! from parallel), and large rotations (the rotation's noise over its angle is what blurs the
//! axis). Both are in the scatter of the motions' quaternion vector parts,
//! `S = sum_ij v_ij v_ij^T` with `v_ij = sin(theta_ij / 2) a_ij` (the axis scaled by the half-angle
//! sine, over every pair of poses): its smallest eigenvalue grows only with rotations about every
//! axis. Candidates are chosen greedily, each maximising S's eigenvalues lexicographically from the
//! smallest: while S has a null direction (one motion, or motions about one axis) the next
//! eigenvalue decides, so the first pick from a single recorded pose is the largest rotation.

use crate::error::{Error, Location, Result};
use crate::motion::Setup;
use nalgebra::{Isometry3, Matrix3, SymmetricEigen, UnitQuaternion, Vector3};

/// `sin^2(theta / 2)` below which a candidate counts as turned as a pose already chosen or
/// recorded (theta about 2e-6 rad): it is passed over.
const SAME_ORIENTATION: f64 = 1e-12;

/// What [`suggest_spread`] picks, best first.
#[derive(Debug, Clone, PartialEq)]
pub struct SpreadSuggestion {
    /// Indices into the candidates, best first.
    pub indices: Vec<usize>,
    /// The eigenvalues of the axis scatter S, ascending, after each suggested pose is added.
    pub spread: Vec<[f64; 3]>,
}

/// The robot motion's rotation between two recorded poses as A of `A X = X B`: `M_i^-1 M_j` with
/// `M = base_T_flange` eye-in-hand and its inverse eye-to-hand.
fn motion_rotation(a: &Isometry3<f64>, b: &Isometry3<f64>, setup: Setup) -> UnitQuaternion<f64> {
    match setup {
        Setup::EyeInHand => a.rotation.inverse() * b.rotation,
        Setup::EyeToHand => a.rotation * b.rotation.inverse(),
    }
}

/// `v v^T` for `v = sin(theta / 2) a`, the motion's quaternion vector part (its sign cancels).
fn axis_term(a: &Isometry3<f64>, b: &Isometry3<f64>, setup: Setup) -> Matrix3<f64> {
    let v: Vector3<f64> = motion_rotation(a, b, setup).imag();
    v * v.transpose()
}

/// The eigenvalues of a symmetric 3 x 3 matrix, ascending.
fn ascending_eigenvalues(s: &Matrix3<f64>) -> [f64; 3] {
    let mut e: [f64; 3] = SymmetricEigen::new(*s).eigenvalues.into();
    e.sort_by(f64::total_cmp);
    e
}

/// Whether `a` beats `b` lexicographically from the smallest eigenvalue, differences within
/// `tolerance` counting as ties (rounding must not pick among equally good candidates).
fn spreads_more(a: &[f64; 3], b: &[f64; 3], tolerance: f64) -> bool {
    for (x, y) in a.iter().zip(b) {
        if *x > y + tolerance {
            return true;
        }
        if *x < y - tolerance {
            return false;
        }
    }
    false
}

/// Picks `k` of `candidates` (robot poses `base_T_flange`) greedily by the spread of the robot's
/// rotation axes over the `recorded` robot poses and those chosen before (module documentation);
/// `allowed[j] = false` leaves candidate j out. Ties go to the lower index.
///
/// Errors: [`Error::InvalidInput`] for `k = 0`, no recorded pose (the spread is of motions from
/// where the robot is), fewer usable candidates than `k` (candidates turned as a pose so far are
/// passed over), or a length of `allowed` other than the candidates'.
pub fn suggest_spread(
    recorded: &[Isometry3<f64>],
    setup: Setup,
    candidates: &[Isometry3<f64>],
    k: usize,
    allowed: Option<&[bool]>,
) -> Result<SpreadSuggestion> {
    super::check_request(k, candidates.len(), allowed)?;
    if recorded.is_empty() {
        return Err(Error::invalid(
            Location::whole("robot_poses"),
            "is empty: the poses to suggest are motions from the ones recorded",
            "record one pose first (where the robot is now, with the target in view)",
        ));
    }
    // The bindings check the poses; a caller of the crate may not have (a NaN would win every comparison's tie).
    for (name, poses) in [("robot_poses", recorded), ("candidates", candidates)] {
        if let Some(k) = poses
            .iter()
            .position(|p| !(p.translation.vector.iter().chain(p.rotation.coords.iter()).all(|v| v.is_finite())))
        {
            return Err(Error::invalid(
                Location::at(name, k),
                "contains NaN or infinity",
                "pass finite rigid transforms (4x4 base_T_flange)",
            ));
        }
    }
    let mut usable: Vec<bool> = (0..candidates.len()).map(|j| allowed.is_none_or(|m| m[j])).collect();
    let count = usable.iter().filter(|&&u| u).count();
    if count < k {
        return Err(Error::invalid(
            Location::whole("candidates"),
            format!("{count} of the {} candidates are usable, fewer than k = {k}", candidates.len()),
            "give more candidate poses (e.g. from candidate_poses), or ask for fewer",
        ));
    }
    let mut poses: Vec<Isometry3<f64>> = recorded.to_vec();
    let mut scatter = Matrix3::zeros();
    for (i, a) in poses.iter().enumerate() {
        for b in &poses[i + 1..] {
            scatter += axis_term(a, b, setup);
        }
    }
    let mut out = SpreadSuggestion { indices: Vec::with_capacity(k), spread: Vec::with_capacity(k) };
    for _ in 0..k {
        // Each candidate adds its motions to every pose so far.
        let mut best: Option<(usize, [f64; 3], Matrix3<f64>)> = None;
        for (j, c) in candidates.iter().enumerate().filter(|(j, _)| usable[*j]) {
            let terms: Vec<Matrix3<f64>> = poses.iter().map(|p| axis_term(p, c, setup)).collect();
            // A candidate turned as a pose already there would count that pose's motions twice.
            if terms.iter().any(|t| t.trace() < SAME_ORIENTATION) {
                continue;
            }
            let s = terms.iter().fold(scatter, |s, t| s + t);
            let e = ascending_eigenvalues(&s);
            // Relative to S's size: the eigenvalues are sums of squared half-angle sines (at most one each).
            let tolerance = 1e-9 * s.trace().max(1e-12);
            if best.as_ref().is_none_or(|(_, b, _)| spreads_more(&e, b, tolerance)) {
                best = Some((j, e, s));
            }
        }
        let Some((j, e, s)) = best else {
            return Err(Error::invalid(
                Location::whole("candidates"),
                format!(
                    "only {} of them turn the robot otherwise than the poses so far, fewer than k = {k}",
                    out.indices.len()
                ),
                "give candidates that rotate the flange (e.g. from candidate_poses), or ask for fewer",
            ));
        };
        usable[j] = false;
        poses.push(candidates[j]);
        scatter = s;
        out.indices.push(j);
        out.spread.push(e);
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::geometry::rotation::so3_exp;
    use nalgebra::Translation3;

    fn turned(w: Vector3<f64>) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(0.4, 0.0, 0.3), so3_exp(&w))
    }

    #[test]
    fn from_one_pose_the_largest_rotation_then_another_axis() {
        for setup in [Setup::EyeInHand, Setup::EyeToHand] {
            let start = [turned(Vector3::zeros())];
            let candidates = [
                turned(Vector3::new(0.2, 0.0, 0.0)),
                turned(Vector3::new(0.6, 0.0, 0.0)),
                turned(Vector3::new(0.0, 0.5, 0.0)),
                turned(Vector3::new(0.5, 0.0, 0.0)),
            ];
            let s = suggest_spread(&start, setup, &candidates, 2, None).unwrap();
            // One motion: the largest half-angle sine wins; then the one rotating about another axis.
            assert_eq!(s.indices, vec![1, 2], "{setup:?}");
            assert!(s.spread[0][0].abs() < 1e-15 && s.spread[0][1].abs() < 1e-15);
            assert!(s.spread[1][0] > 1e-3, "{:?}", s.spread);
        }
    }

    #[test]
    fn the_greedy_choice_maximises_the_smallest_eigenvalue_once_three_axes_can_be_spread() {
        let recorded = [turned(Vector3::zeros()), turned(Vector3::new(0.5, 0.0, 0.0))];
        let candidates: Vec<_> = (0..40)
            .map(|i| turned(Vector3::new((i as f64 * 0.7).sin(), (i as f64 * 1.3).cos(), 0.1 * i as f64 % 0.7) * 0.6))
            .collect();
        let s = suggest_spread(&recorded, Setup::EyeInHand, &candidates, 1, None).unwrap();
        let smallest = |c: &Isometry3<f64>| {
            let mut m = axis_term(&recorded[0], &recorded[1], Setup::EyeInHand);
            m += axis_term(&recorded[0], c, Setup::EyeInHand) + axis_term(&recorded[1], c, Setup::EyeInHand);
            ascending_eigenvalues(&m)[0]
        };
        let best = (0..candidates.len()).max_by(|&a, &b| smallest(&candidates[a]).total_cmp(&smallest(&candidates[b])));
        assert_eq!(Some(s.indices[0]), best);
        assert!(smallest(&candidates[s.indices[0]]) > 1e-3);
    }

    #[test]
    fn a_candidate_turned_as_a_pose_so_far_is_passed_over() {
        let recorded = [turned(Vector3::zeros()), turned(Vector3::new(0.5, 0.0, 0.0))];
        // The recorded pose again would double its motion: the scatter's eigenvalues would grow.
        let candidates = [turned(Vector3::new(0.5, 0.0, 0.0)), turned(Vector3::new(0.0, 0.05, 0.0))];
        let s = suggest_spread(&recorded, Setup::EyeInHand, &candidates, 1, None).unwrap();
        assert_eq!(s.indices, vec![1]);
        assert!(suggest_spread(&recorded, Setup::EyeInHand, &candidates[..1], 1, None).is_err());
    }

    #[test]
    fn refuses_what_it_cannot_use() {
        let one = [turned(Vector3::zeros())];
        let cands = [turned(Vector3::new(0.3, 0.0, 0.0))];
        assert!(suggest_spread(&[], Setup::EyeInHand, &cands, 1, None).is_err());
        assert!(suggest_spread(&one, Setup::EyeInHand, &cands, 0, None).is_err());
        assert!(suggest_spread(&one, Setup::EyeInHand, &cands, 2, None).is_err());
        assert!(suggest_spread(&one, Setup::EyeInHand, &cands, 1, Some(&[false])).is_err());
        assert!(suggest_spread(&one, Setup::EyeInHand, &cands, 1, Some(&[true, true])).is_err());
        let mut bad = cands;
        bad[0].translation.vector.x = f64::NAN;
        assert!(matches!(suggest_spread(&one, Setup::EyeInHand, &bad, 1, None), Err(Error::InvalidInput { .. })));
        assert_eq!(suggest_spread(&one, Setup::EyeInHand, &cands, 1, Some(&[true])).unwrap().indices, vec![0]);
    }
}
