//! The sign of each motion's dual quaternion pair: `q` and `-q` are the same transform, but
//! `a x = x b` holds for one relative sign only. The scalar parts decide where they can (screw
//! congruence); near half turns the geometry of the rotation axes, and at last the fit of each
//! candidate sign set, decide (Daniilidis 1999 sec. 4; issue notes in docs/methods.md).

use crate::error::{Error, Result};
use crate::geometry::DualQuat;
use crate::motion::{signed_pair, Motion};
use nalgebra::{Isometry3, Matrix3};

/// Motion pairs with consistent signs.
pub(crate) struct SignedPairs {
    /// `(a, b)` per motion.
    pub pairs: Vec<(DualQuat, DualQuat)>,
    /// Whether the scalar parts could not decide the pair's sign.
    pub ambiguous: Vec<bool>,
}

/// Dual quaternions `(a, b)` of each motion with consistent signs; `length` is the data's length
/// scale ([`super::length_scale`]), used only to judge whether a translation is large enough to tell.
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
    // A single candidate needs no judging.
    let judged = flips.len() > 1;
    for flip in &flips {
        let mut pairs = signed.pairs.clone();
        for &k in flip {
            pairs[k].1 = pairs[k].1.neg();
        }
        if let Ok(t) = solve_signed(&pairs) {
            let x = estimate(&t)?;
            candidates.push((if judged { misfit(motions, &x, length) } else { 0.0 }, x, pairs, t));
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
