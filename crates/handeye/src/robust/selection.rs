//! Movement-pair selection for numerical stability (seed 001 sec. 4.1).
//!
//! Two relative movements are rated by the scalar product of their normalised *camera* rotation
//! axes, `s_ij,kl = |a_ij . a_kl|` (seed 001 eq. 10): 1 for parallel axes, 0 for orthogonal ones.
//! A set of movement pairs `M` is rated by `s_M = sum s_ij,kl` (eq. 11), minimised, as the paper
//! does, greedily: by taking the pairs with the lowest ratings. Movements with small rotations
//! have ill-defined axes and are removed first by a pre-selection on the rotation angle.
//!
//! [`select_exhaustive`] rates all pairs (O(m^2) for m candidate movements; O(n^4) in frames,
//! seed 001 sec. 4.1); [`select_scalable`] first thins crowded axis directions to a bounded number
//! of movements (stratified by direction, seeded), then searches those exactly, for recordings of
//! thousands of frames.

use crate::conditioning::condition_number;
use crate::motion::Motion;
use crate::rng::Rng;
use nalgebra::Vector3;
use std::cmp::Ordering;

/// Default lower bound of the camera rotation angle for pre-selection, radians: 10 deg, the
/// value of seed 001 sec. 5 for sequence ALF1 (ALF2 used 15 deg).
pub const DEFAULT_MIN_ANGLE: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// Default upper bound of the camera rotation angle for pre-selection, radians: 170 deg
/// (seed 001 sec. 5, ALF1; ALF2 used 165 deg).
pub const DEFAULT_MAX_ANGLE: f64 = 170.0 * std::f64::consts::PI / 180.0;
/// Number of equal-area cells of the hemisphere of axis directions that [`select_scalable`]
/// stratifies the camera axes by.
pub const SCALABLE_DIRECTIONS: usize = 128;
/// Default cap on the movements kept per axis cell by [`select_scalable`]; cells with more
/// members are subsampled (seeded). With it the pairs rated are bounded by
/// `(SCALABLE_DIRECTIONS * cap)^2 / 2` whatever the number of frames: at most 1,024 movements,
/// about the 990 candidates of the exhaustive search's last frame count
/// ([`crate::robust::pipeline::DEFAULT_EXHAUSTIVE_FRAMES`]), so the search costs no more beyond
/// it. RANSAC needs a few hundred well-spread movements (it rates hypotheses on 256), not
/// thousands: the selection was most of the default's time at 100 frames (issue 15).
pub const DEFAULT_BUCKET_CAP: usize = 8;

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
    let [kept] = preselect_ranges(motions, [(min_angle, max_angle)]);
    kept
}

/// [`preselect`] for several angle ranges in one pass over the movements (each angle and axis once).
pub fn preselect_ranges<const K: usize>(motions: &[Motion], ranges: [(f64, f64); K]) -> [Vec<usize>; K] {
    // The angle 2 acos(|w|) of the unit quaternion lies in [lo, hi] exactly when |w| lies in
    // [cos(hi / 2), cos(lo / 2)] (acos decreases): no arccosine per movement.
    // (A half turn, hi = pi, admits w = 0, which cos(pi / 2) = 6e-17 would not.)
    let bounds =
        ranges.map(|(lo, hi)| (if hi >= std::f64::consts::PI { 0.0 } else { (0.5 * hi).cos() }, (0.5 * lo).cos()));
    let mut out: [Vec<usize>; K] = std::array::from_fn(|_| Vec::with_capacity(motions.len()));
    for (k, m) in motions.iter().enumerate() {
        let w = m.b.rotation.quaternion().w.abs().min(1.0);
        let inside = bounds.map(|(lo, hi)| lo <= w && w <= hi);
        if inside.iter().any(|&i| i) && camera_axis(m).is_some() {
            for (kept, _) in out.iter_mut().zip(inside).filter(|(_, i)| *i) {
                kept.push(k);
            }
        }
    }
    out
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

/// Candidate indices that exist and have an axis, with their axes, deduplicated, in order.
fn candidate_axes(motions: &[Motion], candidates: &[usize]) -> Vec<(usize, Vector3<f64>)> {
    let idx = existing(motions, candidates);
    let mut out = Vec::with_capacity(idx.len());
    out.extend(idx.into_iter().filter_map(|k| camera_axis(&motions[k]).map(|a| (k, a))));
    out
}

/// Candidate indices that exist, deduplicated, in order.
fn existing(motions: &[Motion], candidates: &[usize]) -> Vec<usize> {
    let mut idx: Vec<usize> = Vec::with_capacity(candidates.len());
    idx.extend(candidates.iter().copied().filter(|&k| k < motions.len()));
    idx.sort_unstable();
    idx.dedup();
    idx
}

/// The selection of `pairs` (sorted, lowest rating first), `condition_before` that of the
/// movements `before` (the candidates the caller was given).
fn finish(motions: &[Motion], before: &[usize], pairs: Vec<Rated>) -> Selection {
    let mut used: Vec<usize> = pairs.iter().flat_map(|r| [r.i, r.j]).collect();
    used.sort_unstable();
    used.dedup();
    let condition_before = condition_number(motions, before);
    Selection {
        condition_before,
        // Every candidate kept (the usual case over few poses): the same movements, the same number.
        condition_after: if used == before { condition_before } else { condition_number(motions, &used) },
        motions: used,
        pairs: pairs.into_iter().map(|r| (r.i, r.j, r.s)).collect(),
    }
}

/// Exhaustive selection (seed 001 sec. 4.1): rates every pair of `candidates` by eq. 10 and keeps
/// the `count` with the lowest rating, which minimises eq. 11 over sets of `count` pairs.
///
/// Every pair is rated (O(m^2) for m candidates), none is stored beyond those kept, as the paper
/// suggests. To keep that fast, a threshold `tau` is first estimated from a seeded sample of
/// pairs so that somewhat more than `count` pairs rate below it; the full pass then keeps every
/// pair rated `<= tau` (screened in single precision, confirmed in double). If fewer than `count`
/// were kept, `tau` grows and the pass repeats, so the result is always the exact `count` lowest
/// (ties broken by pair index). `count` larger than the number of pairs selects all of them;
/// no candidates, `count == 0`, or indices out of range (ignored) give an empty selection.
pub fn select_exhaustive(motions: &[Motion], candidates: &[usize], count: usize) -> Selection {
    finish(motions, &existing(motions, candidates), lowest_pairs(&candidate_axes(motions, candidates), count))
}

/// The `count` pairs of `axes` with the lowest rating (eq. 10), sorted, lowest first: the search
/// of [`select_exhaustive`].
fn lowest_pairs(axes: &[(usize, Vector3<f64>)], count: usize) -> Vec<Rated> {
    let m = axes.len();
    let total = m.saturating_mul(m.saturating_sub(1)) / 2;
    let mut tau = sampled_threshold(axes, count, total);
    let mut kept = loop {
        let kept = pairs_rated_below(axes, tau, count);
        if kept.len() >= count.min(total) || tau >= 1.0 {
            break kept;
        }
        tau = (tau * 4.0).clamp(1e-6, 1.0);
    };
    // The order is total (rating, then indices), so selecting then sorting the lowest `count`
    // gives exactly the first `count` of the sorted list.
    if count > 0 && kept.len() > count {
        kept.select_nth_unstable(count - 1);
    }
    kept.truncate(count);
    kept.sort_unstable();
    kept
}

/// A rating below which a little more than `count` of the `total` pairs are expected: a high
/// quantile of the ratings of 8192 seeded random pairs (1.0, i.e. everything, when `count` is a
/// large share of the pairs). Should it still fall short, [`select_exhaustive`] raises it and
/// passes again, so the sample's size costs time only, never exactness.
fn sampled_threshold(axes: &[(usize, Vector3<f64>)], count: usize, total: usize) -> f64 {
    const SAMPLES: usize = 1 << 13;
    let m = axes.len() as u64;
    if m < 2 || count.saturating_mul(4) >= total {
        return 1.0;
    }
    if total <= SAMPLES {
        // Fewer pairs than the sample: the count-th lowest rating of all of them, exactly.
        let mut ratings: Vec<f64> = Vec::with_capacity(total);
        for (p, (_, a)) in axes.iter().enumerate() {
            ratings.extend(axes[p + 1..].iter().map(|(_, b)| a.dot(b).abs()));
        }
        let k = count.clamp(1, total) - 1;
        let (_, tau, _) = ratings.select_nth_unstable_by(k, f64::total_cmp);
        return (*tau).min(1.0);
    }
    let mut rng = Rng::new(0x5e1ec7);
    let mut ratings: Vec<f64> = (0..SAMPLES)
        .map(|_| {
            let i = rng.next_u64() % m;
            let j = (i + 1 + rng.next_u64() % (m - 1)) % m;
            axes[i as usize].1.dot(&axes[j as usize].1).abs()
        })
        .collect();
    // Twice the expected share, plus three binomial standard errors and a margin for the
    // sampling error.
    let expected = 2.0 * count as f64 / total as f64 * SAMPLES as f64;
    let k = ((expected + 3.0 * expected.sqrt()) as usize + 16).min(SAMPLES - 1);
    let (_, tau, _) = ratings.select_nth_unstable_by(k, f64::total_cmp);
    (*tau).min(1.0)
}

/// Every pair `(i, j)` of `axes` with `|a_i . a_j| <= tau`, except that when more than a few times
/// `count` have been kept (many equal ratings, say), only the `count` lowest are kept and `tau`
/// drops to the worst of them, and the result's `count` lowest are still exact (below).
///
/// Many candidates and a low `tau` (the usual case: a thousand pairs out of millions) go through
/// cells of the sphere ([`AxisCells`]): each axis is screened only against the cells that can
/// hold a partner rated `<= tau`; otherwise against every later axis.
fn pairs_rated_below(axes: &[(usize, Vector3<f64>)], tau: f64, count: usize) -> Vec<Rated> {
    if axes.len() >= CELLED_CANDIDATES && tau <= CELLED_TAU {
        let cells = AxisCells::new(axes);
        let near = cells.partner_cells(tau);
        // Pairs come out of (i, j) order here: ties at a lowered tau are kept (not strict).
        return screened_pairs(&cells.axes, tau, count, false, |p, out| cells.partner_runs(p, &near, tau, out));
    }
    // In (i, j) order: a later pair with the lowered tau's rating loses the tie-break (strict).
    let m = axes.len();
    screened_pairs(axes, tau, count, true, |p, out| {
        out.clear();
        out.push((p + 1, m));
    })
}

/// Candidate movements from which [`pairs_rated_below`] searches through cells (at 1,000, half a
/// million pairs)...
const CELLED_CANDIDATES: usize = 1000;
/// ...when the threshold is this low: the pairs it keeps lie in thin bands about each axis's
/// perpendicular great circle, which few cells of the sphere meet.
const CELLED_TAU: f64 = 0.05;

/// The axes laid out by cell of the sphere, each axis as a line (`a` and `-a` in one cell): a cube
/// map, the face of the largest component and a `g x g` grid on it, `g^2` about a 96th of the
/// axes, so about 32 axes per cell (larger cells cost more pairs, smaller ones more cell tests;
/// the best of those tried at 4,950 movements).
struct AxisCells {
    /// The axes (index, unit vector), cell by cell.
    axes: Vec<(usize, Vector3<f64>)>,
    /// Per position in `axes`, its cell.
    cell_of_position: Vec<usize>,
    /// Per cell, its first position in `axes` (and one past the last cell's end).
    starts: Vec<usize>,
    /// Per cell, its centre direction and the largest chord from it to the cell, with a margin.
    geometry: Vec<(Vector3<f64>, f64)>,
}

impl AxisCells {
    fn new(axes: &[(usize, Vector3<f64>)]) -> Self {
        let g = ((axes.len() as f64 / 96.0).sqrt().ceil() as usize).clamp(2, 64);
        let cells = 3 * g * g;
        let cell_of = |a: &Vector3<f64>| {
            let (ax, ay, az) = (a.x.abs(), a.y.abs(), a.z.abs());
            let (face, big, u, v) = if ax >= ay && ax >= az {
                (0, a.x, a.y, a.z)
            } else if ay >= az {
                (1, a.y, a.z, a.x)
            } else {
                (2, a.z, a.x, a.y)
            };
            // The line's point on the face where its largest component is +1: u, v in [-1, 1].
            let step = |w: f64| (((w / big + 1.0) * 0.5 * g as f64) as usize).min(g - 1);
            face * g * g + step(u) * g + step(v)
        };
        let mut order: Vec<(usize, usize)> = axes.iter().enumerate().map(|(p, (_, a))| (cell_of(a), p)).collect();
        order.sort_unstable();
        let mut starts = vec![0; cells + 1];
        for &(c, _) in &order {
            starts[c + 1] += 1;
        }
        for c in 0..cells {
            starts[c + 1] += starts[c];
        }
        let direction = |face: usize, u: f64, v: f64| {
            let w = match face {
                0 => Vector3::new(1.0, u, v),
                1 => Vector3::new(v, 1.0, u),
                _ => Vector3::new(u, v, 1.0),
            };
            w.normalize()
        };
        // A cell is a geodesic quadrilateral: the farthest of its points from the centre is a corner.
        let geometry = (0..cells)
            .map(|c| {
                let (face, iu, iv) = (c / (g * g), (c / g) % g, c % g);
                let edge = |k: usize| -1.0 + 2.0 * k as f64 / g as f64;
                let half = 1.0 / g as f64;
                let centre = direction(face, edge(iu) + half, edge(iv) + half);
                let reach = [(iu, iv), (iu + 1, iv), (iu, iv + 1), (iu + 1, iv + 1)]
                    .iter()
                    .map(|&(a, b)| (direction(face, edge(a), edge(b)) - centre).norm())
                    .fold(0.0, f64::max);
                (centre, reach * (1.0 + 1e-9) + 1e-12)
            })
            .collect();
        Self {
            axes: order.iter().map(|&(_, p)| axes[p]).collect(),
            cell_of_position: order.iter().map(|&(c, _)| c).collect(),
            starts,
            geometry,
        }
    }

    /// Per cell A, the cells B >= A that may hold a pair rated `<= tau` with one of A's: for unit
    /// `p`, `q` within chords `r_A`, `r_B` of the centres, `|p . q| >= |c_A . c_B| - r_A - r_B`.
    fn partner_cells(&self, tau: f64) -> Vec<Vec<usize>> {
        let cells = self.geometry.len();
        let occupied: Vec<usize> = (0..cells).filter(|&c| self.starts[c + 1] > self.starts[c]).collect();
        let mut out = vec![Vec::new(); cells];
        for (x, &a) in occupied.iter().enumerate() {
            let (centre_a, reach_a) = self.geometry[a];
            out[a] = occupied[x..]
                .iter()
                .copied()
                .filter(|&b| {
                    let (centre_b, reach_b) = self.geometry[b];
                    centre_a.dot(&centre_b).abs() - reach_a - reach_b <= tau
                })
                .collect();
        }
        out
    }

    /// Into `out`, the runs of later positions that may hold a partner of the axis at position
    /// `p` rated `<= tau`: of its cell's [`AxisCells::partner_cells`], those with
    /// `|a . c_B| - r_B <= tau`, consecutive ones merged.
    fn partner_runs(&self, p: usize, near: &[Vec<usize>], tau: f64, out: &mut Vec<(usize, usize)>) {
        out.clear();
        let a = self.axes[p].1;
        for &b in &near[self.cell_of_position[p]] {
            let (centre, reach) = self.geometry[b];
            if a.dot(&centre).abs() - reach > tau {
                continue;
            }
            let (s, e) = (self.starts[b].max(p + 1), self.starts[b + 1]);
            if s >= e {
                continue;
            }
            match out.last_mut() {
                Some(last) if last.1 == s => last.1 = e,
                _ => out.push((s, e)),
            }
        }
    }
}

/// The pairs rated `<= tau` between each axis `p` of `axes` and the positions of `partners(p)`
/// (runs of later positions), screened in single precision and confirmed in double. When more
/// than a few times `count` are kept, the `count` lowest (in the (rating, indices) order) stay and
/// `tau` drops to the worst of them; `strict` then drops later pairs of exactly that rating, right
/// only when pairs come in increasing (i, j) order.
fn screened_pairs(
    axes: &[(usize, Vector3<f64>)],
    tau: f64,
    count: usize,
    strict_after_cut: bool,
    mut partners: impl FnMut(usize, &mut Vec<(usize, usize)>),
) -> Vec<Rated> {
    let mut tau = tau;
    let mut strict = false;
    let limit = count.saturating_mul(4).max(1 << 16);
    // Components in separate single-precision arrays: the inner loop over partners vectorises
    // and only screens; the pairs it lets through are rated again exactly.
    let xs: Vec<f32> = axes.iter().map(|(_, a)| a.x as f32).collect();
    let ys: Vec<f32> = axes.iter().map(|(_, a)| a.y as f32).collect();
    let zs: Vec<f32> = axes.iter().map(|(_, a)| a.z as f32).collect();
    // Rounding of the components (3 x 2^-24) and of the sum stays under 1e-6.
    let screen = (tau + 1e-6) as f32;
    const CHUNK: usize = 32;
    let mut ratings = [0.0f32; CHUNK];
    let mut kept = Vec::new();
    let mut runs = Vec::new();
    for (p, (i, ai)) in axes.iter().enumerate() {
        let (x, y, z) = (xs[p], ys[p], zs[p]);
        partners(p, &mut runs);
        for &(first, last) in &runs {
            let mut start = first;
            while start < last {
                let end = (start + CHUNK).min(last);
                let len = end - start;
                let any = match (
                    <&[f32; CHUNK]>::try_from(&xs[start..end]),
                    <&[f32; CHUNK]>::try_from(&ys[start..end]),
                    <&[f32; CHUNK]>::try_from(&zs[start..end]),
                ) {
                    (Ok(u), Ok(v), Ok(w)) => screen_chunk((x, y, z), u, v, w, screen, &mut ratings),
                    _ => {
                        let mut hits = false;
                        for (k, r) in ratings[..len].iter_mut().enumerate() {
                            let q = start + k;
                            *r = (x * xs[q] + y * ys[q] + z * zs[q]).abs();
                            hits |= *r <= screen;
                        }
                        hits
                    }
                };
                // Most chunks hold no pair below the threshold: one test skips them.
                if any {
                    for (offset, &r) in ratings[..len].iter().enumerate() {
                        if r <= screen {
                            let (j, aj) = &axes[start + offset];
                            // Rated with the lower motion index first, as every pass does.
                            let (lo, hi, a, b) = if i < j { (*i, *j, ai, aj) } else { (*j, *i, aj, ai) };
                            let s = a.dot(b).abs().min(1.0);
                            if s < tau || (s == tau && !strict) {
                                kept.push(Rated { s, i: lo, j: hi });
                                if kept.len() > limit && count > 0 {
                                    kept.select_nth_unstable(count - 1);
                                    kept.truncate(count);
                                    tau = kept.iter().map(|r| r.s).fold(0.0, f64::max);
                                    strict = strict_after_cut;
                                }
                            }
                        }
                    }
                }
                start = end;
            }
        }
    }
    kept
}

/// `|a . u_k|` for a chunk of partner axes (single precision) into `out`, and whether any is
/// `<= screen`. Fixed-size arrays and an integer OR (associative, unlike a float minimum), so
/// that the whole loop is unrolled and vectorised.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn screen_chunk<const N: usize>(
    (x, y, z): (f32, f32, f32),
    u: &[f32; N],
    v: &[f32; N],
    w: &[f32; N],
    screen: f32,
    out: &mut [f32; N],
) -> bool {
    let mut hits = 0u32;
    for k in 0..N {
        let r = (x * u[k] + y * v[k] + z * w[k]).abs();
        out[k] = r;
        hits |= (r <= screen) as u32;
    }
    hits != 0
}

/// [`select_scalable_with`] with the default bucket cap [`DEFAULT_BUCKET_CAP`].
pub fn select_scalable(motions: &[Motion], candidates: &[usize], count: usize, seed: u64) -> Selection {
    select_scalable_with(motions, candidates, count, seed, Some(DEFAULT_BUCKET_CAP))
}

/// Pair selection for long recordings (seed 001 sec. 4.1's criterion, eqs. 10-11, without its
/// O(n^4) cost).
///
/// 1. Each candidate's camera axis (as a line: sign chosen so that z >= 0) goes to one of
///    [`SCALABLE_DIRECTIONS`] cells of equal area on the hemisphere (8 bands of equal height in
///    z, 16 sectors in azimuth): O(1) per movement.
/// 2. Cells with more than `bucket_cap` members keep `bucket_cap` of them (`Some(0)`: none), chosen at random with
///    `seed` (deterministic): the axis directions stay as diverse as in the whole recording,
///    while crowded directions (a long recording revisits the same motions) are thinned.
/// 3. The exact search of [`select_exhaustive`] runs on the kept movements: at most
///    `SCALABLE_DIRECTIONS * bucket_cap` of them (1,024 by default), whatever the frame count.
///
/// Without thinning (every cell within the cap, or `bucket_cap` `None` for no cap) this returns
/// exactly the pairs of [`select_exhaustive`]; with it, the best pairs among the kept movements.
/// `condition_before` is always that of all candidates. Edge cases as for [`select_exhaustive`].
pub fn select_scalable_with(
    motions: &[Motion],
    candidates: &[usize],
    count: usize,
    seed: u64,
    bucket_cap: Option<usize>,
) -> Selection {
    let axes = candidate_axes(motions, candidates);
    // Sized for twice the mean share: a few crowded cells grow, the rest never do.
    let share = 2 * axes.len() / SCALABLE_DIRECTIONS + 1;
    let mut cells: Vec<Vec<(usize, Vector3<f64>)>> =
        (0..SCALABLE_DIRECTIONS).map(|_| Vec::with_capacity(share)).collect();
    let sectors = Sectors::new();
    for &(k, a) in &axes {
        cells[axis_cell(&a, &sectors)].push((k, a));
    }
    let mut rng = Rng::new(seed);
    let mut kept: Vec<(usize, Vector3<f64>)> = Vec::with_capacity(
        bucket_cap.map_or(axes.len(), |cap| axes.len().min(SCALABLE_DIRECTIONS.saturating_mul(cap))),
    );
    for cell in &mut cells {
        if let Some(bucket_cap) = bucket_cap.filter(|&cap| cell.len() > cap) {
            // Partial Fisher-Yates: the first `bucket_cap` entries become a uniform sample.
            for t in 0..bucket_cap {
                let r = t + (rng.next_u64() % (cell.len() - t) as u64) as usize;
                cell.swap(t, r);
            }
            cell.truncate(bucket_cap);
        }
        kept.extend_from_slice(cell);
    }
    // In increasing movement order, as candidate_axes gives them (the search breaks ties by it).
    kept.sort_unstable_by_key(|&(k, _)| k);
    finish(motions, &axes.iter().map(|(k, _)| *k).collect::<Vec<_>>(), lowest_pairs(&kept, count))
}

/// Bands in z and sectors in azimuth of the hemisphere cells of [`select_scalable_with`].
const CELL_BANDS: usize = 8;
const CELL_SECTORS: usize = SCALABLE_DIRECTIONS / CELL_BANDS;

/// The equal-area hemisphere cell of an axis taken as a line.
fn axis_cell(a: &Vector3<f64>, sectors: &Sectors) -> usize {
    let a = if a.z < 0.0 { -a } else { *a };
    // Area on the sphere is proportional to dz, so bands of equal height have equal area.
    let band = ((a.z.clamp(0.0, 1.0) * CELL_BANDS as f64) as usize).min(CELL_BANDS - 1);
    band * CELL_SECTORS + sectors.of(a.x, a.y)
}

/// The azimuth sectors of [`axis_cell`], `floor(CELL_SECTORS (atan2(y, x) + pi) / 2 pi)`, told
/// without an arctangent per axis: by a pseudo-angle that increases with the azimuth, against the pseudo-angles of the sector
/// boundaries.
struct Sectors {
    bounds: [f64; CELL_SECTORS - 1],
}

impl Sectors {
    fn new() -> Self {
        let bounds = std::array::from_fn(|k| {
            let angle = -std::f64::consts::PI + (k + 1) as f64 * std::f64::consts::TAU / CELL_SECTORS as f64;
            pseudo_angle(angle.cos(), angle.sin())
        });
        Self { bounds }
    }

    fn of(&self, x: f64, y: f64) -> usize {
        let q = pseudo_angle(x, y);
        self.bounds.iter().filter(|&&b| b <= q).count()
    }
}

/// A function of the azimuth `atan2(y, x)` in `(-pi, pi]` that increases with it, in `[-2, 2]`:
/// `y / (|x| + |y|)` on the right half-plane, reflected to either side beyond it; 0 (azimuth 0,
/// as `atan2(0, 0)`) for the vertical axis.
fn pseudo_angle(x: f64, y: f64) -> f64 {
    let norm = x.abs() + y.abs();
    if norm == 0.0 {
        return 0.0;
    }
    let p = y / norm;
    if x >= 0.0 {
        p
    } else if y >= 0.0 {
        2.0 - p
    } else {
        -2.0 - p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sectors_are_those_of_the_arctangent() {
        let sectors = Sectors::new();
        let by_atan2 = |x: f64, y: f64| {
            let turn = (y.atan2(x) + std::f64::consts::PI) / std::f64::consts::TAU;
            ((turn * CELL_SECTORS as f64) as usize).min(CELL_SECTORS - 1)
        };
        let mut rng = Rng::new(11);
        let mut seen = [false; CELL_SECTORS];
        for _ in 0..100_000 {
            let v = rng.normal_vector(1.0);
            assert_eq!(sectors.of(v.x, v.y), by_atan2(v.x, v.y), "{v:?}");
            seen[sectors.of(v.x, v.y)] = true;
        }
        // Axes along the coordinate directions and the vertical one.
        for (x, y) in [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.5), (0.0, -1.0), (0.0, 0.0), (-1.0, -1e-300)] {
            assert_eq!(sectors.of(x, y), by_atan2(x, y), "({x}, {y})");
        }
        assert!(seen.iter().all(|&s| s), "every sector reached");
    }

    /// `m` unit axes: spread over the sphere, near one plane, or in two tight clusters; motion
    /// indices with gaps, increasing.
    fn axes(m: usize, kind: usize, seed: u64) -> Vec<(usize, Vector3<f64>)> {
        let mut rng = Rng::new(seed);
        (0..m)
            .map(|k| {
                let v = rng.normal_vector(1.0);
                let a = match kind {
                    0 => v,
                    1 => Vector3::new(v.x, v.y, 0.05 * v.z),
                    _ => {
                        let centre = if k % 2 == 0 { Vector3::x() } else { Vector3::new(0.1, 1.0, 0.0) };
                        centre + v * 0.05
                    }
                };
                (3 * k + 1, a.normalize())
            })
            .collect()
    }

    /// Every pair against every later axis, in (i, j) order: the pass the cells stand in for.
    fn all_pairs(axes: &[(usize, Vector3<f64>)], tau: f64, count: usize) -> Vec<Rated> {
        let m = axes.len();
        screened_pairs(axes, tau, count, true, |p, out| {
            out.clear();
            out.push((p + 1, m));
        })
    }

    /// The `count` lowest in the (rating, indices) order, as select_exhaustive takes them.
    fn lowest(mut kept: Vec<Rated>, count: usize) -> Vec<Rated> {
        kept.sort_unstable();
        kept.truncate(count);
        kept
    }

    #[test]
    fn the_cells_find_the_pairs_of_the_all_pairs_pass() {
        for kind in 0..3 {
            for (m, count) in [(1200, 50), (1500, 1000), (2500, 3000)] {
                let a = axes(m, kind, 11 + kind as u64);
                for tau in [1e-5, 1e-4, 1e-3, 1e-2, CELLED_TAU] {
                    let (x, y) =
                        (lowest(all_pairs(&a, tau, count), count), lowest(pairs_rated_below(&a, tau, count), count));
                    assert_eq!(x, y, "kind {kind}, m {m}, count {count}, tau {tau}");
                    if tau >= 1e-3 && kind == 0 {
                        assert_eq!(x.len(), count, "kind {kind}, m {m}, tau {tau}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_pass_that_keeps_too_many_still_finds_the_lowest() {
        // Many equal ratings: axes on a few directions, so that the pass cuts to `count` while
        // running (its limit is 65,536 pairs), in and out of (i, j) order.
        let a: Vec<(usize, Vector3<f64>)> =
            (0..1200).map(|k| (k, [Vector3::x(), Vector3::y(), Vector3::z()][k % 3])).collect();
        for count in [10, 1000] {
            let (x, y) = (lowest(all_pairs(&a, 0.01, count), count), lowest(pairs_rated_below(&a, 0.01, count), count));
            assert_eq!(x.len(), count);
            assert_eq!(x, y, "count {count}");
        }
    }
}
