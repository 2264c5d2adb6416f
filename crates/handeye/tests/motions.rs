//! Relative motions from absolute poses: `A X = X B` for both setups, and the pair selections.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use handeye::motion::{motions_from_pairs, motions_from_poses, pair_indices, pose_from_matrix};
use handeye::sim::{exact_rig, Rng};
use handeye::{Error, Location, PairSelection, Setup};
use proptest::prelude::*;
use std::str::FromStr;

#[test]
fn pair_indices_counts_and_order() {
    // All: n(n-1)/2 pairs (i < j), lexicographic; Consecutive: n-1 pairs (i, i+1).
    for n in 0..12 {
        let all = pair_indices(n, PairSelection::All);
        assert_eq!(all.len(), n * n.saturating_sub(1) / 2, "n = {n}");
        assert!(all.iter().all(|&(i, j)| i < j && j < n));
        assert!(all.windows(2).all(|w| w[0] < w[1]), "sorted and distinct");
        let consecutive = pair_indices(n, PairSelection::Consecutive);
        assert_eq!(consecutive.len(), n.saturating_sub(1), "n = {n}");
        for (k, &(i, j)) in consecutive.iter().enumerate() {
            assert_eq!((i, j), (k, k + 1));
        }
    }
    assert_eq!(pair_indices(4, PairSelection::All), vec![(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]);
}

#[test]
fn pair_selection_names_round_trip() {
    // FromStr(as_str(p)) = p.
    for p in [PairSelection::All, PairSelection::Consecutive] {
        assert_eq!(PairSelection::from_str(p.as_str()).unwrap(), p);
    }
    for s in common::SETUPS {
        assert_eq!(Setup::from_str(s.as_str()).unwrap(), s);
        assert_eq!(s.to_string(), s.as_str());
    }
}

#[test]
fn motions_from_poses_rejects_length_mismatch() {
    // Different numbers of robot and camera poses are a ShapeMismatch on camera_poses.
    let rig = exact_rig(3, 5, Setup::EyeInHand);
    let err = motions_from_poses(&rig.base_t_flange, &rig.camera_t_target[..4], Setup::EyeInHand, PairSelection::All)
        .unwrap_err();
    assert!(matches!(err, Error::ShapeMismatch { ref location, .. } if *location == Location::whole("camera_poses")));
    let err = motions_from_pairs(&rig.base_t_flange, &rig.camera_t_target[..4]).unwrap_err();
    assert!(matches!(err, Error::ShapeMismatch { .. }));
}

#[test]
fn pose_from_matrix_round_trips_rigid_transforms() {
    // pose_from_matrix(T.to_homogeneous()) = T.
    let mut rng = Rng::new(9);
    for k in 0..20 {
        let t = rng.isometry(0.5);
        let back = pose_from_matrix(&t.to_homogeneous(), Location::at("robot_poses", k), 1e-2).unwrap();
        assert!(common::frobenius(&back, &t) < 1e-14);
    }
}

proptest! {
    #![proptest_config(common::config(64))]

    /// Every motion of an exact rig satisfies A X = X B, for both setups and pair selections,
    /// and carries the (from, to) pair it was formed from.
    #[test]
    fn motions_satisfy_axxb(seed in any::<u64>(), n in 2usize..=12) {
        for setup in common::SETUPS {
            let rig = exact_rig(seed, n, setup);
            for pairs in [PairSelection::All, PairSelection::Consecutive] {
                let motions = motions_from_poses(&rig.base_t_flange, &rig.camera_t_target, setup, pairs).unwrap();
                let indices = pair_indices(n, pairs);
                prop_assert_eq!(motions.len(), indices.len());
                for (m, &(i, j)) in motions.iter().zip(&indices) {
                    prop_assert_eq!((m.from, m.to), (i, j));
                    let residual = common::frobenius(&(m.a * rig.x), &(rig.x * m.b));
                    prop_assert!(residual < 1e-9, "{setup} {pairs:?} ({i}, {j}): |AX - XB| = {residual}");
                }
            }
        }
    }

    /// Eye-in-hand A_ij = inv(F_i) F_j, B_ij = C_i inv(C_j); eye-to-hand uses inv(F) for F.
    #[test]
    fn motion_formulas(seed in any::<u64>()) {
        let rig = exact_rig(seed, 4, Setup::EyeInHand);
        let (f, c) = (&rig.base_t_flange, &rig.camera_t_target);
        let m = motions_from_poses(f, c, Setup::EyeInHand, PairSelection::All).unwrap();
        // pair (1, 3) is the fifth of (0,1) (0,2) (0,3) (1,2) (1,3) (2,3)
        prop_assert!(common::frobenius(&m[4].a, &(f[1].inverse() * f[3])) < 1e-12);
        prop_assert!(common::frobenius(&m[4].b, &(c[1] * c[3].inverse())) < 1e-12);
        let m = motions_from_poses(f, c, Setup::EyeToHand, PairSelection::All).unwrap();
        prop_assert!(common::frobenius(&m[4].a, &(f[1] * f[3].inverse())) < 1e-12);
        prop_assert!(common::frobenius(&m[4].b, &(c[1] * c[3].inverse())) < 1e-12);
    }

    /// Motions given directly keep their order and index: from = to = k.
    #[test]
    fn motions_from_pairs_keeps_order(seed in any::<u64>()) {
        let mut rng = Rng::new(seed);
        let a: Vec<_> = (0..5).map(|_| rng.isometry(0.5)).collect();
        let b: Vec<_> = (0..5).map(|_| rng.isometry(0.5)).collect();
        let m = motions_from_pairs(&a, &b).unwrap();
        for (k, m) in m.iter().enumerate() {
            prop_assert_eq!((m.a, m.b, m.from, m.to), (a[k], b[k], k, k));
        }
    }
}
