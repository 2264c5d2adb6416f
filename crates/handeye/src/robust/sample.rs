//! A sample of the movements between absolute poses for long recordings: linear in the frames
//! where all `n (n - 1) / 2` movements are quadratic (5 * 10^7 of them at 10,000 frames).
//!
//! Each pose draws `k` partners, one from each of `k` stretches of equal length of the recording
//! (stratified by time), uniformly within its stretch; the movements are those pairs, each once.
//! What this guarantees (docs/methods.md, "Long recordings"):
//! - *Time*: every pose moves against every stretch of the recording, near and far in time.
//! - *No bias*: every pair `(i, j)` is drawn with probability about `2 k / n`, so shares of
//!   movements (how many of a pose's movements agree with X, how many point in an axis direction)
//!   are estimated without bias.
//! - *Pose verdicts*: a pose is judged on its own `k` draws and those that drew it, independent
//!   draws of its partners; by Hoeffding's inequality the share of its sampled movements that
//!   disagree with X is within `eps` of the share among all its `n - 1` movements except with
//!   probability `2 exp(-2 m eps^2)` (`m` >= `k` its sampled movements), so the majority rule of
//!   [`crate::robust::ransac::pose_mask`] gives the verdict of every movement except for poses
//!   within `eps` of the 1/2 boundary.
//! - *Rotation axes*: a direction of the camera rotation axes held by a share `f` of all
//!   movements has about `f M` members among the `M` sampled ones and is missed with probability
//!   at most `exp(-f M)`.

use crate::rng::Rng;

/// Default most movements the robust pipeline forms from absolute poses: every pair up to
/// 1000 frames (499,500 pairs), a sample of about this many above.
pub const DEFAULT_MAX_MOTIONS: usize = 500_000;
/// Fewest partners each pose draws, whatever the budget: a pose's verdict rests on at least
/// this many of its movements, and in practice on about twice as many (it also takes part in
/// the movements of the poses that drew it). Hoeffding: with 64 movements, a pose whose bad
/// share is 0.25 from the 1/2 boundary is misjudged with probability at most
/// `2 exp(-2 * 64 * 0.25^2) = 6.7e-4`; a good pose of a recording with 20% bad poses (0.3 from
/// it) with at most `2e-5`.
pub const MIN_PARTNERS: usize = 32;

/// Number of pairs `i < j` of `n` poses.
pub fn all_pairs(n: usize) -> usize {
    n.saturating_mul(n.saturating_sub(1)) / 2
}

/// Partners per pose of the sample for `n` poses under a budget of `max_motions` movements, or
/// `None` when every pair fits the budget (or there is no budget) and all of them are formed.
/// The budget is spread over the poses (`ceil(max_motions / n)` each) but never below
/// [`MIN_PARTNERS`], so the movements grow linearly beyond `max_motions / MIN_PARTNERS` frames.
pub fn partners_for(n: usize, max_motions: Option<usize>) -> Option<usize> {
    let budget = max_motions?;
    if all_pairs(n) <= budget {
        return None;
    }
    let k = budget.div_ceil(n.max(1)).max(MIN_PARTNERS);
    // With half the others or more as partners the sample would be nearly every pair.
    (2 * k < n.saturating_sub(1)).then_some(k)
}

/// The sampled pose pairs `(i, j)`, `i < j < n`, without repetitions and in increasing order:
/// pose `i` draws one partner from each of the `partners` stretches `[s n / k, (s + 1) n / k)`
/// (its own stretch without itself), uniformly with the generator seeded by `seed`.
pub fn sample_pairs(n: usize, partners: usize, seed: u64) -> Vec<(usize, usize)> {
    let k = partners.clamp(1, n.max(1));
    let mut rng = Rng::new(seed ^ SAMPLE_STREAM);
    let mut pairs = Vec::with_capacity(n.saturating_mul(k));
    for i in 0..n {
        for s in 0..k {
            let (lo, hi) = (s * n / k, (s + 1) * n / k);
            // Uniform over the stretch without i: draw from one fewer and step over i.
            let others = if (lo..hi).contains(&i) { hi - lo - 1 } else { hi - lo };
            if others == 0 {
                continue;
            }
            let mut j = lo + (rng.next_u64() % others as u64) as usize;
            if (lo..hi).contains(&i) && j >= i {
                j += 1;
            }
            pairs.push((i.min(j), i.max(j)));
        }
    }
    pairs.sort_unstable();
    pairs.dedup();
    pairs
}

/// Mixed into the seed so that the sample and RANSAC (seeded alike) draw different streams.
const SAMPLE_STREAM: u64 = 0x5a3b_1e00_0000_0001;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pose_draws_one_partner_per_stretch() {
        let (n, k) = (1000, 40);
        let pairs = sample_pairs(n, k, 3);
        assert!(pairs.windows(2).all(|w| w[0] < w[1]), "sorted, no repetitions");
        assert!(pairs.iter().all(|&(i, j)| i < j && j < n));
        let mut stretches = vec![vec![false; k]; n];
        for &(i, j) in &pairs {
            stretches[i][j * k / n] = true;
            stretches[j][i * k / n] = true;
        }
        // Each pose's own draws cover every stretch (its own one through a partner other than itself).
        assert!(stretches.iter().all(|s| s.iter().all(|&hit| hit)));
        // About n k pairs: only pairs drawn from both ends are merged.
        assert!(pairs.len() > n * k * 95 / 100 && pairs.len() <= n * k, "{}", pairs.len());
    }

    #[test]
    fn the_budget_decides_between_all_pairs_and_a_sample() {
        assert_eq!(partners_for(1000, Some(DEFAULT_MAX_MOTIONS)), None);
        assert_eq!(partners_for(100_000, None), None);
        assert_eq!(partners_for(1001, Some(DEFAULT_MAX_MOTIONS)), None);
        assert_eq!(partners_for(10_000, Some(DEFAULT_MAX_MOTIONS)), Some(50));
        assert_eq!(partners_for(100_000, Some(DEFAULT_MAX_MOTIONS)), Some(MIN_PARTNERS));
        // A budget too small for the frames still gives every pose its minimum of partners...
        assert_eq!(partners_for(1000, Some(10)), Some(MIN_PARTNERS));
        // ... unless that is nearly every pair anyway.
        assert_eq!(partners_for(60, Some(10)), None);
    }

    #[test]
    fn the_seed_changes_the_draws_and_fixes_them() {
        assert_eq!(sample_pairs(500, 40, 1), sample_pairs(500, 40, 1));
        assert_ne!(sample_pairs(500, 40, 1), sample_pairs(500, 40, 2));
    }
}
