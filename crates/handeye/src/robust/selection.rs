//! Movement-pair selection for numerical stability (seed 001 sec. 4.1).
//!
//! Two relative movements are rated by the scalar product of their normalised *camera* rotation
//! axes, `s_ij,kl = |a_ij . a_kl|` (seed 001 eq. 10): 1 for parallel axes, 0 for orthogonal ones.
//! A set of movement pairs `M` is rated by `s_M = sum s_ij,kl` (eq. 11), minimised, as the paper
//! does, greedily: by taking the pairs with the lowest ratings. Movements with small rotations
//! have ill-defined axes and are removed first by a pre-selection on the rotation angle.
//!
//! [`select_exhaustive`] rates all pairs (O(m^2) for m candidate movements; O(n^4) in frames,
//! seed 001 sec. 4.1), [`select_scalable`] finds the same lowest-rated pairs without enumerating
//! all of them (branch and bound over axis buckets, with a cap on the movements per bucket for
//! very long recordings).

use crate::motion::Motion;
use crate::sim::Rng;
use crate::solvers::daniilidis::singular_values;
use nalgebra::Vector3;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Default lower bound of the camera rotation angle for pre-selection, radians: 10 deg, the
/// value of seed 001 sec. 5 for sequence ALF1 (ALF2 used 15 deg).
pub const DEFAULT_MIN_ANGLE: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// Default upper bound of the camera rotation angle for pre-selection, radians: 170 deg
/// (seed 001 sec. 5, ALF1; ALF2 used 165 deg).
pub const DEFAULT_MAX_ANGLE: f64 = 170.0 * std::f64::consts::PI / 180.0;
/// Number of fixed axis directions (on a hemisphere, a Fibonacci lattice) that
/// [`select_scalable`] buckets the camera axes into.
pub const SCALABLE_DIRECTIONS: usize = 128;
/// Default cap on the movements kept per axis bucket by [`select_scalable`]; buckets with more
/// members are subsampled (seeded). With it the pair enumeration is bounded by
/// `(SCALABLE_DIRECTIONS * cap)^2 / 2` whatever the number of frames.
pub const DEFAULT_BUCKET_CAP: usize = 64;

/// What a movement-pair selection chose (seed 001 sec. 4.1), and the conditioning it gives.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// Indices (into the motions given) of the movements used: the union of the selected pairs,
    /// without repetitions, in increasing order.
    pub motions: Vec<usize>,
    /// The selected movement pairs `(i, j, s_ij)` with `i < j` and `s_ij = |a_i . a_j|`
    /// (seed 001 eq. 10), lowest rating first.
    pub pairs: Vec<(usize, usize, f64)>,
    /// `sigma_1 / sigma_6` of the Daniilidis system (seed 001 eq. 9, sec. 4.1) on all candidate
    /// movements; `f64::INFINITY` if `sigma_6` is (numerically) zero or there are none.
    pub condition_before: f64,
    /// `sigma_1 / sigma_6` of the Daniilidis system on the selected movements.
    pub condition_after: f64,
}

impl Selection {
    /// The rating `s_M` of the selected set (seed 001 eq. 11).
    pub fn rating(&self) -> f64 {
        self.pairs.iter().map(|p| p.2).sum()
    }
}

/// Rotation angle of a motion's camera rotation `B`, radians in `[0, pi]`.
pub fn camera_angle(m: &Motion) -> f64 {
    m.b.rotation.angle()
}

/// Normalised camera rotation axis `a` of a motion (seed 001 sec. 4.1), `None` for a rotation
/// too small to have an axis.
pub fn camera_axis(m: &Motion) -> Option<Vector3<f64>> {
    m.b.rotation.axis().map(|a| a.into_inner()).filter(|a| a.iter().all(|v| v.is_finite()))
}

/// The rating `s = |a_1 . a_2|` of two movements by their normalised camera rotation axes
/// (seed 001 eq. 10); `None` if either rotation has no axis.
pub fn rating(m1: &Motion, m2: &Motion) -> Option<f64> {
    Some(camera_axis(m1)?.dot(&camera_axis(m2)?).abs().min(1.0))
}

/// Pre-selection (seed 001 sec. 4.1): indices of the motions whose camera rotation angle lies in
/// `[min_angle, max_angle]` (radians); see [`DEFAULT_MIN_ANGLE`], [`DEFAULT_MAX_ANGLE`].
pub fn preselect(motions: &[Motion], min_angle: f64, max_angle: f64) -> Vec<usize> {
    motions
        .iter()
        .enumerate()
        .filter(|(_, m)| {
            let angle = camera_angle(m);
            angle >= min_angle && angle <= max_angle && camera_axis(m).is_some()
        })
        .map(|(k, _)| k)
        .collect()
}

/// The number of pairs that is `fraction` of all `m (m - 1) / 2` pairs of `candidates`
/// candidate movements (seed 001 sec. 5 used 30% and 10%), at least 1 when any pair exists.
pub fn count_for_fraction(candidates: usize, fraction: f64) -> usize {
    let total = candidates.saturating_mul(candidates.saturating_sub(1)) / 2;
    if total == 0 || !fraction.is_finite() || fraction <= 0.0 {
        return 0;
    }
    ((total as f64 * fraction.min(1.0)).round() as usize).clamp(1, total)
}

/// `sigma_1 / sigma_6` of the Daniilidis system (seed 001 sec. 4.1) for the motions `indices`;
/// `f64::INFINITY` when there are none or `sigma_6 <= eps * sigma_1` (numerically rank < 6).
pub fn condition_number(motions: &[Motion], indices: &[usize]) -> f64 {
    let chosen: Vec<Motion> = indices.iter().filter_map(|&k| motions.get(k).copied()).collect();
    if chosen.is_empty() {
        return f64::INFINITY;
    }
    let sv = singular_values(&chosen);
    match (sv.first(), sv.get(5)) {
        (Some(&s1), Some(&s6)) if s1.is_finite() && s6 > f64::EPSILON * s1 => s1 / s6,
        _ => f64::INFINITY,
    }
}

/// A rated pair, ordered by (rating, i, j) so that ties break the same way everywhere.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rated {
    s: f64,
    i: usize,
    j: usize,
}

impl Eq for Rated {}

impl PartialOrd for Rated {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Rated {
    fn cmp(&self, other: &Self) -> Ordering {
        self.s.total_cmp(&other.s).then(self.i.cmp(&other.i)).then(self.j.cmp(&other.j))
    }
}

/// Keeps the `count` smallest entries seen (a max-heap of bounded size).
struct Best {
    count: usize,
    heap: BinaryHeap<Rated>,
}

impl Best {
    fn new(count: usize) -> Self {
        Self { count, heap: BinaryHeap::with_capacity(count.min(1 << 20)) }
    }
    fn full(&self) -> bool {
        self.heap.len() >= self.count
    }
    fn worst(&self) -> Option<f64> {
        self.heap.peek().map(|r| r.s)
    }
    fn offer(&mut self, r: Rated) {
        if self.count == 0 {
            return;
        }
        if !self.full() {
            self.heap.push(r);
        } else if let Some(top) = self.heap.peek() {
            if r < *top {
                self.heap.pop();
                self.heap.push(r);
            }
        }
    }
}

/// Candidate indices that exist and have an axis, with their axes, deduplicated, in order.
fn candidate_axes(motions: &[Motion], candidates: &[usize]) -> Vec<(usize, Vector3<f64>)> {
    let mut idx: Vec<usize> = candidates.iter().copied().filter(|&k| k < motions.len()).collect();
    idx.sort_unstable();
    idx.dedup();
    idx.into_iter().filter_map(|k| camera_axis(&motions[k]).map(|a| (k, a))).collect()
}

fn finish(motions: &[Motion], candidates: &[usize], best: Best) -> Selection {
    let mut pairs: Vec<Rated> = best.heap.into_vec();
    pairs.sort();
    let mut used: Vec<usize> = pairs.iter().flat_map(|r| [r.i, r.j]).collect();
    used.sort_unstable();
    used.dedup();
    let mut all: Vec<usize> = candidates.iter().copied().filter(|&k| k < motions.len()).collect();
    all.sort_unstable();
    all.dedup();
    Selection {
        condition_before: condition_number(motions, &all),
        condition_after: condition_number(motions, &used),
        motions: used,
        pairs: pairs.into_iter().map(|r| (r.i, r.j, r.s)).collect(),
    }
}

/// Exhaustive selection (seed 001 sec. 4.1): rates every pair of `candidates` by eq. 10 and keeps
/// the `count` with the lowest rating, which minimises eq. 11 over sets of `count` pairs.
///
/// Cost O(m^2 log count) time and O(count) memory for m candidates (the pairs are rated, not
/// stored, as the paper suggests). `count` larger than the number of pairs selects all of them;
/// no candidates, `count == 0`, or indices out of range (ignored) give an empty selection.
pub fn select_exhaustive(motions: &[Motion], candidates: &[usize], count: usize) -> Selection {
    let axes = candidate_axes(motions, candidates);
    let mut best = Best::new(count);
    for (p, (i, ai)) in axes.iter().enumerate() {
        for (j, aj) in &axes[p + 1..] {
            best.offer(Rated { s: ai.dot(aj).abs().min(1.0), i: *i, j: *j });
        }
    }
    finish(motions, candidates, best)
}

/// [`select_scalable_with`] with the default bucket cap [`DEFAULT_BUCKET_CAP`].
pub fn select_scalable(motions: &[Motion], candidates: &[usize], count: usize, seed: u64) -> Selection {
    select_scalable_with(motions, candidates, count, seed, DEFAULT_BUCKET_CAP)
}

/// Pair selection for long recordings (seed 001 sec. 4.1's criterion, eqs. 10-11, without its
/// O(n^4) enumeration).
///
/// 1. Each candidate's camera axis (as a line, sign ignored) goes to the nearest of
///    [`SCALABLE_DIRECTIONS`] fixed directions on a hemisphere: O(m K). Each bucket records its
///    angular radius `r` (the largest angle of a member from its direction).
/// 2. Buckets with more than `bucket_cap` members keep `bucket_cap` of them, chosen at random
///    with `seed` (deterministic).
/// 3. For two buckets at line angle `t`, every pair of members has an angle of at most
///    `t + r_p + r_q` (triangle inequality for lines), so a rating of at least
///    `cos(min(pi/2, t + r_p + r_q))`. Bucket pairs are visited by increasing bound, their
///    member pairs rated exactly, and the search stops once `count` pairs are held and the next
///    bound exceeds the worst of them: O(K^2 log K) plus the pairs rated, which near-orthogonal
///    buckets make about `count` in practice and `(K cap)^2 / 2` at worst.
///
/// Without subsampling (every bucket within the cap) this returns exactly the pairs of
/// [`select_exhaustive`] (same tie-break); with it, the pairs that are best among the kept
/// members. Edge cases as for [`select_exhaustive`]; `bucket_cap == 0` means no cap.
pub fn select_scalable_with(
    motions: &[Motion],
    candidates: &[usize],
    count: usize,
    seed: u64,
    bucket_cap: usize,
) -> Selection {
    let axes = candidate_axes(motions, candidates);
    let directions = hemisphere_directions(SCALABLE_DIRECTIONS);
    let mut members: Vec<Vec<(usize, Vector3<f64>)>> = vec![Vec::new(); directions.len()];
    for (k, a) in &axes {
        let mut best_d = 0;
        let mut best_c = -1.0;
        for (d, dir) in directions.iter().enumerate() {
            let c = a.dot(dir).abs();
            if c > best_c {
                best_c = c;
                best_d = d;
            }
        }
        members[best_d].push((*k, *a));
    }
    let mut rng = Rng::new(seed);
    if bucket_cap > 0 {
        for bucket in members.iter_mut().filter(|b| b.len() > bucket_cap) {
            // Partial Fisher-Yates: the first `bucket_cap` entries become a uniform sample.
            for t in 0..bucket_cap {
                let r = t + (rng.next_u64() % (bucket.len() - t) as u64) as usize;
                bucket.swap(t, r);
            }
            bucket.truncate(bucket_cap);
            bucket.sort_by_key(|m| m.0);
        }
    }
    let line_angle = |u: &Vector3<f64>, v: &Vector3<f64>| u.dot(v).abs().min(1.0).acos();
    let radius: Vec<f64> = members
        .iter()
        .zip(&directions)
        .map(|(b, d)| b.iter().map(|(_, a)| line_angle(a, d)).fold(0.0, f64::max))
        .collect();
    let filled: Vec<usize> = (0..members.len()).filter(|&p| !members[p].is_empty()).collect();
    let half_pi = std::f64::consts::FRAC_PI_2;
    let mut bucket_pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (x, &p) in filled.iter().enumerate() {
        for &q in &filled[x..] {
            if p == q && members[p].len() < 2 {
                continue;
            }
            let t = if p == q { 0.0 } else { line_angle(&directions[p], &directions[q]) };
            let bound = (t + radius[p] + radius[q]).min(half_pi).cos().max(0.0) - 1e-12;
            bucket_pairs.push((bound, p, q));
        }
    }
    bucket_pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut best = Best::new(count);
    for (bound, p, q) in bucket_pairs {
        if best.full() && best.worst().is_some_and(|w| bound > w) {
            break;
        }
        let rate = |(i, ai): &(usize, Vector3<f64>), (j, aj): &(usize, Vector3<f64>)| {
            let (i, j) = if i < j { (*i, *j) } else { (*j, *i) };
            Rated { s: ai.dot(aj).abs().min(1.0), i, j }
        };
        if p == q {
            let b = &members[p];
            for (x, m1) in b.iter().enumerate() {
                for m2 in &b[x + 1..] {
                    best.offer(rate(m1, m2));
                }
            }
        } else {
            for m1 in &members[p] {
                for m2 in &members[q] {
                    best.offer(rate(m1, m2));
                }
            }
        }
    }
    finish(motions, candidates, best)
}

/// `n` nearly uniform directions on the upper hemisphere (a Fibonacci lattice); as lines they
/// cover all axis directions.
fn hemisphere_directions(n: usize) -> Vec<Vector3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * i as f64;
            Vector3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}
