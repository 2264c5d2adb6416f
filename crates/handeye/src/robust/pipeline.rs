//! The robust calibration of seed 001: pre-selection of the movements by rotation angle, selection
//! of the best-rated movement pairs (sec. 4.1), RANSAC against bad robot poses (sec. 4.2), and the
//! final solve on what is left.
//!
//! RANSAC runs on the selected movements (well-conditioned samples, few movements to score); its
//! X and thresholds are then applied to *every* movement formed: a pose is an outlier when most of
//! its movements disagree (a bad robot pose spoils all the movements it takes part in, a good one
//! only those with bad partners). The final solve uses every movement between good poses
//! ([`Refit::Consensus`], the default, which on clean data is the plain solve on every movement),
//! or only the selected ones that agree with X ([`Refit::Selected`], seed 001's step 5).

use crate::error::{Error, Location, Result};
use crate::motion::Motion;
use crate::profile::stage;
use crate::residuals::within;
use crate::robust::ransac::{self, RansacOptions, SAMPLE_SIZE};
use crate::robust::sample;
use crate::robust::selection::{
    count_for_fraction, preselect, preselect_ranges, select_exhaustive, select_scalable, Selection, DEFAULT_MAX_ANGLE,
    DEFAULT_MIN_ANGLE,
};
use crate::solvers::{solve, Method, Solution, SolveOptions};
use std::borrow::Cow;

/// How many movement pairs the selection keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PairCount {
    /// This many pairs.
    Count(usize),
    /// This fraction of all pairs of candidate movements (seed 001 sec. 5 used 0.3 and 0.1).
    Fraction(f64),
}

/// Default number of pairs kept: seed 001's 10% of the candidate pairs (its ALF2 setting) ...
pub const DEFAULT_PAIR_FRACTION: f64 = 0.1;
/// ... but no more than this many pairs (ALF2's 10% were 1720 pairs). Without a cap the
/// fraction grows as the fourth power of the frames and selects nearly every movement.
pub const DEFAULT_MAX_PAIRS: usize = 1000;
/// Frames up to which the selection enumerates every pair, as seed 001 sec. 4.1 does (the paper
/// reports this is feasible to about 100 frames; above, [`select_scalable`] is used, which thins
/// the candidates by axis direction to at most as many as this many frames give, 990). The
/// switch is made on the candidate movements, whose pairs are what costs: exhaustive while there
/// are at most `n (n - 1) / 2` of them for `n` = this.
pub const DEFAULT_EXHAUSTIVE_FRAMES: usize = 45;
/// Camera rotation below which a movement's axis is too ill-defined to rate, radians (1 deg):
/// the relaxed pre-selection used when the default angle range leaves too few movements.
const RELAXED_MIN_ANGLE: f64 = std::f64::consts::PI / 180.0;
/// Largest `max_samples` accepted.
const MAX_SAMPLES: usize = 1_000_000;
/// Largest `exhaustive_frames` accepted (the exhaustive search is O(n^4)).
const MAX_EXHAUSTIVE_FRAMES: usize = 400;
/// Most pairs a selection may keep, whatever `pairs` and `max_pairs` say (about 24 MB).
const HARD_MAX_PAIRS: usize = 1_000_000;
/// Fewest candidate movements the requested angle range may leave before it is relaxed.
const MIN_CANDIDATES: usize = 6;
/// Passes of (final solve, re-judge the poses) after RANSAC.
const FINAL_PASSES: usize = 3;

/// Which movements the final solve uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refit {
    /// Every movement (of all those given) between two inlier poses: on data without outliers,
    /// the plain solve on every movement.
    Consensus,
    /// Only the selected movements consistent with RANSAC's X, between inlier poses
    /// (seed 001 sec. 4.2, step 5, on the movements of sec. 4.1).
    Selected,
}

impl Refit {
    /// The name used in the Python API.
    pub fn as_str(&self) -> &'static str {
        match self {
            Refit::Consensus => "consensus",
            Refit::Selected => "selected",
        }
    }
}

impl std::str::FromStr for Refit {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "consensus" => Ok(Refit::Consensus),
            "selected" => Ok(Refit::Selected),
            _ => Err(Error::invalid(
                Location::whole("refit"),
                format!("unknown refit {s:?}"),
                "use \"consensus\" (every consistent movement) or \"selected\" (the selected ones, as seed 001)",
            )),
        }
    }
}

/// Settings of [`calibrate_robust`].
#[derive(Debug, Clone, PartialEq)]
pub struct RobustOptions {
    /// Pre-selection: the camera rotation angle of a movement must lie in
    /// `[min_angle, max_angle]` radians (seed 001 sec. 5: 10-170 deg for ALF1, 15-165 deg for ALF2).
    pub min_angle: f64,
    /// See `min_angle`.
    pub max_angle: f64,
    /// How many pairs to select.
    pub pair_count: PairCount,
    /// Upper bound on the pairs selected whatever `pair_count` says (positive); `None`: no bound
    /// but the fixed memory bound of a million pairs.
    pub max_pairs: Option<usize>,
    /// Use the exhaustive search for up to this many frames (as candidate movements, see
    /// [`DEFAULT_EXHAUSTIVE_FRAMES`]), the scalable one above.
    pub exhaustive_frames: usize,
    /// Run RANSAC (seed 001 sec. 4.2); without it the selected movements are solved directly.
    pub ransac: bool,
    /// RANSAC settings (its seed also seeds the scalable selection's subsampling).
    pub ransac_options: RansacOptions,
    /// Which movements the final solve uses (after RANSAC; without it, the selected ones).
    pub refit: Refit,
    /// Most movements to form from absolute poses ([`crate::calibrate()`]): every pair while
    /// `n (n - 1) / 2` fit, else a sample stratified by time with at least
    /// [`sample::MIN_PARTNERS`] partners per pose ([`sample`]); `None`: every pair, whatever the
    /// length (quadratic in time and memory).
    pub max_motions: Option<usize>,
    /// Refuse when the poses set aside agree on another X ([`check_rival`]). Off where the
    /// camera's errors accumulate along the path ([`crate::refine::drift`]): a late stretch of a
    /// drifting path agrees on its own X, and the steps judge the poses instead.
    pub rival_check: bool,
}

impl Default for RobustOptions {
    fn default() -> Self {
        Self {
            min_angle: DEFAULT_MIN_ANGLE,
            max_angle: DEFAULT_MAX_ANGLE,
            pair_count: PairCount::Fraction(DEFAULT_PAIR_FRACTION),
            max_pairs: Some(DEFAULT_MAX_PAIRS),
            exhaustive_frames: DEFAULT_EXHAUSTIVE_FRAMES,
            ransac: true,
            ransac_options: RansacOptions::default(),
            refit: Refit::Consensus,
            max_motions: Some(sample::DEFAULT_MAX_MOTIONS),
            rival_check: true,
        }
    }
}

impl RobustOptions {
    /// Checks the settings, naming the one that is wrong.
    pub fn validate(&self) -> Result<()> {
        let angle_ok = |a: f64| a.is_finite() && (0.0..=std::f64::consts::PI).contains(&a);
        if !angle_ok(self.min_angle) || !angle_ok(self.max_angle) || self.min_angle > self.max_angle {
            return Err(Error::invalid(
                Location::whole("min_angle, max_angle"),
                format!(
                    "the pre-selection range [{:.3}, {:.3}] deg is not a range within [0, 180] deg",
                    self.min_angle.to_degrees(),
                    self.max_angle.to_degrees()
                ),
                "give 0 <= min <= max <= 180 deg (seed 001 used 10 and 170)",
            ));
        }
        match self.pair_count {
            PairCount::Count(0) => {
                return Err(Error::invalid(
                    Location::whole("pair_count"),
                    "selects 0 movement pairs",
                    "give a positive number of pairs or a fraction in (0, 1]",
                ))
            }
            PairCount::Fraction(f) if !(f.is_finite() && f > 0.0 && f <= 1.0) => {
                return Err(Error::invalid(
                    Location::whole("pair_count"),
                    format!("the fraction {f} is not in (0, 1]"),
                    "give a fraction in (0, 1] (seed 001 used 0.3 and 0.1) or a number of pairs",
                ))
            }
            _ => {}
        }
        let o = &self.ransac_options;
        if !(o.probability.is_finite() && o.probability > 0.0 && o.probability < 1.0) {
            return Err(Error::invalid(
                Location::whole("ransac_options.probability"),
                format!("{} is not in (0, 1)", o.probability),
                "give the probability of drawing one clean sample, e.g. 0.99",
            ));
        }
        if !(o.initial_outlier_rate.is_finite() && (0.0..1.0).contains(&o.initial_outlier_rate)) {
            return Err(Error::invalid(
                Location::whole("ransac_options.initial_outlier_rate"),
                format!("{} is not in [0, 1)", o.initial_outlier_rate),
                "give the outlier rate assumed before a consensus is found, e.g. 0.5",
            ));
        }
        if o.max_samples == 0 || o.max_samples > MAX_SAMPLES {
            return Err(Error::invalid(
                Location::whole("ransac_options.max_samples"),
                format!("is {}", o.max_samples),
                format!("allow 1 to {MAX_SAMPLES} samples (the default is {})", RansacOptions::default().max_samples),
            ));
        }
        if self.exhaustive_frames > MAX_EXHAUSTIVE_FRAMES {
            return Err(Error::invalid(
                Location::whole("exhaustive_frames"),
                format!("is {}", self.exhaustive_frames),
                format!(
                    "use at most {MAX_EXHAUSTIVE_FRAMES}: the exhaustive search costs the fourth power of the frames"
                ),
            ));
        }
        if self.max_motions == Some(0) {
            return Err(Error::invalid(
                Location::whole("max_motions"),
                "is 0",
                format!(
                    "give a positive number of movements (the default is {}), or None for every pair",
                    sample::DEFAULT_MAX_MOTIONS
                ),
            ));
        }
        if self.max_pairs == Some(0) {
            return Err(Error::invalid(
                Location::whole("max_pairs"),
                "is 0",
                format!(
                    "give a positive bound on the pairs (the default is {DEFAULT_MAX_PAIRS}), or None for no bound"
                ),
            ));
        }
        o.check_thresholds("ransac_options.")
    }
}

/// What the robust pipeline did; indices are into the movements the pipeline was given.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustReport {
    /// Movements given (formed from the poses: every pair, or the sample of `partners`).
    pub formed: usize,
    /// Partners each pose drew when the movements are a sample ([`sample`], set by
    /// [`crate::calibrate()`]); `None` when they are every pair (or were given directly).
    pub partners: Option<usize>,
    /// Movements left after the pre-selection.
    pub candidates: usize,
    /// The angle range of the pre-selection actually used, radians (widened to
    /// `[min(1 deg, requested), 180 deg]` when the requested one kept under a quarter of the
    /// rotating movements, or RANSAC failed on it; `note` says so).
    pub angle_range: (f64, f64),
    /// Whether the exhaustive search (rather than the scalable one) selected the pairs.
    pub exhaustive: bool,
    /// The selection: its `motions` are the movements RANSAC and the final solve work on.
    pub selection: Selection,
    /// The RANSAC run on the selected movements, if RANSAC was asked for (its masks and
    /// residuals are per selected movement, before the final solve).
    pub ransac: Option<ransac::RansacResult>,
    /// Which movements the final solve used.
    pub refit: Refit,
    /// Per movement given: consistent with the final X under the RANSAC thresholds (all true
    /// without RANSAC).
    pub motion_inliers: Vec<bool>,
    /// Per pose (`0..=max pose index`): not an outlier by the majority rule of
    /// [`ransac::pose_mask`] over every movement given, for the final X (all true without RANSAC).
    pub pose_inliers: Vec<bool>,
    /// Movements the final solve used.
    pub used: usize,
    /// What the pipeline had to do differently from its settings, if anything.
    pub note: Option<String>,
}

/// The robust pipeline on the movements `motions` (typically all pairs of the poses): returns
/// the final solution of `inner` and the report.
pub fn calibrate_robust(
    motions: &[Motion],
    inner: Method,
    solve_options: &SolveOptions,
    options: &RobustOptions,
) -> Result<(Solution, RobustReport)> {
    options.validate()?;
    if inner.is_robot_world() || inner == Method::AndreffScale {
        return Err(Error::invalid(
            Location::whole("inner_method"),
            format!("{inner} cannot be the inner solver of the robust pipeline"),
            "RANSAC compares A X with X B per movement: choose an A X = X B method with metric camera \
             translations, e.g. daniilidis, zhang or park_martin",
        ));
    }
    // Widening never drops what the requested range kept.
    let relaxed = (RELAXED_MIN_ANGLE.min(options.min_angle), std::f64::consts::PI);
    let mut angle_range = (options.min_angle, options.max_angle);
    let [mut candidates, widened] = preselect_ranges(motions, [angle_range, relaxed]);
    let rotating = widened.len();
    let mut notes: Vec<String> = Vec::new();
    if candidates.len() < MIN_CANDIDATES.max(rotating / 4) && rotating > candidates.len() {
        // The range suits a continuous recording; for data whose movements mostly lie outside it
        // (e.g. half turns) it would discard what determines X.
        notes.push(format!(
            "the angle range kept {} of {rotating} rotating movements; widened to {:.0}-180 deg",
            candidates.len(),
            relaxed.0.to_degrees()
        ));
        angle_range = relaxed;
        candidates = widened;
    }
    if candidates.len() < SAMPLE_SIZE {
        return Err(Error::DegenerateMotion {
            reason: format!(
                "only {} of the {} movements rotate the camera by more than 1 deg; record poses that \
                 rotate the camera about at least two different axes",
                candidates.len(),
                motions.len()
            ),
        });
    }
    let (mut selection, mut exhaustive) = stage("selection", || select(motions, &candidates, options));
    let mut selected: Vec<Motion> = selection.motions.iter().map(|&k| motions[k]).collect();

    if !options.ransac {
        let solution = solve(inner, &selected, solve_options)?;
        let used = selected.len();
        let report = RobustReport {
            refit: Refit::Selected,
            used,
            note: join(&notes),
            ..nothing_rejected(motions, candidates.len(), angle_range, exhaustive, selection)
        };
        return Ok((solution, report));
    }

    let mut found =
        stage("ransac", || ransac::ransac_keeping(&selected, inner, &options.ransac_options, MIN_KEPT_POSES));
    if found.as_ref().is_err_and(|e| !matches!(e, Error::Internal { .. })) && angle_range != relaxed {
        // The angle range left movements too alike for RANSAC (e.g. only half turns beyond it):
        // widen it once.
        notes.push(format!(
            "RANSAC failed on the requested angle range; widened to {:.0}-180 deg",
            relaxed.0.to_degrees()
        ));
        angle_range = relaxed;
        candidates = preselect(motions, angle_range.0, angle_range.1);
        (selection, exhaustive) = stage("selection", || select(motions, &candidates, options));
        selected = selection.motions.iter().map(|&k| motions[k]).collect();
        found = stage("ransac", || ransac::ransac_keeping(&selected, inner, &options.ransac_options, MIN_KEPT_POSES));
    }
    // What to return when RANSAC's verdict cannot be used: the plain solve on every movement,
    // nothing rejected, and why.
    let fallback =
        |reason: String, mut notes: Vec<String>, selection: Selection, ransac: Option<ransac::RansacResult>| {
            let solution = solve(inner, motions, solve_options)?;
            notes.push(format!("{reason}; solved on every movement without rejecting any"));
            let report = RobustReport {
                ransac,
                note: join(&notes),
                ..nothing_rejected(motions, candidates.len(), angle_range, exhaustive, selection)
            };
            Ok((solution, report))
        };
    let found = match found {
        Ok(found) => found,
        // No consensus among the selected movements is no evidence of bad poses.
        Err(Error::DegenerateMotion { reason }) => {
            return fallback(format!("RANSAC could not run ({reason})"), notes, selection, None)
        }
        Err(Error::InsufficientData { got, .. }) => {
            return fallback(format!("RANSAC had only {got} selected movements"), notes, selection, None)
        }
        Err(e) => return Err(e),
    };
    let (rot, trans) = (found.rotation_threshold, found.translation_threshold);
    // RANSAC's X judges every movement and, through them, every pose; the final solve on the
    // movements between good poses may change that judgement, so the two alternate until the
    // good poses stay the same (a few passes).
    let mut solution = Solution::closed_form(found.x);
    let mut used = found.inlier_count();
    let mut refit = Refit::Selected; // until a final solve succeeds, RANSAC's own refit stands
    let mut motion_inliers = within(motions, &found.x, rot, trans);
    let mut pose_inliers = ransac::pose_verdict(motions, &motion_inliers);
    if let Some(reason) = incredible(&pose_inliers) {
        return fallback(format!("RANSAC's verdict {reason}"), notes, selection, Some(found));
    }
    for _ in 0..FINAL_PASSES {
        let good = |p: usize| pose_inliers.get(p).copied().unwrap_or(true);
        let between_good = |k: usize| good(motions[k].from) && good(motions[k].to);
        let chosen: Cow<[Motion]> = match options.refit {
            // Every pose good: every movement, solved where it lies (no copy).
            Refit::Consensus if pose_inliers.iter().all(|&ok| ok) => Cow::Borrowed(motions),
            // A pose judged good vouches for all its movements with good partners: rejecting
            // single movements between good poses would only cut the noise's tail (and the
            // largest, most telling motions with it). For motions given directly the pose mask
            // is the movement mask.
            Refit::Consensus => {
                let mut chosen = Vec::with_capacity(motions.len());
                chosen.extend((0..motions.len()).filter(|&k| between_good(k)).map(|k| motions[k]));
                Cow::Owned(chosen)
            }
            Refit::Selected => Cow::Owned(
                selection
                    .motions
                    .iter()
                    .filter(|&&k| motion_inliers[k] && between_good(k))
                    .map(|&k| motions[k])
                    .collect(),
            ),
        };
        let next = if chosen.len() >= SAMPLE_SIZE {
            solve(inner, &chosen, solve_options)
        } else {
            Err(Error::DegenerateMotion { reason: format!("{} consistent movements", chosen.len()) })
        };
        // Should the consistent set be too small or degenerate, the last good solve stands.
        let next = match next {
            Ok(next) => next,
            // A bug is not a verdict on the data: never fall back on it.
            Err(e @ Error::Internal { .. }) => return Err(e),
            Err(e) => {
                notes.push(format!("the final solve failed ({e}); the last estimate stands"));
                break;
            }
        };
        solution = next;
        used = chosen.len();
        refit = options.refit;
        motion_inliers = within(motions, &solution.x, rot, trans);
        let next_poses = ransac::pose_verdict(motions, &motion_inliers);
        if next_poses == pose_inliers {
            break;
        }
        pose_inliers = next_poses;
    }
    if let Some(reason) = incredible(&pose_inliers) {
        return fallback(format!("the final solve's verdict {reason}"), notes, selection, Some(found));
    }
    stage("ransac", || check_rival(motions, &pose_inliers, &solution.x, (rot, trans), inner, options))?;
    let report = RobustReport {
        note: join(&notes),
        formed: motions.len(),
        partners: None,
        candidates: candidates.len(),
        angle_range,
        exhaustive,
        refit,
        motion_inliers,
        pose_inliers,
        used,
        selection,
        ransac: Some(found),
    };
    Ok((solution, report))
}

/// Refuses when the poses set aside agree among themselves on another X more tightly than the
/// kept poses agree on theirs: two groups of poses that each describe a rig, and the larger (the
/// one kept) is the looser. KinHEC's planar flips do that: the mirrored board poses are roughly
/// consistent with X turned by 180 deg (within about 20 deg), and once they outnumber the good
/// poses (60% bad) they can win the consensus. The data cannot say which group is the rig, so
/// answering would be confidently wrong half the time. Only with automatic thresholds (given
/// ones judge both groups alike) and at least [`MIN_KEPT_POSES`] poses set aside.
fn check_rival(
    motions: &[Motion],
    pose_inliers: &[bool],
    x: &nalgebra::Isometry3<f64>,
    (rot, trans): (f64, f64),
    inner: Method,
    options: &RobustOptions,
) -> Result<()> {
    let o = &options.ransac_options;
    let out = |p: usize| !pose_inliers.get(p).copied().unwrap_or(true);
    let rejected = (0..pose_inliers.len()).filter(|&p| out(p)).count();
    if !options.rival_check
        || o.rotation_threshold.is_some()
        || o.translation_threshold.is_some()
        || rejected < MIN_KEPT_POSES
    {
        return Ok(());
    }
    let among: Vec<Motion> = motions.iter().filter(|m| m.from != m.to && out(m.from) && out(m.to)).copied().collect();
    // An evenly strided share of them is enough to find a rival group (every pose keeps about
    // the same share of its movements), and keeps the check cheap on long recordings.
    let stride = among.len().div_ceil(RIVAL_MOTIONS).max(1);
    let among: Vec<Motion> = among.into_iter().step_by(stride).collect();
    let Ok(other) = ransac::ransac_keeping(&among, inner, o, MIN_KEPT_POSES) else { return Ok(()) };
    let verdict = ransac::pose_verdict(&among, &other.motion_inliers);
    let agreeing = (0..verdict.len()).filter(|&p| out(p) && verdict[p]).count();
    let tighter = other.rotation_threshold * RIVAL_TIGHTER < rot && other.translation_threshold * RIVAL_TIGHTER < trans;
    let apart = (x.inverse() * other.x).rotation.angle() > rot.max(other.rotation_threshold);
    if agreeing >= MIN_KEPT_POSES && tighter && apart {
        let kept = pose_inliers.len() - rejected;
        return Err(Error::DegenerateMotion {
            reason: format!(
                "{RIVAL_REFUSAL}: {kept} poses agree within {:.2} deg / {:.1} mm, \
                 {agreeing} of the other {rejected} within {:.2} deg / {:.1} mm on an X {:.1} deg away; check the \
                 camera poses for mirrored (planar-ambiguity) board detections and the robot poses for a change of \
                 tool or mounting, and remove the wrong group",
                rot.to_degrees(),
                trans * 1e3,
                other.rotation_threshold.to_degrees(),
                other.translation_threshold * 1e3,
                (x.inverse() * other.x).rotation.angle().to_degrees()
            ),
        });
    }
    Ok(())
}

/// How [`check_rival`]'s refusal begins (the calibration reads it: a drifting path trips it).
pub const RIVAL_REFUSAL: &str = "two groups of poses describe two different X";

/// Most movements among the poses set aside that [`check_rival`] runs RANSAC on.
const RIVAL_MOTIONS: usize = 2000;
/// How much tighter (both thresholds) the group set aside must agree than the kept one for
/// [`check_rival`] to refuse.
const RIVAL_TIGHTER: f64 = 2.0;

/// A report that rejects nothing: every movement and pose an inlier, the final solve on every
/// movement (`refit` consensus, `used` all), no RANSAC, no note.
fn nothing_rejected(
    motions: &[Motion],
    candidates: usize,
    angle_range: (f64, f64),
    exhaustive: bool,
    selection: Selection,
) -> RobustReport {
    RobustReport {
        formed: motions.len(),
        partners: None,
        candidates,
        angle_range,
        exhaustive,
        refit: Refit::Consensus,
        motion_inliers: vec![true; motions.len()],
        pose_inliers: vec![true; pose_count(motions)],
        used: motions.len(),
        selection,
        ransac: None,
        note: None,
    }
}

/// The notes as one sentence list, or `None`.
fn join(notes: &[String]) -> Option<String> {
    (!notes.is_empty()).then(|| notes.join("; "))
}

/// Fewest poses a verdict may keep when it rejects any: below, the noise cannot be told from
/// bad poses (the refinement would have under 24 degrees of freedom to estimate it from, and
/// small clean recordings lost poses to the tail of their noise).
pub const MIN_KEPT_POSES: usize = 6;

/// Why a pose verdict cannot be believed, if it cannot: only with enough poses left to know what
/// agreement looks like. (The verdict of [`ransac::pose_verdict`] keeps poses that agree with one
/// another, so it may reject most of them: at 60% bad poses it should.)
fn incredible(pose_inliers: &[bool]) -> Option<String> {
    let (kept, n) = (pose_inliers.iter().filter(|&&ok| ok).count(), pose_inliers.len());
    if kept < n && kept < MIN_KEPT_POSES {
        Some(format!("would keep {kept} of {n} poses, too few (under {MIN_KEPT_POSES}) to tell bad poses from noise"))
    } else {
        None
    }
}

/// The pair selection on `candidates`, and whether it was the exhaustive one.
fn select(motions: &[Motion], candidates: &[usize], options: &RobustOptions) -> (Selection, bool) {
    let mut count = match options.pair_count {
        PairCount::Count(c) => c,
        PairCount::Fraction(f) => count_for_fraction(candidates.len(), f),
    };
    if let Some(bound) = options.max_pairs {
        count = count.min(bound);
    }
    count = count.min(HARD_MAX_PAIRS);
    let frames = options.exhaustive_frames;
    if candidates.len() <= frames.saturating_mul(frames.saturating_sub(1)) / 2 {
        (select_exhaustive(motions, candidates, count), true)
    } else {
        (select_scalable(motions, candidates, count, options.ransac_options.seed), false)
    }
}

fn pose_count(motions: &[Motion]) -> usize {
    // As `ransac::pose_mask` counts them.
    ransac::pose_mask(motions, &vec![true; motions.len()]).len()
}
