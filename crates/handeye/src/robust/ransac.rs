//! RANSAC over relative movements (seed 001 sec. 4.2).
//!
//! Samples of `e = 2` movements (the minimum for hand-eye calibration) are solved with an inner
//! solver; every movement is checked against the sample's X by the disagreement between the robot
//! motion mapped through X and the camera motion (`A X` against `X B`, rotation angle and
//! translation distance, [`crate::residuals::motion_residuals`]); the largest consistent set is
//! kept and X re-computed from all of it (seed 001 sec. 4.2, steps 1-5). The number of samples is
//! `m = log(1 - P) / log(1 - (1 - eps)^e)` from `P = 1 - (1 - (1 - eps)^e)^m`, with the outlier
//! rate `eps` re-estimated from the largest consensus as it grows.

use crate::error::{Error, Result};
use crate::motion::Motion;
use crate::residuals::{motion_residuals, Residuals};
use crate::robust::selection::camera_axis;
use crate::sim::Rng;
use crate::solvers::{length_scale, solve, Method, SolveOptions};
use nalgebra::Isometry3;

/// Sample size `e` (seed 001 sec. 4.2: two movements, the minimum for hand-eye calibration).
pub const SAMPLE_SIZE: usize = 2;
/// Samples whose camera axes have `|a_1 . a_2|` above this are degenerate and skipped.
pub const DEGENERATE_AXIS_DOT: f64 = 0.99;
/// `k` of the automatic thresholds `max(k * 1.4826 * scale, floor)`.
pub const THRESHOLD_K: f64 = 3.0;
/// Quantile of the residuals that stands for the inliers' median in the automatic thresholds
/// (see [`RansacOptions`]): it stays an inlier residual for movement outlier rates up to `1 - 2q`.
pub const THRESHOLD_QUANTILE: f64 = 0.2;
/// Floor of the automatic rotation threshold, radians.
pub const ROTATION_FLOOR: f64 = 1e-6;
/// Floor of the automatic translation threshold, as a fraction of the data's length scale (the
/// mean robot translation).
pub const TRANSLATION_FLOOR: f64 = 1e-6;
/// Outlier rate assumed for the samples that fix the automatic thresholds: at least this many
/// samples are drawn before any consensus is counted, `m = log(1-P) / log(1 - (1-0.75)^2)` (71
/// for `P = 0.99`).
pub const SCALE_OUTLIER_RATE: f64 = 0.75;
/// Consensus refinement passes after the refit (re-threshold with the refit X, refit again).
const REFINE_PASSES: usize = 3;

/// Keeps `mask` as the best consensus if it has more inliers; returns whether it did.
fn keep_if_larger(mask: Vec<bool>, best_mask: &mut Vec<bool>, best_count: &mut usize) -> bool {
    let count = mask.iter().filter(|&&b| b).count();
    if count > *best_count {
        *best_count = count;
        *best_mask = mask;
        return true;
    }
    false
}

/// Settings of [`ransac`] (seed 001 sec. 4.2).
#[derive(Debug, Clone, PartialEq)]
pub struct RansacOptions {
    /// `P`: the probability that at least one sample is outlier-free (0.99, as in seed 001).
    pub probability: f64,
    /// The outlier rate `eps` assumed before any consensus is found (0.5); it is replaced by
    /// `1 - best_inliers / total` as the consensus grows.
    pub initial_outlier_rate: f64,
    /// Cap on the samples solved (2000); degenerate draws count towards a cap of 10x this.
    pub max_samples: usize,
    /// Rotation threshold (radians) on the angle between `A X` and `X B`. Zero, negative, NaN or
    /// infinite (the default, 0) means derive it from the data: among the sample solutions, the one with the
    /// smallest product of the [`THRESHOLD_QUANTILE`] quantiles of the rotation and translation
    /// residuals (a least-quantile fit, unit-free) is taken as an inlier fit, and the threshold
    /// is `max(k * 1.4826 * q_rot, ROTATION_FLOOR)` with `k` = [`THRESHOLD_K`], its quantile
    /// residual standing for the MAD-like robust scale of the inliers. An all-motions fit is not
    /// used for this: with pose outliers most movements can be outliers (40% bad poses spoil 64%
    /// of the movements), which would inflate its residuals.
    pub rotation_threshold: f64,
    /// Translation threshold (the data's units) on `|t(A X) - t(X B)|`; zero/negative/NaN means
    /// derive it like the rotation threshold, with floor `TRANSLATION_FLOOR x` the mean robot
    /// translation.
    pub translation_threshold: f64,
    /// Seed of the sampling ([`crate::sim::Rng`]); the same seed gives the same result.
    pub seed: u64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self {
            probability: 0.99,
            initial_outlier_rate: 0.5,
            max_samples: 2000,
            rotation_threshold: 0.0,
            translation_threshold: 0.0,
            seed: 0,
        }
    }
}

/// What [`ransac`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct RansacResult {
    /// X re-computed by the inner solver from all movements of the largest consensus set
    /// (seed 001 sec. 4.2, step 5), after the consensus refinement.
    pub x: Isometry3<f64>,
    /// Per movement: whether it is consistent with `x` (under both thresholds).
    pub motion_inliers: Vec<bool>,
    /// Per absolute pose `0..=max(from, to)`: false when a strict majority of the movements the
    /// pose takes part in (through [`Motion::from`] / [`Motion::to`]) are outliers; true otherwise,
    /// including poses that take part in none. With all-pairs movements a bad pose spoils all of
    /// its movements and a good one only those with bad partners, so this identifies the bad
    /// poses while fewer than half of the poses are bad. For motions given directly
    /// (`from == to == k`) it equals the movement mask.
    pub pose_inliers: Vec<bool>,
    /// Samples drawn and solved (degenerate or failed draws not counted).
    pub samples: usize,
    /// Samples the adaptive formula asked for at the end (before the cap).
    pub samples_required: usize,
    /// The rotation threshold used, radians.
    pub rotation_threshold: f64,
    /// The translation threshold used, the data's units.
    pub translation_threshold: f64,
    /// Residuals of every movement for `x`.
    pub residuals: Residuals,
}

impl RansacResult {
    /// Number of inlier movements.
    pub fn inlier_count(&self) -> usize {
        self.motion_inliers.iter().filter(|&&b| b).count()
    }
}

/// `m = log(1 - P) / log(1 - (1 - eps)^e)` (seed 001 sec. 4.2), rounded up; `usize::MAX` when
/// no sample can be expected to be clean.
pub fn required_samples(probability: f64, outlier_rate: f64, sample_size: usize) -> usize {
    let p = probability.clamp(0.0, 1.0 - 1e-12);
    let clean = (1.0 - outlier_rate.clamp(0.0, 1.0)).powi(sample_size as i32);
    if p <= 0.0 {
        return 1;
    }
    if clean >= 1.0 {
        return 1;
    }
    if clean <= 0.0 {
        return usize::MAX;
    }
    let m = (1.0 - p).ln() / (1.0 - clean).ln();
    if m.is_finite() {
        (m.ceil().max(1.0)) as usize
    } else {
        usize::MAX
    }
}

fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    let k = ((v.len() as f64 * q).floor() as usize).min(v.len() - 1);
    let (_, x, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    *x
}

fn consensus(r: &Residuals, rot: f64, trans: f64) -> Vec<bool> {
    r.rotation.iter().zip(&r.translation).map(|(a, t)| *a <= rot && *t <= trans).collect()
}

fn subset(motions: &[Motion], mask: &[bool]) -> Vec<Motion> {
    motions.iter().zip(mask).filter(|(_, &b)| b).map(|(m, _)| *m).collect()
}

/// Pose mask from a movement mask: see [`RansacResult::pose_inliers`].
pub fn pose_mask(motions: &[Motion], motion_inliers: &[bool]) -> Vec<bool> {
    let n = motions.iter().map(|m| m.from.max(m.to) + 1).max().unwrap_or(0);
    let mut total = vec![0usize; n];
    let mut bad = vec![0usize; n];
    for (m, &ok) in motions.iter().zip(motion_inliers) {
        let poses: &[usize] = if m.from == m.to { &[m.from][..] } else { &[m.from, m.to][..] };
        for &p in poses {
            total[p] += 1;
            if !ok {
                bad[p] += 1;
            }
        }
    }
    total.iter().zip(&bad).map(|(&t, &b)| 2 * b <= t).collect()
}

/// RANSAC hand-eye calibration (seed 001 sec. 4.2) with `inner` as the solver of the samples and
/// of the final refit. Deterministic for `options.seed`.
///
/// Errors: [`Error::InsufficientData`] for fewer than two movements; [`Error::DegenerateMotion`]
/// when no non-degenerate sample could be solved or no consensus of two movements was found.
pub fn ransac(motions: &[Motion], inner: Method, options: &RansacOptions) -> Result<RansacResult> {
    let n = motions.len();
    if n < SAMPLE_SIZE {
        return Err(Error::InsufficientData {
            need: SAMPLE_SIZE,
            got: n,
            what: "movements for RANSAC".into(),
            remedy: "record more poses; RANSAC samples two movements at a time (seed 001 sec. 4.2)".into(),
        });
    }
    let axes: Vec<_> = motions.iter().map(camera_axis).collect();
    let solve_options = SolveOptions { keep_trace: false, ..SolveOptions::default() };
    let given = |t: f64| t.is_finite() && t > 0.0;
    let auto_rot = !given(options.rotation_threshold);
    let auto_trans = !given(options.translation_threshold);
    let automatic = auto_rot || auto_trans;
    let length = length_scale(motions);

    let mut rng = Rng::new(options.seed);
    let max_draws = options.max_samples.saturating_mul(10).max(1);
    let scale_samples =
        if automatic { required_samples(options.probability, SCALE_OUTLIER_RATE, SAMPLE_SIZE) } else { 0 };
    let mut hypotheses: Vec<(Isometry3<f64>, Residuals)> = Vec::new();
    let mut draws = 0usize;

    // Draws one non-degenerate sample and solves it.
    let draw = |rng: &mut Rng, draws: &mut usize| -> Option<(Isometry3<f64>, Residuals)> {
        while *draws < max_draws {
            *draws += 1;
            let i = (rng.next_u64() % n as u64) as usize;
            let mut j = (rng.next_u64() % (n as u64 - 1)) as usize;
            if j >= i {
                j += 1;
            }
            let (Some(ai), Some(aj)) = (axes[i], axes[j]) else { continue };
            if ai.dot(&aj).abs() > DEGENERATE_AXIS_DOT {
                continue;
            }
            if let Ok(sol) = solve(inner, &[motions[i], motions[j]], &solve_options) {
                let r = motion_residuals(motions, &sol.x);
                if r.rotation.iter().chain(&r.translation).all(|v| v.is_finite()) {
                    return Some((sol.x, r));
                }
            }
        }
        None
    };

    // Phase 1 (automatic thresholds only): least-quantile fit among the first samples.
    while hypotheses.len() < scale_samples.min(options.max_samples) {
        match draw(&mut rng, &mut draws) {
            Some(h) => hypotheses.push(h),
            None => break,
        }
    }
    let (rot_thr, trans_thr) = if automatic {
        let best = hypotheses.iter().min_by(|x, y| {
            let score = |r: &Residuals| {
                quantile(&r.rotation, THRESHOLD_QUANTILE).max(ROTATION_FLOOR)
                    * quantile(&r.translation, THRESHOLD_QUANTILE).max(TRANSLATION_FLOOR * length)
            };
            score(&x.1).total_cmp(&score(&y.1))
        });
        let Some((_, r)) = best else {
            return Err(Error::DegenerateMotion {
                reason: format!(
                    "no pair of the {n} movements with non-parallel camera axes (|a.b| <= {DEGENERATE_AXIS_DOT}) \
                     could be solved; record rotations about different axes"
                ),
            });
        };
        let rot = (THRESHOLD_K * 1.4826 * quantile(&r.rotation, THRESHOLD_QUANTILE)).max(ROTATION_FLOOR);
        let trans =
            (THRESHOLD_K * 1.4826 * quantile(&r.translation, THRESHOLD_QUANTILE)).max(TRANSLATION_FLOOR * length);
        (
            if auto_rot { rot } else { options.rotation_threshold },
            if auto_trans { trans } else { options.translation_threshold },
        )
    } else {
        (options.rotation_threshold, options.translation_threshold)
    };

    // Phase 2: consensus over the hypotheses so far and new ones, adaptively many.
    let mut best_mask: Vec<bool> = Vec::new();
    let mut best_count = 0usize;
    let mut required = required_samples(options.probability, options.initial_outlier_rate, SAMPLE_SIZE);
    let mut samples = 0usize;
    let mut pending = hypotheses.into_iter();
    loop {
        if samples >= required.min(options.max_samples) && samples > 0 {
            break;
        }
        let h = match pending.next() {
            Some(h) => Some(h),
            None if samples < required.min(options.max_samples) => draw(&mut rng, &mut draws),
            None => None,
        };
        let Some((_, r)) = h else { break };
        samples += 1;
        if keep_if_larger(consensus(&r, rot_thr, trans_thr), &mut best_mask, &mut best_count) {
            let eps = 1.0 - best_count as f64 / n as f64;
            required = required_samples(options.probability, eps, SAMPLE_SIZE);
        }
    }
    // Hypotheses of phase 1 beyond the adaptive count were already paid for: count them too.
    for (_, r) in pending {
        samples += 1;
        keep_if_larger(consensus(&r, rot_thr, trans_thr), &mut best_mask, &mut best_count);
    }
    if best_count < SAMPLE_SIZE {
        return Err(Error::DegenerateMotion {
            reason: format!(
                "RANSAC found no consensus of two or more movements among {n} after {samples} samples \
                 (rotation threshold {rot_thr:.3e} rad, translation threshold {trans_thr:.3e}); check that robot \
                 and camera poses belong together, or set the thresholds explicitly"
            ),
        });
    }

    // Step 5: refit on the consensus, then re-threshold with the refit X while it changes.
    let mut x = solve(inner, &subset(motions, &best_mask), &solve_options)?.x;
    let mut mask = best_mask;
    let mut residuals = motion_residuals(motions, &x);
    for _ in 0..REFINE_PASSES {
        let next = consensus(&residuals, rot_thr, trans_thr);
        if next == mask || next.iter().filter(|&&b| b).count() < SAMPLE_SIZE {
            break;
        }
        match solve(inner, &subset(motions, &next), &solve_options) {
            Ok(sol) => {
                x = sol.x;
                mask = next;
                residuals = motion_residuals(motions, &x);
            }
            Err(_) => break,
        }
    }
    let mask = consensus(&residuals, rot_thr, trans_thr);
    Ok(RansacResult {
        x,
        pose_inliers: pose_mask(motions, &mask),
        motion_inliers: mask,
        samples,
        samples_required: required,
        rotation_threshold: rot_thr,
        translation_threshold: trans_thr,
        residuals,
    })
}
