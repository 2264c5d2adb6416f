//! Solvers through the public pipeline: exact recovery for every method, setup and pair
//! selection; rotations near 180 deg; A/B swap; iteration versus closed form on noisy data.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{camera_matrices, frobenius, robot_matrices, rotation_error_deg, translation_error_mm};
use handeye::motion::motions_from_poses;
use handeye::sim::{exact_rig, Rig};
use handeye::{calibrate, solve_axxb, CalibrateOptions, Calibration, Method, PairSelection, Setup, SolveOptions};
use proptest::prelude::*;
use std::f64::consts::PI;
use std::str::FromStr;

const PAIRS: [PairSelection; 2] = [PairSelection::All, PairSelection::Consecutive];

fn options(method: Method, pairs: PairSelection) -> CalibrateOptions {
    CalibrateOptions { method, pairs, ..CalibrateOptions::plain(handeye::Method::Daniilidis) }
}

fn run(rig: &Rig, options: &CalibrateOptions) -> Calibration {
    calibrate(&robot_matrices(rig), &camera_matrices(rig), rig.setup, options)
        .unwrap_or_else(|e| panic!("{} {:?} {:?}: {e}", rig.setup, options.method, options.pairs))
}

/// The camera-noise rig of the iteration tests: 12 poses, 0.002 rad / 0.002 m.
fn noisy_rig(seed: u64, setup: Setup) -> Rig {
    common::with_camera_noise(&exact_rig(seed, 12, setup), seed.wrapping_add(1000), 0.002, 0.002)
}

#[test]
fn method_names_round_trip() {
    // FromStr(as_str(m)) = m for every method; only Zhang iterates.
    for m in Method::ALL {
        assert_eq!(Method::from_str(m.as_str()).unwrap(), m);
        assert_eq!(m.to_string(), m.as_str());
        assert_eq!(m.is_iterative(), m == Method::Zhang);
        assert_eq!(m.is_robot_world(), matches!(m, Method::Shah | Method::Li));
        assert!(!m.description().is_empty());
    }
}

proptest! {
    #![proptest_config(common::config(64))]

    /// Exact data: |X_est - X|_F <= 1e-9 for every method, setup and pair selection, N in 3..=20.
    #[test]
    fn exact_recovery(seed in any::<u64>(), n in 3usize..=20) {
        for setup in common::SETUPS {
            let rig = exact_rig(seed, n, setup);
            for pairs in PAIRS {
                for method in Method::ALL {
                    let cal = run(&rig, &options(method, pairs));
                    let err = frobenius(&cal.x, &rig.x);
                    prop_assert!(err <= 1e-9, "{setup} {pairs:?} {method}: |X_est - X| = {err:e}");
                    prop_assert_eq!(cal.method, method);
                    prop_assert_eq!(cal.setup, Some(setup));
                    prop_assert_eq!(cal.motion_pairs(), handeye::motion::pair_indices(n, pairs));
                    if method.is_robot_world() {
                        // Y is the fixed transform of the closure; A_i X = Y B_i for every pose.
                        let y = cal.solution.y.expect("robot-world methods return Y");
                        let y_true = match setup {
                            Setup::EyeInHand => rig.base_t_flange[0] * rig.x * rig.camera_t_target[0],
                            Setup::EyeToHand => rig.base_t_flange[0].inverse() * rig.x * rig.camera_t_target[0],
                        };
                        prop_assert!(frobenius(&y, &y_true) <= 1e-9, "{setup} {method}: Y");
                        let pose = cal.pose_residuals().expect("pose residuals");
                        prop_assert_eq!(pose.rotation.len(), n);
                        prop_assert!(pose.rotation.iter().chain(&pose.translation).all(|r| *r < 1e-9));
                    } else {
                        prop_assert!(cal.solution.y.is_none() && cal.pose_residuals().is_none());
                    }
                    let residuals = cal.residuals();
                    prop_assert!(residuals.rotation.iter().chain(&residuals.translation).all(|r| *r < 1e-9));
                }
            }
        }
    }

    /// A X = X B implies B X^-1 = X^-1 A: solve_axxb(B, A) returns X^-1, solve_axxb(A, B) X.
    #[test]
    fn swapping_a_and_b_inverts_x(seed in any::<u64>(), n in 3usize..=10) {
        let rig = exact_rig(seed, n, Setup::EyeInHand);
        let motions = motions_from_poses(&rig.base_t_flange, &rig.camera_t_target, rig.setup, PairSelection::All).unwrap();
        let a: Vec<_> = motions.iter().map(|m| m.a.to_homogeneous()).collect();
        let b: Vec<_> = motions.iter().map(|m| m.b.to_homogeneous()).collect();
        for method in Method::ALL.into_iter().filter(|m| !m.is_robot_world()) {
            let opts = options(method, PairSelection::All);
            let forward = solve_axxb(&a, &b, &opts).unwrap();
            prop_assert!(frobenius(&forward.x, &rig.x) <= 1e-9, "{method}");
            prop_assert_eq!(forward.setup, None);
            let swapped = solve_axxb(&b, &a, &opts).unwrap();
            prop_assert!(frobenius(&swapped.x, &rig.x.inverse()) <= 1e-9, "{method}");
        }
    }
}

proptest! {
    #![proptest_config(common::config(32))]

    /// Consecutive motions rotating by 179.9 deg or 180 deg - 1e-9 (scalar parts 8.7e-4 and
    /// 5e-10, still above rounding): every method recovers X exactly.
    #[test]
    fn exact_recovery_near_half_turn(seed in any::<u64>(), n in 4usize..=12, which in 0usize..2) {
        let angle = [179.9f64.to_radians(), PI - 1e-9][which];
        for setup in common::SETUPS {
            let rig = common::half_turn_rig(seed, n, setup, angle);
            // the construction really produces half turns
            let a0 = rig.base_t_flange[0].inverse() * rig.base_t_flange[1];
            prop_assert!((a0.rotation.angle() - angle).abs() < 1e-9);
            for pairs in PAIRS {
                for method in Method::ALL {
                    let cal = run(&rig, &options(method, pairs));
                    let err = frobenius(&cal.x, &rig.x);
                    prop_assert!(err <= 1e-9, "{setup} {pairs:?} {method} angle {angle}: |X_est - X| = {err:e}");
                }
            }
        }
    }
}

#[test]
fn noisy_half_turns_among_general_motions() {
    // 179.9 deg consecutive motions with 2 mrad noise (scalar-part signs decided by noise) among
    // the general motions of PairSelection::All: the re-signing pass of Daniilidis fixes them.
    for seed in 0..20 {
        let rig = common::half_turn_rig(seed, 8, Setup::EyeInHand, 179.9f64.to_radians());
        let rig = common::with_camera_noise(&rig, seed + 7, 0.002, 0.002);
        let cal = run(&rig, &options(Method::Daniilidis, PairSelection::All));
        assert!(rotation_error_deg(&cal.x, &rig.x) < 0.5, "seed {seed}: {} deg", rotation_error_deg(&cal.x, &rig.x));
        assert!(
            translation_error_mm(&cal.x, &rig.x) < 10.0,
            "seed {seed}: {} mm",
            translation_error_mm(&cal.x, &rig.x)
        );
    }
}

/// Runs every method, setup and pair selection on `rig_for(seed, setup)` for seeds 0..10 and
/// lists the runs that returned Ok with an X more than `max_rotation_deg` (rotation) or
/// `max_frobenius` (|X_est - X|_F) from the truth.
fn wrong_but_ok(rig_for: impl Fn(u64, Setup) -> Rig, max_rotation_deg: f64, max_frobenius: f64) -> Vec<String> {
    let mut wrong = Vec::new();
    for seed in 0..10 {
        for setup in common::SETUPS {
            let rig = rig_for(seed, setup);
            for pairs in PAIRS {
                for method in Method::ALL {
                    let opts = options(method, pairs);
                    // An Err is an acceptable answer; a confident wrong X is not.
                    if let Ok(cal) = calibrate(&robot_matrices(&rig), &camera_matrices(&rig), setup, &opts) {
                        let (deg, err) = (rotation_error_deg(&cal.x, &rig.x), frobenius(&cal.x, &rig.x));
                        if deg > max_rotation_deg || err > max_frobenius {
                            wrong.push(format!("seed {seed} {setup} {pairs:?} {method}: rotation off by {deg:.1} deg"));
                        }
                    }
                }
            }
        }
    }
    wrong
}

// Regression: exact 180 deg motions leave the real scalar parts at ~1e-17, so the real-part sign
// rule alone is decided by rounding; every method once returned Ok with X 100-180 deg off (e.g.
// seed 4, n = 4, eye_in_hand, All). The dual scalar parts (translation along the axis) decide.
#[test]
fn exact_recovery_with_exact_half_turns() {
    let wrong = wrong_but_ok(|seed, setup| common::half_turn_rig(seed, 4, setup, PI), 1e-6, 1e-9);
    assert!(wrong.is_empty(), "{} confident wrong answers:\n{}", wrong.len(), wrong.join("\n"));
}

// Regression: the same with 179.9 deg motions and 2 mrad / 2 mm camera noise, where noise decides
// the real scalar signs (once off by up to 180 deg, e.g. seed 1, n = 8, eye_in_hand, Consecutive).
#[test]
fn noisy_recovery_near_half_turn() {
    let rig_for = |seed: u64, setup| {
        common::with_camera_noise(&common::half_turn_rig(seed, 8, setup, 179.9f64.to_radians()), seed + 7, 0.002, 0.002)
    };
    let wrong = wrong_but_ok(rig_for, 2.0, f64::INFINITY);
    assert!(wrong.is_empty(), "{} confident wrong answers:\n{}", wrong.len(), wrong.join("\n"));
}

/// Pure half turns about axes through the flange origin: both scalar parts of every motion vanish
/// (no rotation angle and no translation along the axis to compare), the fully ambiguous case;
/// the signs must come from an estimate of X. X = flange_T_camera is still unique.
#[test]
fn exact_recovery_with_pure_half_turns() {
    use handeye::geometry::se3::isometry;
    use nalgebra::{UnitQuaternion, Vector3};
    for seed in 0..10u64 {
        let mut rng = handeye::sim::Rng::new(seed);
        let x = rng.isometry(0.2);
        let base_t_target = rng.isometry(0.5);
        let mut flange = rng.isometry(0.5);
        let mut robot = vec![flange];
        for _ in 0..5 {
            let axis = nalgebra::Unit::new_normalize(rng.normal_vector(1.0));
            flange *= isometry(UnitQuaternion::from_axis_angle(&axis, PI), Vector3::zeros());
            robot.push(flange);
        }
        let camera: Vec<_> = robot.iter().map(|b| x.inverse() * b.inverse() * base_t_target).collect();
        let rm: Vec<_> = robot.iter().map(|t| t.to_homogeneous()).collect();
        let cm: Vec<_> = camera.iter().map(|t| t.to_homogeneous()).collect();
        for pairs in [PairSelection::Consecutive, PairSelection::All] {
            for method in Method::ALL {
                let cal = calibrate(&rm, &cm, Setup::EyeInHand, &options(method, pairs));
                if matches!(method, Method::AndreffScale | Method::Li) {
                    // Pure rotations carry no robot translation to compare the camera's with: the
                    // linear systems of andreff_scale and li lose their scale, and must say so
                    // instead of guessing (the other methods solve rotation first and need none).
                    let err = cal.expect_err("no scale here");
                    assert!(
                        matches!(err, handeye::Error::DegenerateMotion { .. }) && err.to_string().contains("scale")
                    );
                    continue;
                }
                match cal {
                    Ok(c) => {
                        let diff = frobenius(&c.x, &x);
                        assert!(diff <= 1e-8, "seed {seed} {pairs:?} {method}: |X_est - X| = {diff:e}");
                    }
                    Err(e) => panic!("seed {seed} {pairs:?} {method}: unexpected error {e}"),
                }
            }
        }
    }
}

// ---------------------------------------------------------------- iteration vs closed form

#[test]
fn zhang_iteration_matches_closed_form_on_noisy_data() {
    // The iteration's fixed point is the closed form's dominant eigenvector: equal X to 1e-8.
    for seed in 0..20 {
        for setup in common::SETUPS {
            let rig = noisy_rig(seed, setup);
            let iterative = run(&rig, &options(Method::Zhang, PairSelection::All));
            let closed = run(&rig, &options(Method::ZhangClosedForm, PairSelection::All));
            let diff = frobenius(&iterative.x, &closed.x);
            assert!(diff <= 1e-8, "seed {seed} {setup}: |X_iter - X_closed| = {diff:e}");
            assert_eq!(closed.solution.iterations, None);
            // and the data really are noisy
            assert!(frobenius(&closed.x, &rig.x) > 1e-5);
        }
    }
}

#[test]
fn zhang_reports_iterations_and_trace() {
    // iterations = Some(n), n <= 100, trace.len() = n, trace.last() = X.
    for seed in 0..20 {
        for setup in common::SETUPS {
            let rig = noisy_rig(seed, setup);
            let cal = run(&rig, &options(Method::Zhang, PairSelection::All));
            let n = cal.solution.iterations.expect("Zhang iterates");
            assert!((1..=100).contains(&n), "seed {seed}: {n} iterations");
            assert_eq!(cal.solution.trace.len(), n);
            assert_eq!(*cal.solution.trace.last().unwrap(), cal.x);
            assert_eq!(cal.solution.x, cal.x);
            // the trace approaches X: its first entry is farther from X than its last
            assert!(frobenius(&cal.solution.trace[0], &cal.x) >= frobenius(&cal.solution.trace[n - 1], &cal.x));
            // without keep_trace there is no trace, and the same answer
            let mut quiet = options(Method::Zhang, PairSelection::All);
            quiet.solve.keep_trace = false;
            let q = run(&rig, &quiet);
            assert!(q.solution.trace.is_empty());
            assert_eq!(q.x, cal.x);
        }
    }
}

#[test]
fn zhang_warm_start_needs_no_more_iterations() {
    // Starting at the true rotation converges in no more iterations than the default start.
    for seed in 0..20 {
        for setup in common::SETUPS {
            let rig = noisy_rig(seed, setup);
            let cold = run(&rig, &options(Method::Zhang, PairSelection::All));
            let warm_options = CalibrateOptions {
                solve: SolveOptions { initial_rotation: Some(rig.x.rotation), ..SolveOptions::default() },
                ..options(Method::Zhang, PairSelection::All)
            };
            let warm = run(&rig, &warm_options);
            let (nc, nw) = (cold.solution.iterations.unwrap(), warm.solution.iterations.unwrap());
            assert!(nw <= nc, "seed {seed} {setup}: warm {nw} > cold {nc}");
            assert!(frobenius(&warm.x, &cold.x) <= 1e-8);
        }
    }
}

#[test]
fn zhang_warm_start_at_exact_solution_converges_at_once() {
    // On exact data the true rotation is the fixed point: a warm start there stops after one
    // iteration, while the default start needs several.
    for seed in 0..10 {
        let rig = exact_rig(seed, 8, Setup::EyeInHand);
        let cold = run(&rig, &options(Method::Zhang, PairSelection::All));
        let warm_options = CalibrateOptions {
            solve: SolveOptions { initial_rotation: Some(rig.x.rotation), ..SolveOptions::default() },
            ..options(Method::Zhang, PairSelection::All)
        };
        let warm = run(&rig, &warm_options);
        assert_eq!(warm.solution.iterations, Some(1), "seed {seed}");
        assert!(cold.solution.iterations.unwrap() > 1, "seed {seed}: the default start was already the answer");
        assert!(frobenius(&warm.x, &rig.x) <= 1e-9);
    }
}

#[test]
fn daniilidis_and_zhang_agree_on_noisy_data() {
    // Different costs, same data: both within a few mm / 0.5 deg of the truth and of each other.
    for seed in 0..20 {
        for setup in common::SETUPS {
            let rig = noisy_rig(seed, setup);
            let d = run(&rig, &options(Method::Daniilidis, PairSelection::All));
            let z = run(&rig, &options(Method::Zhang, PairSelection::All));
            for (name, x) in [("daniilidis", &d.x), ("zhang", &z.x)] {
                assert!(rotation_error_deg(x, &rig.x) < 0.5, "seed {seed} {setup} {name}");
                assert!(
                    translation_error_mm(x, &rig.x) < 5.0,
                    "seed {seed} {setup} {name}: {} mm",
                    translation_error_mm(x, &rig.x)
                );
            }
            assert!(rotation_error_deg(&d.x, &z.x) < 0.5);
            assert!(translation_error_mm(&d.x, &z.x) < 5.0);
        }
    }
}

proptest! {
    #![proptest_config(common::config(48))]

    /// andreff_scale on camera translations given in unknown units (true = s x given) recovers X
    /// in metres and the scale s, to 1e-9, in both setups.
    #[test]
    fn andreff_scale_recovers_x_and_the_scale(seed in any::<u64>(), n in 3usize..=15, log_scale in -3.0f64..3.0) {
        let s = 10f64.powf(log_scale);
        for setup in common::SETUPS {
            let rig = exact_rig(seed, n, setup);
            let robot = robot_matrices(&rig);
            let camera: Vec<_> = camera_matrices(&rig)
                .into_iter()
                .map(|mut m| {
                    for r in 0..3 {
                        m[(r, 3)] /= s;
                    }
                    m
                })
                .collect();
            let cal = calibrate(&robot, &camera, setup, &options(Method::AndreffScale, PairSelection::All)).unwrap();
            prop_assert!(frobenius(&cal.x, &rig.x) <= 1e-9, "{setup}: |X_est - X| = {:e}", frobenius(&cal.x, &rig.x));
            let got = cal.solution.scale.expect("andreff_scale reports the scale");
            prop_assert!((got / s - 1.0).abs() <= 1e-9, "{setup}: scale {got} vs {s}");
        }
    }
}

/// Half turns about three mutually perpendicular axes (the review's rig): the axis geometry says
/// nothing about their signs. With no flange translation X is genuinely not unique (several sign
/// sets fit exactly) and every method must raise; with a little translation the data decide, and
/// every method must find the truth.
#[test]
fn perpendicular_half_turns_are_either_solved_or_refused() {
    use handeye::geometry::se3::isometry;
    use nalgebra::{UnitQuaternion, Vector3};
    for seed in 0..6u64 {
        for shift in [0.0, 0.001, 0.05] {
            let mut rng = handeye::sim::Rng::new(seed);
            let x = rng.isometry(0.2);
            let base_t_target = rng.isometry(0.5);
            let g0 = rng.isometry(0.5);
            let mut robot = vec![g0];
            for axis in [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()] {
                let t = rng.normal_vector(1.0).normalize() * shift;
                robot.push(g0 * isometry(UnitQuaternion::from_axis_angle(&axis, PI), t));
            }
            let camera: Vec<_> = robot.iter().map(|b| x.inverse() * b.inverse() * base_t_target).collect();
            let rm: Vec<_> = robot.iter().map(|t| t.to_homogeneous()).collect();
            let cm: Vec<_> = camera.iter().map(|t| t.to_homogeneous()).collect();
            for pairs in [PairSelection::All, PairSelection::Consecutive] {
                for method in Method::ALL {
                    match calibrate(&rm, &cm, Setup::EyeInHand, &options(method, pairs)) {
                        Ok(c) => {
                            let err = frobenius(&c.x, &x);
                            assert!(err <= 1e-6, "seed {seed} shift {shift} {pairs:?} {method}: |X_est - X| = {err:e}");
                        }
                        Err(e) => assert!(
                            matches!(e, handeye::Error::DegenerateMotion { .. }),
                            "seed {seed} shift {shift} {pairs:?} {method}: {e}"
                        ),
                    }
                }
            }
        }
    }
}
