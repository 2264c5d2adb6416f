//! RANSAC over relative movements (seed 001 sec. 4.2).
//!
//! Samples of `e = 2` movements (the minimum for hand-eye calibration) are solved in closed form
//! ([`crate::robust::minimal`]; the consensus is solved again with the inner solver); every
//! movement is checked against the sample's X by the disagreement between the robot motion
//! mapped through X and the camera motion (`A X` against `X B`, rotation angle and
//! translation distance, [`crate::residuals::motion_residuals`]); the largest consistent set is
//! kept and X re-computed from all of it (seed 001 sec. 4.2, steps 1-5). The number of samples is
//! `m = log(1 - P) / log(1 - (1 - eps)^e)` from `P = 1 - (1 - (1 - eps)^e)^m`, with the outlier
//! rate `eps` re-estimated from the largest consensus as it grows. Where the movements form no
//! more distinct samples than the first draws would take, every sample is solved once instead
//! (an exhaustive search, the same answer for every seed).

use crate::error::{Error, Location, Result};
use crate::motion::Motion;
use crate::residuals::{motion_residuals, wxyz, QuotientForm, Residuals};
use crate::rng::Rng;
use crate::robust::minimal::{solve_two, Prepared};
use crate::robust::selection::camera_axis;
use crate::solvers::{length_scale, solve, Method, SolveOptions};
use nalgebra::{Isometry3, Matrix3};

/// Sample size `e` (seed 001 sec. 4.2: two movements, the minimum for hand-eye calibration).
pub const SAMPLE_SIZE: usize = 2;
/// Samples whose camera axes have `|a_1 . a_2|` above this are degenerate and skipped.
pub const DEGENERATE_AXIS_DOT: f64 = 0.99;
/// `k` of the automatic thresholds `max(k * q, floor)` (`q` the residual quantile below).
pub const THRESHOLD_K: f64 = 3.5;
/// Quantile of the residuals that stands for the inliers' median in the automatic thresholds
/// (see [`RansacOptions`]): it stays an inlier residual for movement outlier rates up to `1 - 2q`.
pub const THRESHOLD_QUANTILE: f64 = 0.2;
/// A second, lower quantile for the least-quantile fit of phase 1, used when the usual one lies
/// among the outliers ([`QUANTILE_AGREEMENT`]): it must stay below the share of inlier movements,
/// which is the square of the share of good poses (16% with 60% bad poses, under the usual 20%)...
pub const FIT_QUANTILE: f64 = 0.1;
/// ... and its `k` is [`THRESHOLD_K`] scaled so that both give the same threshold for residual
/// magnitudes of 3-D Gaussian noise: `3.5 q_chi3(0.2) / q_chi3(0.1) = 3.5 * 1.0026 / 0.7644`.
pub const FIT_K: f64 = 4.59;
/// The phase-1 thresholds of [`THRESHOLD_QUANTILE`] stand unless they exceed those of
/// [`FIT_QUANTILE`] by more than this factor (heavy-tailed inlier residuals give up to about 1.5).
pub const QUANTILE_AGREEMENT: f64 = 2.0;
/// Floor of the automatic rotation threshold, radians.
pub const ROTATION_FLOOR: f64 = 1e-6;
/// Floor of the automatic translation threshold, as a fraction of the data's length scale (the
/// mean robot translation).
pub const TRANSLATION_FLOOR: f64 = 1e-6;
/// Outlier rate assumed for the samples that fix the automatic thresholds: at least this many
/// samples are drawn before any consensus is counted, `m = log(1-P) / log(1 - (1-0.75)^2)` (71
/// for `P = 0.99`).
pub const SCALE_OUTLIER_RATE: f64 = 0.84;
/// The outlier rate the first samples must survive: [`SCALE_OUTLIER_RATE`], or less where the
/// movements join few poses and a consensus of fewer than `min_good_poses` poses is of no use
/// (the pipeline then solves on every movement, [`crate::robust::pipeline::MIN_KEPT_POSES`]):
/// among `P` poses at least `K = min_good_poses` are good in any consensus that counts, and at
/// least `K (K - 1) / (P (P - 1))` of the movements between them agree: 1/3 for 6 of 10 poses
/// (39 samples for P = 0.99 instead of 178), above 0.16 up to 14 poses. Movements given
/// directly (each its own pose) keep the general rate.
fn scale_outlier_rate(motions: &[Motion], min_good_poses: Option<usize>) -> f64 {
    let Some(k) = min_good_poses else { return SCALE_OUTLIER_RATE };
    let mut poses: Vec<usize> = motions.iter().filter(|m| m.from != m.to).flat_map(|m| [m.from, m.to]).collect();
    poses.sort_unstable();
    poses.dedup();
    if poses.len() < k.max(SAMPLE_SIZE) || motions.iter().any(|m| m.from == m.to) {
        return SCALE_OUTLIER_RATE;
    }
    let (p, k) = (poses.len() as f64, k as f64);
    SCALE_OUTLIER_RATE.min(1.0 - k * (k - 1.0) / (p * (p - 1.0)))
}

/// Most distinct samples [`ransac`] solves all of (every hypothesis is held at once): above, it
/// draws them at random whatever the settings ask for.
pub const MAX_EXHAUSTIVE: usize = 2000;
/// Hard cap on the draws (degenerate ones included) of one RANSAC run.
pub const MAX_DRAWS: usize = 10_000_000;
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
    /// Rotation threshold (radians) on the angle between `A X` and `X B`; `None` (the default)
    /// derives it from the data (a given threshold must be positive and finite: the pipeline's
    /// `validate` and `ransac` itself refuse others): among the sample solutions, the one with the
    /// smallest product of the [`THRESHOLD_QUANTILE`] quantiles of the rotation and translation
    /// residuals (a least-quantile fit, unit-free) is taken as an inlier fit, and the threshold
    /// is `max(k * q_rot, ROTATION_FLOOR)` with `k` = [`THRESHOLD_K`] (for residual magnitudes of
    /// 3-D Gaussian noise the 20% quantile is about one sigma per axis, so about 3.5 sigma), and
    /// it is re-derived from the consensus refit and only tightened. An all-motions fit is not
    /// used for this: with pose outliers most movements can be outliers (40% bad poses spoil 64%
    /// of the movements), which would inflate its residuals.
    pub rotation_threshold: Option<f64>,
    /// Translation threshold (the data's units) on `|t(A X) - t(X B)|`; `None` derives it like
    /// the rotation threshold, with floor `TRANSLATION_FLOOR x` the mean robot
    /// translation.
    pub translation_threshold: Option<f64>,
    /// Seed of the sampling ([`crate::rng::Rng`]); the same seed gives the same result.
    pub seed: u64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self {
            probability: 0.99,
            initial_outlier_rate: 0.5,
            max_samples: 2000,
            rotation_threshold: None,
            translation_threshold: None,
            seed: 0,
        }
    }
}

impl RansacOptions {
    /// Refuses a given threshold that is not a positive finite number, naming it as
    /// `{prefix}rotation_threshold` or `{prefix}translation_threshold`.
    pub(crate) fn check_thresholds(&self, prefix: &str) -> Result<()> {
        for (name, threshold) in
            [("rotation_threshold", self.rotation_threshold), ("translation_threshold", self.translation_threshold)]
        {
            if let Some(t) = threshold.filter(|t| !(t.is_finite() && *t > 0.0)) {
                return Err(Error::invalid(
                    Location::whole(&format!("{prefix}{name}")),
                    format!("{t} is not a positive finite number"),
                    "give a positive threshold, or None to derive it from the data",
                ));
            }
        }
        Ok(())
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

/// The `q` quantile of `values`, from an evenly strided subsample of at most
/// [`QUANTILE_SAMPLE`] of them (a threshold needs two digits, not every residual).
pub(crate) fn quantile(values: &[f64], q: f64) -> f64 {
    two_quantiles(values, q, q, &mut Vec::new()).0
}

/// [`quantile`] at `high` and at `low <= high` from one selection, in `buffer` (reused).
fn two_quantiles(values: &[f64], high: f64, low: f64, buffer: &mut Vec<u64>) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let stride = values.len().div_ceil(QUANTILE_SAMPLE);
    buffer.clear();
    // Selected as integers ordered as `f64::total_cmp` orders the values: a plain integer
    // comparison instead of a comparison closure per step (the hypotheses' quantiles are most of
    // RANSAC's cost on a few hundred movements).
    buffer.extend(values.iter().step_by(stride).map(|&v| total_order_key(v)));
    let at = |q: f64, len: usize| ((len as f64 * q).floor() as usize).min(len - 1);
    let (k_high, k_low) = (at(high, buffer.len()), at(low, buffer.len()));
    let (below, &mut h, _) = buffer.select_nth_unstable(k_high);
    // Everything below the high quantile's slot is at most it, so the low one is among them.
    let l = if k_low < k_high { *below.select_nth_unstable(k_low).1 } else { h };
    (from_total_order_key(h), from_total_order_key(l))
}

/// Whether [`quantile`]`(values, q)` could be at most `bound` (to rounding: it is not above
/// `bound` by more than a relative 1e-12): at least `k + 1` of the values it selects from are,
/// `k` its rank. A count instead of a selection.
fn quantile_at_most(values: &[f64], q: f64, bound: f64) -> bool {
    if values.is_empty() {
        return true;
    }
    let stride = values.len().div_ceil(QUANTILE_SAMPLE);
    let len = values.len().div_ceil(stride);
    let k = ((len as f64 * q).floor() as usize).min(len - 1);
    let bound = bound * (1.0 + 1e-12);
    values.iter().step_by(stride).filter(|&&v| v <= bound).count() > k
}

/// An integer whose order is `f64::total_cmp`'s order of the values: the sign bit set for
/// positive values, every bit flipped for negative ones.
fn total_order_key(v: f64) -> u64 {
    let bits = v.to_bits();
    if bits >> 63 == 0 {
        bits | (1 << 63)
    } else {
        !bits
    }
}

/// The value of a [`total_order_key`].
fn from_total_order_key(key: u64) -> f64 {
    f64::from_bits(if key >> 63 == 1 { key & !(1 << 63) } else { !key })
}

/// Most movements a RANSAC hypothesis is rated on before the winner is chosen (see [`ransac`]).
pub const PROBE_MOTIONS: usize = 256;

/// Largest number of residuals the automatic thresholds' quantiles are taken from.
const QUANTILE_SAMPLE: usize = 1024;

/// Per movement: within both thresholds (radians, the data's units).
pub(crate) fn consensus(r: &Residuals, rot: f64, trans: f64) -> Vec<bool> {
    r.rotation.iter().zip(&r.translation).map(|(a, t)| *a <= rot && *t <= trans).collect()
}

/// [`consensus`] on scores, for thresholds given as an angle (radians) and a distance.
fn consensus_scores(s: &Scores, rot: f64, trans: f64) -> Vec<bool> {
    let (rot, trans) = (rotation_score(rot), trans * trans);
    s.rotation.iter().zip(&s.translation).map(|(a, t)| *a <= rot && *t <= trans).collect()
}

fn subset(motions: &[Motion], mask: &[bool]) -> Vec<Motion> {
    // Sized first: growing a vector of movements by doubling copies each of them about twice.
    let mut out = Vec::with_capacity(mask.iter().filter(|&&b| b).count());
    out.extend(motions.iter().zip(mask).filter(|(_, &b)| b).map(|(m, _)| *m));
    out
}

/// The movements in the form the consensus test needs, for scoring many hypotheses fast.
///
/// Per hypothesis X and movement it computes `sin^2(theta / 2)` of the angle between `A X` and
/// `X B` (the squared vector part of their quotient quaternion) and the squared translation
/// distance `|(R_A - I) t_X + t_A - R_X t_B|^2`: monotone in the residuals of
/// [`motion_residuals`], so thresholds and quantiles carry over, without the `atan2` and square
/// root per movement.
struct Scorer {
    packed: Vec<Packed>,
}

/// One movement as plain numbers: `q_A`, `q_B` (w, x, y, z), `R_A - I` (row-major), `t_A`, `t_B`.
#[derive(Clone, Copy)]
struct Packed {
    qa: [f64; 4],
    qb: [f64; 4],
    ra_minus_i: [f64; 9],
    ta: [f64; 3],
    tb: [f64; 3],
}

/// Squared scores of one hypothesis (see [`Scorer`]).
#[derive(Debug, Clone, Default)]
struct Scores {
    rotation: Vec<f64>,
    translation: Vec<f64>,
}

impl Scorer {
    fn new(motions: &[Motion]) -> Self {
        let packed = motions
            .iter()
            .map(|m| {
                let r = m.a.rotation.to_rotation_matrix().into_inner() - Matrix3::identity();
                Packed {
                    qa: wxyz(m.a.rotation.quaternion()),
                    qb: wxyz(m.b.rotation.quaternion()),
                    ra_minus_i: [
                        r[(0, 0)],
                        r[(0, 1)],
                        r[(0, 2)],
                        r[(1, 0)],
                        r[(1, 1)],
                        r[(1, 2)],
                        r[(2, 0)],
                        r[(2, 1)],
                        r[(2, 2)],
                    ],
                    ta: m.a.translation.vector.into(),
                    tb: m.b.translation.vector.into(),
                }
            })
            .collect();
        Self { packed }
    }

    fn score(&self, x: &Isometry3<f64>) -> Scores {
        // The cosine c of half the angle between A X and X B; 1 - c^2 = sin^2(theta / 2).
        let form = QuotientForm::new(x.rotation.quaternion());
        let rx = x.rotation.to_rotation_matrix().into_inner();
        let rx: [[f64; 3]; 3] = std::array::from_fn(|row| std::array::from_fn(|col| rx[(row, col)]));
        let t = [x.translation.vector.x, x.translation.vector.y, x.translation.vector.z];
        let n = self.packed.len();
        let mut out = Scores { rotation: vec![0.0; n], translation: vec![0.0; n] };
        // Written out over fixed-size arrays so that the loop compiles to straight-line arithmetic.
        for ((p, rot), trans) in self.packed.iter().zip(&mut out.rotation).zip(&mut out.translation) {
            let c = form.cosine(&p.qa, &p.qb);
            *rot = (1.0 - c * c).max(0.0);
            // t(A X) - t(X B) = (R_A - I) t_X + t_A - R_X t_B.
            let r = &p.ra_minus_i;
            let mut e2 = 0.0;
            for (row, rx_row) in rx.iter().enumerate() {
                let e = r[3 * row] * t[0] + r[3 * row + 1] * t[1] + r[3 * row + 2] * t[2] + p.ta[row]
                    - (rx_row[0] * p.tb[0] + rx_row[1] * p.tb[1] + rx_row[2] * p.tb[2]);
                e2 += e * e;
            }
            *trans = e2;
        }
        out
    }
}

/// `sin^2(theta / 2)` for an angle in radians (clamped to `[0, pi]`): the rotation score of an
/// angle.
fn rotation_score(theta: f64) -> f64 {
    (0.5 * theta.clamp(0.0, std::f64::consts::PI)).sin().powi(2)
}

/// The angle in radians of a rotation score.
fn score_angle(score: f64) -> f64 {
    2.0 * score.clamp(0.0, 1.0).sqrt().asin()
}

/// Pose mask from a movement mask: see [`RansacResult::pose_inliers`].
pub fn pose_mask(motions: &[Motion], motion_inliers: &[bool]) -> Vec<bool> {
    let n = pose_slots(motions);
    let mut total = vec![0usize; n];
    let mut bad = vec![0usize; n];
    for (m, &ok) in motions.iter().zip(motion_inliers) {
        let poses: &[usize] = if m.from == m.to { &[m.from][..] } else { &[m.from, m.to][..] };
        for &p in poses.iter().filter(|&&p| p < n) {
            total[p] += 1;
            if !ok {
                bad[p] += 1;
            }
        }
    }
    total.iter().zip(&bad).map(|(&t, &b)| 2 * b <= t).collect()
}

/// How many poses [`pose_mask`] and [`pose_verdict`] judge: `0..=max(from, to)`. Pose indices
/// come from at most twice as many poses as there are movements; larger ones (motions built by
/// hand) are left out rather than allocated for.
fn pose_slots(motions: &[Motion]) -> usize {
    let limit = motions.len().saturating_mul(2).saturating_add(2);
    motions.iter().map(|m| m.from.max(m.to).saturating_add(1)).max().unwrap_or(0).min(limit)
}

/// Per absolute pose: the poses that agree with one another (see [`RansacResult::pose_inliers`]).
///
/// [`pose_mask`]'s majority over *all* of a pose's movements tells a good pose only while good
/// poses are the majority: at 50% bad poses a good one disagrees with half of its partners and
/// loses. The verdict here counts only the partners judged good, and iterates to a fixed point:
/// 1. start from the poses whose share of agreeing movements is at least half the largest share
///    (good poses agree with every good partner, so their shares are all near the good fraction;
///    a bad pose's movements agree only by accident);
/// 2. a pose is good when a majority of its movements with good partners (other than itself)
///    agree; repeat with the new good set until it stays the same (at most
///    [`VERDICT_PASSES`] passes).
///
/// The kept poses then agree with one another in the absolute chain: their `M_i X C_i` are one Y
/// within the thresholds, pairwise for a majority of each one's partners. Without bad poses this is
/// the majority rule among all poses. Poses that take part in no movement stay good; motions
/// given directly (`from == to == k`) keep their own verdict.
pub fn pose_verdict(motions: &[Motion], motion_inliers: &[bool]) -> Vec<bool> {
    let n = pose_slots(motions);
    let mut pairs: Vec<(usize, usize, bool)> = Vec::with_capacity(motions.len());
    pairs.extend(
        motions.iter().zip(motion_inliers).filter(|(m, _)| m.from < n && m.to < n).map(|(m, &ok)| (m.from, m.to, ok)),
    );
    // Step 1: shares of agreeing movements among all partners.
    let (mut agree, mut total) = (vec![0usize; n], vec![0usize; n]);
    for &(i, j, ok) in &pairs {
        let ends: &[usize] = if i == j { &[i][..] } else { &[i, j][..] };
        for &p in ends {
            total[p] += 1;
            agree[p] += usize::from(ok);
        }
    }
    let share = |p: usize| agree[p] as f64 / total[p] as f64;
    let top = (0..n).filter(|&p| total[p] > 0).map(share).fold(0.0, f64::max);
    if top <= 0.0 {
        // No movement agrees: nothing is consistent.
        return (0..n).map(|p| total[p] == 0).collect();
    }
    let mut good: Vec<bool> = (0..n).map(|p| total[p] == 0 || 2.0 * share(p) >= top).collect();
    // Step 2: the majority among good partners, to a fixed point.
    for _ in 0..VERDICT_PASSES {
        let (mut agree, mut total) = (vec![0usize; n], vec![0usize; n]);
        for &(i, j, ok) in &pairs {
            if i == j {
                total[i] += 1;
                agree[i] += usize::from(ok);
                continue;
            }
            if good[j] {
                total[i] += 1;
                agree[i] += usize::from(ok);
            }
            if good[i] {
                total[j] += 1;
                agree[j] += usize::from(ok);
            }
        }
        let next: Vec<bool> = (0..n).map(|p| if total[p] == 0 { good[p] } else { 2 * agree[p] > total[p] }).collect();
        if next == good {
            break;
        }
        good = next;
    }
    good
}

/// Most passes of [`pose_verdict`]'s fixed point (it settles in two or three).
pub const VERDICT_PASSES: usize = 10;

/// RANSAC hand-eye calibration (seed 001 sec. 4.2) with `inner` as the solver of the consensus
/// (the samples are solved in closed form, [`crate::robust::minimal`]). Deterministic for
/// `options.seed`.
///
/// Errors: [`Error::InvalidInput`] for a given threshold that is not positive and finite;
/// [`Error::InsufficientData`] for fewer than two movements; [`Error::DegenerateMotion`]
/// when no non-degenerate sample could be solved or no consensus of two movements was found.
pub fn ransac(motions: &[Motion], inner: Method, options: &RansacOptions) -> Result<RansacResult> {
    search(motions, inner, options, None)
}

/// [`ransac`] for a caller that uses no consensus of fewer than `min_good_poses` poses: the first
/// samples are as many as the worst outlier rate such a consensus allows needs
/// ([`scale_outlier_rate`]).
pub(crate) fn ransac_keeping(
    motions: &[Motion],
    inner: Method,
    options: &RansacOptions,
    min_good_poses: usize,
) -> Result<RansacResult> {
    search(motions, inner, options, Some(min_good_poses))
}

fn search(
    motions: &[Motion],
    inner: Method,
    options: &RansacOptions,
    min_good_poses: Option<usize>,
) -> Result<RansacResult> {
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
    let prepared: Vec<Option<Prepared>> = motions.iter().map(Prepared::new).collect();
    let solve_options = SolveOptions { keep_trace: false, ..SolveOptions::default() };
    options.check_thresholds("")?;
    let auto_rot = options.rotation_threshold.is_none();
    let auto_trans = options.translation_threshold.is_none();
    let automatic = auto_rot || auto_trans;
    let length = length_scale(motions);

    let mut rng = Rng::new(options.seed);
    // Degenerate draws cost O(1); the hard cap bounds the time whatever the settings.
    let max_draws = options.max_samples.saturating_mul(10).clamp(1, MAX_DRAWS);
    let scale_samples = if automatic {
        required_samples(options.probability, scale_outlier_rate(motions, min_good_poses), SAMPLE_SIZE)
    } else {
        0
    };
    let scorer = Scorer::new(motions);
    // Hypotheses are rated on an evenly strided probe of the movements (all of them up to
    // PROBE_MOTIONS): quantiles and consensus counts need a few hundred residuals, not thousands.
    // The winner's consensus is then counted on every movement.
    let stride = n.div_ceil(PROBE_MOTIONS);
    let strided;
    let probe = if stride > 1 {
        strided = Scorer::new(&motions.iter().step_by(stride).copied().collect::<Vec<_>>());
        &strided
    } else {
        &scorer
    };
    let probed = probe.packed.len();
    let mut hypotheses: Vec<(Isometry3<f64>, Scores)> = Vec::new();
    let mut draws = 0usize;

    // Solves the sample of movements i and j in closed form and scores it; `None` for a
    // degenerate sample (camera axes too close), one the two movements cannot solve, or
    // non-finite scores.
    let solve_sample = |i: usize, j: usize| -> Result<Option<(Isometry3<f64>, Scores)>> {
        let (Some(ai), Some(aj)) = (axes[i], axes[j]) else { return Ok(None) };
        if ai.dot(&aj).abs() > DEGENERATE_AXIS_DOT {
            return Ok(None);
        }
        let (Some(pi), Some(pj)) = (&prepared[i], &prepared[j]) else { return Ok(None) };
        let Some(x) = solve_two(pi, pj) else { return Ok(None) };
        let r = probe.score(&x);
        Ok(r.rotation.iter().chain(&r.translation).all(|v| v.is_finite()).then_some((x, r)))
    };
    // Draws samples until one is solved.
    let draw = |rng: &mut Rng, draws: &mut usize| -> Result<Option<(Isometry3<f64>, Scores)>> {
        while *draws < max_draws {
            *draws += 1;
            let i = (rng.next_u64() % n as u64) as usize;
            let mut j = (rng.next_u64() % (n as u64 - 1)) as usize;
            if j >= i {
                j += 1;
            }
            if let Some(h) = solve_sample(i, j)? {
                return Ok(Some(h));
            }
        }
        Ok(None)
    };

    // Where there are no more distinct samples than phase 1 (or phase 2's first count) would draw
    // at random, every one is solved once instead: the draws would repeat samples (178 draws
    // from the 45 of 10 movements) and still miss some; the search is then exhaustive, its
    // answer the best consensus of all samples, the same for every seed.
    let distinct = n.saturating_mul(n - 1) / 2;
    let first = required_samples(options.probability, options.initial_outlier_rate, SAMPLE_SIZE);
    let exhaustive = distinct <= scale_samples.max(first).min(options.max_samples).min(MAX_EXHAUSTIVE);
    if exhaustive {
        for i in 0..n {
            for j in i + 1..n {
                if let Some(h) = solve_sample(i, j)? {
                    hypotheses.push(h);
                }
            }
        }
    }
    // Phase 1 (automatic thresholds only): least-quantile fit among the first samples.
    while !exhaustive && hypotheses.len() < scale_samples.min(options.max_samples) {
        match draw(&mut rng, &mut draws)? {
            Some(h) => hypotheses.push(h),
            None => break,
        }
    }
    // The quantile and k the automatic thresholds come from (the lower pair where phase 1 found
    // the usual quantile among the outliers); the refit's re-derivation below uses the same.
    let mut fit_quantile = (THRESHOLD_QUANTILE, THRESHOLD_K);
    let (rot_thr, trans_thr) = if let (Some(rot), Some(trans)) =
        (options.rotation_threshold, options.translation_threshold)
    {
        (rot, trans)
    } else {
        // The least-quantile fit at quantile q, its thresholds k * (q_rot, q_trans).
        // Per hypothesis, the rotation and translation residuals at both quantiles. Quantiles of
        // the scores are the scores of the quantiles (both are monotone).
        let floor_t = TRANSLATION_FLOOR * length;
        let score = |(r, t): (f64, f64)| r.max(ROTATION_FLOOR) * t.max(floor_t);
        // Per quantile (usual, low): the least (rotation, translation) quantile pair so far and
        // its score, the first of equal ones.
        let mut best: [Option<((f64, f64), f64)>; 2] = [None, None];
        let mut buffer = Vec::new();
        for (_, r) in &hypotheses {
            let (rot_usual, rot_low) = two_quantiles(&r.rotation, THRESHOLD_QUANTILE, FIT_QUANTILE, &mut buffer);
            let rots = [score_angle(rot_usual), score_angle(rot_low)];
            // The translation quantiles (a selection each) only where they could give a lower
            // score: below the bound, a count of the residuals tells (most samples are far off).
            let could = |which: usize, q: f64| {
                best[which].is_none_or(|(_, least)| {
                    let bound = least / rots[which].max(ROTATION_FLOOR);
                    bound >= floor_t && quantile_at_most(&r.translation, q, bound * bound)
                })
            };
            if !could(0, THRESHOLD_QUANTILE) && !could(1, FIT_QUANTILE) {
                continue;
            }
            let (trans_usual, trans_low) = two_quantiles(&r.translation, THRESHOLD_QUANTILE, FIT_QUANTILE, &mut buffer);
            for (which, t) in [trans_usual, trans_low].into_iter().enumerate() {
                let pair = (rots[which], t.sqrt());
                if best[which].is_none_or(|(_, least)| score(pair) < least) {
                    best[which] = Some((pair, score(pair)));
                }
            }
        }
        let least =
            |which: usize, k: f64| best[which].map(|((r, t), _)| ((k * r).max(ROTATION_FLOOR), (k * t).max(floor_t)));
        let (Some(usual), Some(low)) = (least(0, THRESHOLD_K), least(1, FIT_K)) else {
            return Err(Error::DegenerateMotion {
                reason: format!(
                    "no pair of the {n} movements with non-parallel camera axes (|a.b| <= {DEGENERATE_AXIS_DOT}) \
                     could be solved; record rotations about different axes"
                ),
            });
        };
        // Where inliers are the majority both fits give about the same thresholds (exactly so for
        // 3-D Gaussian residuals); thresholds far above the low quantile's say that the usual
        // quantile lies among the outliers (fewer than 20% of the movements agree).
        let outvoted = usual.0 > QUANTILE_AGREEMENT * low.0 || usual.1 > QUANTILE_AGREEMENT * low.1;
        let (rot, trans) = if outvoted { low } else { usual };
        if outvoted {
            fit_quantile = (FIT_QUANTILE, FIT_K);
        }
        (options.rotation_threshold.unwrap_or(rot), options.translation_threshold.unwrap_or(trans))
    };

    // Phase 2: consensus over the hypotheses so far and new ones, adaptively many.
    let mut best_mask: Vec<bool> = Vec::new();
    let mut best_count = 0usize;
    let mut best_x = None;
    let mut required = first;
    let mut samples = 0usize;
    let mut pending = hypotheses.into_iter();
    loop {
        if samples >= required.min(options.max_samples) && samples > 0 {
            break;
        }
        let h = match pending.next() {
            Some(h) => Some(h),
            None if !exhaustive && samples < required.min(options.max_samples) => draw(&mut rng, &mut draws)?,
            None => None,
        };
        let Some((x, r)) = h else { break };
        samples += 1;
        if keep_if_larger(consensus_scores(&r, rot_thr, trans_thr), &mut best_mask, &mut best_count) {
            best_x = Some(x);
            let eps = 1.0 - best_count as f64 / probed as f64;
            required = required_samples(options.probability, eps, SAMPLE_SIZE);
        }
    }
    // Hypotheses of phase 1 beyond the adaptive count were already paid for: count them too.
    for (x, r) in pending {
        samples += 1;
        if keep_if_larger(consensus_scores(&r, rot_thr, trans_thr), &mut best_mask, &mut best_count) {
            best_x = Some(x);
        }
    }
    if let (Some(x), true) = (best_x, stride > 1) {
        // The probe's winner, its consensus among every movement.
        best_mask = consensus_scores(&scorer.score(&x), rot_thr, trans_thr);
        best_count = best_mask.iter().filter(|&&b| b).count();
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

    // Step 5: refit on the consensus, then re-threshold with the refit X while it changes. The
    // automatic thresholds came from a two-movement fit, whose own error inflates them; the refit
    // X (from many movements) measures the noise better, so they are re-derived the same way
    // from its residuals, and only ever tightened.
    let mut x = solve(inner, &subset(motions, &best_mask), &solve_options)?.x;
    let mut mask = best_mask;
    let mut scores = scorer.score(&x);
    let (mut rot_thr, mut trans_thr) = (rot_thr, trans_thr);
    let (q_refit, k_refit) = fit_quantile;
    for _ in 0..REFINE_PASSES {
        if auto_rot {
            let q = score_angle(quantile(&scores.rotation, q_refit));
            rot_thr = rot_thr.min((k_refit * q).max(ROTATION_FLOOR));
        }
        if auto_trans {
            let q = quantile(&scores.translation, q_refit).sqrt();
            trans_thr = trans_thr.min((k_refit * q).max(TRANSLATION_FLOOR * length));
        }
        let next = consensus_scores(&scores, rot_thr, trans_thr);
        if next == mask || next.iter().filter(|&&b| b).count() < SAMPLE_SIZE {
            break;
        }
        match solve(inner, &subset(motions, &next), &solve_options) {
            Ok(sol) => {
                x = sol.x;
                mask = next;
                scores = scorer.score(&x);
            }
            Err(e @ Error::Internal { .. }) => return Err(e),
            Err(_) => break,
        }
    }
    let residuals = motion_residuals(motions, &x);
    let mask = consensus(&residuals, rot_thr, trans_thr);
    Ok(RansacResult {
        x,
        pose_inliers: pose_verdict(motions, &mask),
        motion_inliers: mask,
        samples,
        // An exhaustive search asked for no more than there were.
        samples_required: if exhaustive { required.min(distinct) } else { required },
        rotation_threshold: rot_thr,
        translation_threshold: trans_thr,
        residuals,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_integer_keys_order_values_as_total_cmp_and_give_them_back() {
        let values =
            [3.5, -0.0, 0.0, -2.0, f64::INFINITY, f64::NEG_INFINITY, 1e-300, -1e-300, f64::NAN, 7.25, -f64::NAN];
        for a in values {
            assert_eq!(from_total_order_key(total_order_key(a)).to_bits(), a.to_bits());
            for b in values {
                assert_eq!(total_order_key(a).cmp(&total_order_key(b)), a.total_cmp(&b), "{a} {b}");
            }
        }
    }

    #[test]
    fn the_count_tells_what_the_quantile_is_at_most() {
        let mut rng = crate::rng::Rng::new(5);
        for n in [1, 7, 256, 1500, 5000] {
            let values: Vec<f64> = (0..n).map(|_| rng.uniform()).collect();
            for q in [0.1, 0.2, 0.9] {
                let exact = quantile(&values, q);
                for bound in [0.0, 0.05, 0.2, 0.5, exact, exact * (1.0 - 1e-9), 1.0] {
                    assert_eq!(quantile_at_most(&values, q, bound), exact <= bound * (1.0 + 1e-12), "{n} {q} {bound}");
                }
            }
        }
    }

    #[test]
    fn quantiles_are_the_order_statistics() {
        let values: Vec<f64> = (0..300).map(|k| ((k * 7919) % 300) as f64 * 0.5).collect();
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let (high, low) = two_quantiles(&values, 0.2, 0.1, &mut Vec::new());
        assert_eq!((high, low), (sorted[60], sorted[30]));
    }
}
