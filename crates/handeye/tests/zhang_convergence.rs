//! Convergence of the "zhang" iteration (seed 000 eqs. 32-33) on precise data.
//!
//! The iteration used to stall on low-noise data: `H_r^+` of eq. (32) was applied as the explicit
//! matrix `(H_r^T H_r)^+`, whose entries grow as `1 / s_4^2` (`s_4`, the fourth singular value of
//! `H_r`, is of the order of the rotation noise), so every product rounded to `eps / s_4^2` in all
//! directions and the change between iterates never fell below about 1e-9 (1% of seed 000's
//! noise) or 1e-7 (0.1%): the default tolerance 1e-10 was not met. These tests run seed 000's
//! simulation at 1%, 0.1% and 0.01% of its noise and on exact data, and check that the iteration
//! converges there as fast as at the paper's noise, to the closed form and to within the noise
//! of Daniilidis' solution; and that a real non-convergence (an iteration cap, or motions whose
//! axes are nearly parallel so that the power iteration crawls) is still reported.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{frobenius, rotation_error_deg, translation_error_mm};
use handeye::geometry::quat::skew;
use handeye::geometry::se3::isometry;
use handeye::geometry::DualQuat;
use handeye::sim::{exact_rig, Rng};
use handeye::solvers::zhang::Normal;
use handeye::solvers::{solve, Method, Solution, SolveOptions};
use handeye::{Error, Motion, PairSelection};
use nalgebra::{Isometry3, Matrix3, Unit, UnitQuaternion, Vector3, Vector4};

/// Seed 000's rotation noise bound |dv| (rad) and translation noise sigma (m).
const PAPER_ROTATION_NOISE: f64 = 0.035;
const PAPER_TRANSLATION_NOISE: f64 = 0.002;

/// Seeds per noise level.
const TRIALS: u64 = 200;

/// Seed 000's X: the printed matrix, projected to the nearest rotation (it is not orthonormal to
/// four decimals), as in `benchmarks/seed000_table1.py`.
fn paper_x() -> Isometry3<f64> {
    let r = Matrix3::new(0.7436, -0.6667, -0.0513, -0.3590, -0.3333, -0.8718, 0.5641, 0.6667, -0.4872);
    isometry(UnitQuaternion::from_matrix(&r), Vector3::new(0.7822, 0.1513, -0.4811))
}

fn unit(rng: &mut Rng) -> Unit<Vector3<f64>> {
    loop {
        let v = rng.normal_vector(1.0);
        if v.norm() > 1e-3 {
            return Unit::new_normalize(v);
        }
    }
}

/// Seed 000's simulation at `scale` times its noise, as `benchmarks/seed000_table1.py` runs it:
/// the paper's X; 5 motions, `t_A` uniform in a 0.25 m cube, `R_A` about a random axis by up to
/// 90 deg; `B = X^-1 A X`; then `dR = I + [dv x]` (uniform direction, `|dv|` uniform below
/// `0.035 scale`, projected to SO(3)) on the left of `R_A` and of `R_B`, and `N(0, (0.002
/// scale)^2)` on every translation component. The motions (everything but the noise) do not
/// depend on `scale`.
fn paper_motions(seed: u64, scale: f64) -> Vec<Motion> {
    let mut motion_rng = Rng::new(seed);
    let mut noise_rng = Rng::new(seed ^ 0x5eed_0000);
    let x = paper_x();
    (0..5)
        .map(|k| {
            let axis = unit(&mut motion_rng);
            let angle = motion_rng.uniform() * std::f64::consts::FRAC_PI_2;
            let t =
                Vector3::new(motion_rng.uniform(), motion_rng.uniform(), motion_rng.uniform()) - Vector3::repeat(0.5);
            let a = isometry(UnitQuaternion::from_axis_angle(&axis, angle), t * 0.25);
            let b = x.inverse() * a * x;
            let mut noisy = |m: &Isometry3<f64>| {
                let dv = unit(&mut noise_rng).into_inner() * (noise_rng.uniform() * PAPER_ROTATION_NOISE * scale);
                let dr = UnitQuaternion::from_matrix(&(Matrix3::identity() + skew(&dv)));
                isometry(
                    dr * m.rotation,
                    m.translation.vector + noise_rng.normal_vector(PAPER_TRANSLATION_NOISE * scale),
                )
            };
            Motion { a: noisy(&a), b: noisy(&b), from: k, to: k }
        })
        .collect()
}

/// The default start, and the identity start of the paper's experiments (and of the benchmark),
/// with the benchmark's iteration cap (one motion set in 200 crawls even on exact data, see
/// `precise_data_converges_as_fast_as_noisy_data`) and the default tolerance 1e-10.
fn starts() -> [(&'static str, SolveOptions); 2] {
    let options = SolveOptions { max_iterations: 1000, ..SolveOptions::default() };
    let identity = SolveOptions { initial_rotation: Some(UnitQuaternion::identity()), ..options.clone() };
    [("default start", options), ("identity start", identity)]
}

fn zhang(motions: &[Motion], options: &SolveOptions, what: &str) -> Solution {
    solve(Method::Zhang, motions, options).unwrap_or_else(|e| panic!("{what}: {e}"))
}

fn iterations(motions: &[Motion], options: &SolveOptions, what: &str) -> usize {
    zhang(motions, options, what).iterations.expect("zhang iterates")
}

/// Sign-aligned dual quaternions of the motions (rotations below 90 deg plus noise: the real
/// scalar parts are above cos 45 deg, so their signs decide).
fn aligned_pairs(motions: &[Motion]) -> Vec<(DualQuat, DualQuat)> {
    motions
        .iter()
        .map(|m| {
            let (a, b) = (DualQuat::from_isometry(&m.a), DualQuat::from_isometry(&m.b));
            if a.real.w * b.real.w < 0.0 {
                (a, b.neg())
            } else {
                (a, b)
            }
        })
        .collect()
}

/// The solver's change measure: the 8-vector distance up to sign, dual part over `length`.
fn change(a: &DualQuat, b: &DualQuat, length: f64) -> f64 {
    let v = |q: &DualQuat| DualQuat { real: q.real, dual: q.dual / length }.to_vec8_wxyz();
    (v(a) - v(b)).norm().min((v(a) + v(b)).norm())
}

#[test]
fn precise_data_converges_and_agrees_with_daniilidis() {
    // 1% and 0.1% of seed 000's noise (|dv| < 0.35 and 0.035 mrad, 20 and 2 um): every trial
    // converges at the default tolerance, and X is within the noise of Daniilidis' X and of the
    // truth: rotations within a few times the rotation noise, translations within a few times
    // the translation noise plus the rotation noise over X's lever arm (|t_X| = 0.93 m).
    // Before the fix, 22 and 1 of these 200 trials converged (default start, cap 100).
    let x_true = paper_x();
    for scale in [1e-2, 1e-3] {
        let rotation_noise = (PAPER_ROTATION_NOISE * scale).to_degrees();
        let translation_noise =
            (PAPER_TRANSLATION_NOISE + PAPER_ROTATION_NOISE * x_true.translation.vector.norm()) * scale * 1e3; // mm
        for seed in 0..TRIALS {
            let motions = paper_motions(seed, scale);
            let d = solve(Method::Daniilidis, &motions, &SolveOptions::default()).unwrap();
            for (start, options) in starts() {
                let what = format!("scale {scale} seed {seed} {start}");
                let z = zhang(&motions, &options, &what);
                let (rot_d, trans_d) = (rotation_error_deg(&z.x, &d.x), translation_error_mm(&z.x, &d.x));
                let (rot, trans) = (rotation_error_deg(&z.x, &x_true), translation_error_mm(&z.x, &x_true));
                assert!(rot_d < 2.0 * rotation_noise, "{what}: {rot_d:e} deg from daniilidis");
                assert!(trans_d < 2.0 * translation_noise, "{what}: {trans_d:e} mm from daniilidis");
                assert!(rot < 4.0 * rotation_noise, "{what}: {rot:e} deg from the truth");
                assert!(trans < 4.0 * translation_noise, "{what}: {trans:e} mm from the truth");
            }
        }
    }
}

#[test]
fn precise_data_converges_as_fast_as_noisy_data() {
    // The convergence rate is a property of the motions (the eigenvalue ratio of the iteration
    // matrix), not of the noise: on the same motions with 10% down to 0.01% of the paper's noise,
    // and without noise, the iteration takes at most a few more iterations than at the paper's
    // noise, and with the default options it converges exactly where it does at the paper's
    // noise (one motion set of the 200 crawls at every noise level).
    let mut total = 0;
    let mut converged = 0;
    for seed in 0..TRIALS {
        let noisy = paper_motions(seed, 1.0);
        let defaults = solve(Method::Zhang, &noisy, &SolveOptions::default());
        if let Ok(s) = &defaults {
            total += s.iterations.unwrap();
            converged += 1;
        }
        for scale in [1e-1, 1e-2, 1e-3, 1e-4, 0.0] {
            let precise = paper_motions(seed, scale);
            for (start, options) in starts() {
                let what = format!("seed {seed} {start}");
                let (n_noisy, n_precise) = (iterations(&noisy, &options, &what), iterations(&precise, &options, &what));
                assert!(
                    n_precise <= n_noisy + 3,
                    "{what} scale {scale}: {n_precise} iterations, {n_noisy} at the paper's noise"
                );
            }
            let precise_defaults = solve(Method::Zhang, &precise, &SolveOptions::default());
            assert_eq!(precise_defaults.is_ok(), defaults.is_ok(), "seed {seed} scale {scale}: {precise_defaults:?}");
        }
    }
    // Ordinary data: as many iterations as before the fix (3357 in 199 converged trials).
    assert_eq!(converged, TRIALS - 1);
    assert!(total <= 3357, "{total} iterations at the paper's noise");
}

#[test]
fn precise_data_matches_the_closed_form() {
    // The iteration's limit is the closed form's dominant eigenvector, on precise data as on
    // noisy data (tests/solvers.rs): equal X to 1e-9. Before the fix they differed by 2e-9 and
    // more at 1% of the paper's noise where the iteration converged at all, and the closed form
    // itself moved by up to 5e-5 at 0.01%, where (H_r^T H_r)^+ has entries of 1e9.
    for scale in [1e-2, 1e-3, 1e-4] {
        for seed in 0..TRIALS {
            let motions = paper_motions(seed, scale);
            let closed = solve(Method::ZhangClosedForm, &motions, &SolveOptions::default()).unwrap();
            for (start, options) in starts() {
                let what = format!("scale {scale} seed {seed} {start}");
                let diff = frobenius(&zhang(&motions, &options, &what).x, &closed.x);
                assert!(diff <= 1e-9, "{what}: |X_iter - X_closed| = {diff:e}");
            }
        }
    }
}

#[test]
fn iteration_settles_to_rounding_on_precise_data() {
    // Run eqs. (32)-(33) far past convergence through `Normal`: the change between iterates ends
    // at rounding (1e-16, here below 1e-13), not at a floor that grows as the noise shrinks (it
    // was about 1e-9 at 1% of the paper's noise and 1e-7 at 0.1%).
    for scale in [1e-2, 1e-3, 1e-4] {
        for seed in 0..20 {
            let motions = paper_motions(seed, scale);
            let length = motions.iter().map(|m| m.a.translation.vector.norm()).sum::<f64>() / motions.len() as f64;
            let normal = Normal::new(&aligned_pairs(&motions)).unwrap();
            let mut q_r = Vector4::new(1.0, 0.0, 0.0, 0.0);
            let mut previous = normal.unit_estimate(&q_r).unwrap();
            let mut last = f64::INFINITY;
            for _ in 0..500 {
                q_r = normal.real_from_dual(&normal.dual_from_real(&q_r)); // eqs. (32), (33)
                q_r /= q_r.norm();
                let current = normal.unit_estimate(&q_r).unwrap();
                last = change(&current, &previous, length);
                previous = current;
            }
            assert!(last < 1e-13, "scale {scale} seed {seed}: the change stalls at {last:e}");
            // the estimate is the data's (noisy) X, not a degenerate one
            let x = previous.to_isometry().unwrap();
            assert!(rotation_error_deg(&x, &paper_x()) < 4.0 * (PAPER_ROTATION_NOISE * scale).to_degrees());
        }
    }
}

#[test]
fn exact_data_converges() {
    // No noise: seed 000's simulation and the 12-pose rigs of the other tests, both setups, from
    // every start; X to 1e-9.
    for seed in 0..TRIALS {
        let motions = paper_motions(seed, 0.0);
        for (start, options) in starts() {
            let x = zhang(&motions, &options, &format!("seed {seed} {start}")).x;
            assert!(frobenius(&x, &paper_x()) <= 1e-9, "seed {seed} {start}");
        }
    }
    for seed in 0..20 {
        for setup in common::SETUPS {
            let rig = exact_rig(seed, 12, setup);
            let motions = handeye::motion::motions_from_poses(
                &rig.base_t_flange,
                &rig.camera_t_target,
                setup,
                PairSelection::All,
            )
            .unwrap();
            let z = zhang(&motions, &SolveOptions::default(), &format!("rig {seed} {setup}"));
            assert!(frobenius(&z.x, &rig.x) <= 1e-9, "rig {seed} {setup}");
        }
    }
}

#[test]
fn iteration_cap_is_still_reported() {
    // An iteration that has not met its stopping rule is NotConverged, whatever the noise: one
    // iteration on noisy, precise and exact data; five on precise data (the change falls about
    // 5x per iteration from order 1, so five are far from 1e-10).
    for seed in 0..20 {
        for scale in [1.0, 1e-2, 1e-3, 0.0] {
            let motions = paper_motions(seed, scale);
            let options = SolveOptions { max_iterations: 1, ..SolveOptions::default() };
            match solve(Method::Zhang, &motions, &options) {
                Err(Error::NotConverged { iterations: 1, change }) => assert!(change > 1e-10),
                other => panic!("seed {seed} scale {scale}: expected NotConverged, got {other:?}"),
            }
        }
        let motions = paper_motions(seed, 1e-3);
        let options = SolveOptions { max_iterations: 5, ..SolveOptions::default() };
        match solve(Method::Zhang, &motions, &options) {
            Err(Error::NotConverged { iterations: 5, change }) => assert!(change > 1e-8, "seed {seed}: {change:e}"),
            other => panic!("seed {seed}: expected NotConverged, got {other:?}"),
        }
    }
}

/// Motions rotating about axes within about `spread` rad of one direction, with 10 urad / 10 um
/// of camera noise: the iteration matrix's two largest eigenvalues are close, so it converges
/// slowly, like a power iteration with a small gap.
fn nearly_parallel_motions(seed: u64, spread: f64) -> Vec<Motion> {
    let mut rng = Rng::new(seed);
    let x = paper_x();
    (0..5)
        .map(|k| {
            let axis = Unit::new_normalize(Vector3::z() + rng.normal_vector(spread));
            let t = Vector3::new(rng.uniform(), rng.uniform(), rng.uniform()) - Vector3::repeat(0.5);
            let a = isometry(UnitQuaternion::from_axis_angle(&axis, 0.5 + rng.uniform()), t * 0.25);
            let b = x.inverse() * a * x;
            let dr = UnitQuaternion::from_scaled_axis(rng.normal_vector(1e-5));
            let b = isometry(dr * b.rotation, b.translation.vector + rng.normal_vector(1e-5));
            Motion { a, b, from: k, to: k }
        })
        .collect()
}

#[test]
fn slow_convergence_is_reported_not_converged() {
    // A real non-convergence on precise data: nearly parallel axes make the iteration crawl. At
    // the default cap it is NotConverged, with a change that is small (4e-5 down to 3e-9) but
    // still falling, and rightly so: the iterate at the cap is farther from the iteration's limit
    // (the closed form) than its last step and than the tolerance, and given enough iterations
    // it does get there. A stopping rule that took a small change for convergence would not.
    for seed in 0..6 {
        let motions = nearly_parallel_motions(seed, 0.1);
        let change = match solve(Method::Zhang, &motions, &SolveOptions::default()) {
            Err(Error::NotConverged { iterations: 100, change }) => change,
            other => panic!("seed {seed}: expected NotConverged, got {:?}", other.map(|s| s.iterations)),
        };
        assert!(change < 1e-4, "seed {seed}: {change:e} (not the case of interest: a small change)");
        // The 100th iterate: the same run, stopped by a tolerance it just meets there.
        let at_cap = SolveOptions { tolerance: change, ..SolveOptions::default() };
        let stopped = zhang(&motions, &at_cap, &format!("seed {seed} at the cap"));
        assert_eq!(stopped.iterations, Some(100));
        let closed = solve(Method::ZhangClosedForm, &motions, &SolveOptions::default()).unwrap();
        let off = frobenius(&stopped.x, &closed.x);
        let tolerance = SolveOptions::default().tolerance;
        assert!(off > 2.0 * change && off > 10.0 * tolerance, "seed {seed}: {off:e} from the limit at the cap");
        let patient = SolveOptions { max_iterations: 100_000, ..SolveOptions::default() };
        let done = zhang(&motions, &patient, &format!("seed {seed} with 1e5 iterations"));
        assert!(done.iterations.unwrap() > 100);
        let remaining = frobenius(&done.x, &closed.x);
        assert!(
            remaining < off / 10.0,
            "seed {seed}: {remaining:e} from the limit after convergence, {off:e} at the cap"
        );
    }
}
