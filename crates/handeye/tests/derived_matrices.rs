//! The linear systems the solvers are built on: Zhang's `H_l x_r = H_r x_d` blocks and normal
//! matrices, and Daniilidis' `6n x 8` matrix T with its two-dimensional null space.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use handeye::conditioning::{singular_values, system_gram};
use handeye::geometry::DualQuat;
use handeye::motion::motions_from_poses;
use handeye::sim::exact_rig;
use handeye::solvers::daniilidis::{motion_block, system_matrix};
use handeye::solvers::zhang::{h_blocks, Normal};
use handeye::{Motion, PairSelection, Setup};
use nalgebra::{DMatrix, Matrix4, Vector4};
use proptest::prelude::*;

/// The dual quaternions of each motion, `b` negated when its scalar part's sign differs from a's.
fn aligned_pairs(motions: &[Motion]) -> Vec<(DualQuat, DualQuat)> {
    motions
        .iter()
        .map(|m| {
            let a = DualQuat::from_isometry(&m.a);
            let b = DualQuat::from_isometry(&m.b);
            if a.real.w * b.real.w < 0.0 {
                (a, b.neg())
            } else {
                (a, b)
            }
        })
        .collect()
}

fn exact_motions(seed: u64, n: usize, setup: Setup) -> (Vec<Motion>, DualQuat) {
    let rig = exact_rig(seed, n, setup);
    let motions = motions_from_poses(&rig.base_t_flange, &rig.camera_t_target, setup, PairSelection::All).unwrap();
    (motions, DualQuat::from_isometry(&rig.x))
}

/// `H_l`, `H_r` stacked explicitly (8n x 4 each).
fn stacked(pairs: &[(DualQuat, DualQuat)]) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut h_l = DMatrix::zeros(8 * pairs.len(), 4);
    let mut h_r = DMatrix::zeros(8 * pairs.len(), 4);
    for (k, (a, b)) in pairs.iter().enumerate() {
        let (l, r) = h_blocks(a, b);
        h_l.view_mut((8 * k, 0), (8, 4)).copy_from(&l);
        h_r.view_mut((8 * k, 0), (8, 4)).copy_from(&r);
    }
    (h_l, h_r)
}

fn to4(m: &DMatrix<f64>) -> Matrix4<f64> {
    Matrix4::from_iterator(m.iter().copied())
}

proptest! {
    #![proptest_config(common::config(64))]

    /// h_blocks: H_l x_r = H_r x_d for X's dual quaternion, on every sign-aligned motion.
    #[test]
    fn zhang_blocks_hold_for_true_x(seed in any::<u64>(), setup in prop_oneof![Just(Setup::EyeInHand), Just(Setup::EyeToHand)]) {
        let (motions, x) = exact_motions(seed, 6, setup);
        let (x_r, x_d) = (x.to_vec8_wxyz().fixed_rows::<4>(0).into_owned(), x.to_vec8_wxyz().fixed_rows::<4>(4).into_owned());
        for (a, b) in aligned_pairs(&motions) {
            let (h_l, h_r) = h_blocks(&a, &b);
            prop_assert!((h_l * x_r - h_r * x_d).norm() < 1e-12);
            // The real-part rows vanish on x_r by themselves: H_r's null direction is x_r.
            prop_assert!((h_r * x_r).norm() < 1e-12);
            // and the blocks are not trivially zero
            prop_assert!(h_l.norm() > 1e-3);
        }
    }

    /// The same blocks fail for a wrong X (the identity can only fail the test honestly).
    #[test]
    fn zhang_blocks_reject_wrong_x(seed in any::<u64>()) {
        let (motions, x) = exact_motions(seed, 4, Setup::EyeInHand);
        let wrong = DualQuat::from_isometry(&(handeye::sim::Rng::new(seed ^ 1).isometry(0.2)));
        let residual = |dq: &DualQuat| -> f64 {
            let v = dq.to_vec8_wxyz();
            let (x_r, x_d) = (v.fixed_rows::<4>(0).into_owned(), v.fixed_rows::<4>(4).into_owned());
            aligned_pairs(&motions).iter().map(|(a, b)| { let (l, r) = h_blocks(a, b); (l * x_r - r * x_d).norm() }).sum()
        };
        prop_assert!(residual(&x) < 1e-11);
        prop_assert!(residual(&wrong) > 1e-3);
    }

    /// motion_block(a, b) (q_r, q_d) = 0 for X's dual quaternion (Daniilidis eq. 31).
    #[test]
    fn daniilidis_block_annihilates_true_x(seed in any::<u64>(), setup in prop_oneof![Just(Setup::EyeInHand), Just(Setup::EyeToHand)]) {
        let (motions, x) = exact_motions(seed, 6, setup);
        let x8 = x.to_vec8_wxyz();
        for (a, b) in aligned_pairs(&motions) {
            let block = motion_block(&a, &b);
            prop_assert!((block * x8).norm() < 1e-12);
            prop_assert!(block.norm() > 1e-3);
        }
    }

    /// Normal::new accumulates G_l = H_l^T H_l, G_r = H_r^T H_r (through its truncated
    /// pseudo-inverse) and C = H_l^T H_r of the explicitly stacked H_l, H_r.
    #[test]
    fn normal_matrices_equal_stacked_products(seed in any::<u64>(), n in 3usize..=10) {
        let (motions, _) = exact_motions(seed, n, Setup::EyeInHand);
        let pairs = aligned_pairs(&motions);
        let (h_l, h_r) = stacked(&pairs);
        let g_l = to4(&(h_l.transpose() * &h_l));
        let g_r = to4(&(h_r.transpose() * &h_r));
        let c = to4(&(h_l.transpose() * &h_r));
        let normal = Normal::new(&pairs).unwrap();
        let scale = g_l.norm();
        prop_assert!((normal.g_l - g_l).norm() < 1e-12 * scale);
        prop_assert!((normal.c - c).norm() < 1e-12 * scale);
        prop_assert!((normal.g_l_inv * g_l - Matrix4::identity()).norm() < 1e-9);
        let p = normal.g_r_pinv;
        // Moore-Penrose conditions of the pseudo-inverse of the (rank-3) G_r.
        prop_assert!((p * g_r * p - p).norm() < 1e-9 * p.norm());
        prop_assert!((g_r * p * g_r - g_r).norm() < 1e-9 * g_r.norm());
        prop_assert!((g_r * p - (g_r * p).transpose()).norm() < 1e-9);
        // rank 3: G_r P is the projector onto x_r's orthogonal complement
        prop_assert!(((g_r * p).trace() - 3.0).abs() < 1e-9);
    }

    /// On exact data the true x_r is the fixed point of the iteration: K x_r = x_r, and
    /// eq. (32) returns the true x_d from it.
    #[test]
    fn iteration_fixed_point_is_true_x(seed in any::<u64>()) {
        let (motions, x) = exact_motions(seed, 6, Setup::EyeToHand);
        let normal = Normal::new(&aligned_pairs(&motions)).unwrap();
        let v = x.to_vec8_wxyz();
        let (x_r, x_d): (Vector4<f64>, Vector4<f64>) = (v.fixed_rows::<4>(0).into_owned(), v.fixed_rows::<4>(4).into_owned());
        prop_assert!((normal.iteration_matrix() * x_r - x_r).norm() < 1e-9);
        prop_assert!((normal.dual_from_real(&x_r) - x_d).norm() < 1e-9);
        prop_assert!((normal.real_from_dual(&x_d) - x_r).norm() < 1e-9);
        let dominant = normal.dominant_real_part().unwrap();
        let cos = dominant.dot(&x_r).abs() / dominant.norm();
        prop_assert!((cos - 1.0).abs() < 1e-9, "dominant eigenvector is not x_r: cos {cos}");
    }

    /// system_matrix: 6n rows, T x8 = 0, singular values s6 > 0 = s7 = s8.
    #[test]
    fn daniilidis_system_has_two_dimensional_null_space(seed in any::<u64>(), n in 3usize..=10,
            setup in prop_oneof![Just(Setup::EyeInHand), Just(Setup::EyeToHand)]) {
        let (motions, x) = exact_motions(seed, n, setup);
        let t = system_matrix(&motions);
        prop_assert_eq!(t.nrows(), 6 * motions.len());
        prop_assert_eq!(t.ncols(), 8);
        let x8 = x.to_vec8_wxyz();
        prop_assert!((&t * DMatrix::from_column_slice(8, 1, x8.as_slice())).norm() < 1e-10);
        let s = t.clone().svd(false, false).singular_values;
        prop_assert!(s[5] > 1e-3 * s[0], "s6 = {} (s1 = {})", s[5], s[0]);
        prop_assert!(s[6] < 1e-10 * s[0] && s[7] < 1e-10 * s[0], "s7 = {}, s8 = {}", s[6], s[7]);
    }

    /// system_gram(motions) = T^T T of system_matrix(motions), on exact and noisy data.
    #[test]
    fn daniilidis_gram_is_t_transpose_t(seed in any::<u64>(), n in 3usize..=10, noisy in any::<bool>()) {
        let rig = exact_rig(seed, n, Setup::EyeToHand);
        let rig = if noisy { common::with_camera_noise(&rig, seed ^ 7, 1e-2, 1e-2) } else { rig };
        let motions = motions_from_poses(&rig.base_t_flange, &rig.camera_t_target, rig.setup, PairSelection::All).unwrap();
        let t = system_matrix(&motions);
        let explicit = t.transpose() * &t;
        let gram = system_gram(&motions);
        let diff = (DMatrix::from_column_slice(8, 8, gram.as_slice()) - &explicit).norm();
        prop_assert!(diff < 1e-12 * explicit.norm(), "|G - T^T T| = {diff:e}");
    }

    /// singular_values(motions) are T's singular values (nalgebra SVD), largest first.
    #[test]
    fn daniilidis_singular_values_match_svd(seed in any::<u64>(), n in 3usize..=10) {
        let rig = common::with_camera_noise(&exact_rig(seed, n, Setup::EyeInHand), seed ^ 3, 1e-3, 1e-3);
        let motions = motions_from_poses(&rig.base_t_flange, &rig.camera_t_target, rig.setup, PairSelection::All).unwrap();
        let s = singular_values(&motions);
        let svd = system_matrix(&motions).svd(false, false).singular_values;
        prop_assert_eq!(s.len(), 8);
        prop_assert!(s.windows(2).all(|w| w[0] >= w[1]));
        for k in 0..8 {
            // through the Gram matrix the small ones are only accurate to sqrt(eps) s_1
            prop_assert!((s[k] - svd[k]).abs() < 1e-7 * svd[0], "s{} = {} vs {}", k + 1, s[k], svd[k]);
        }
        prop_assert!(s[5] > 1e-3 * s[0] && s[6] > 0.0);
    }
}
