//! Robust calibration (seed 001 secs. 4.1-4.2): movement-pair selection and RANSAC on simulated
//! data built here (random poses with noise and corrupted robot poses; a continuous trajectory).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::conditioning::condition_number;
use handeye::geometry::quat::angle_between;
use handeye::geometry::se3::isometry;
use handeye::motion::motions_from_poses;
use handeye::robust::ransac::{ransac, RansacOptions};
use handeye::robust::selection::{
    count_for_fraction, preselect, rating, select_exhaustive, select_scalable, select_scalable_with, DEFAULT_MAX_ANGLE,
    DEFAULT_MIN_ANGLE,
};
use handeye::sim::{perturb, Rng};
use handeye::{calibrate, CalibrateOptions, Error, Method, Motion, PairSelection, Setup};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use std::time::Instant;

const ROT_NOISE: f64 = 0.5e-3; // rad
const TRANS_NOISE: f64 = 0.5e-3; // m

struct Data {
    x: Isometry3<f64>,
    robot: Vec<Isometry3<f64>>,
    camera: Vec<Isometry3<f64>>,
    corrupted: Vec<bool>,
}

/// `n` random eye-in-hand poses (rotations uniform on SO(3), so about varied axes), camera poses
/// that close the loop with noise, and `round(n * fraction)` robot poses corrupted by a 5 deg
/// rotation (even ones) or a 30 mm translation (odd ones).
fn random_data(seed: u64, n: usize, fraction: f64) -> Data {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.1);
    let fixed = rng.isometry(0.5);
    let truth: Vec<Isometry3<f64>> = (0..n).map(|_| rng.isometry(0.3)).collect();
    let camera: Vec<Isometry3<f64>> =
        truth.iter().map(|b| perturb(&(x.inverse() * b.inverse() * fixed), &mut rng, ROT_NOISE, TRANS_NOISE)).collect();
    let bad = (n as f64 * fraction).round() as usize;
    // Which poses: a seeded shuffle.
    let mut order: Vec<usize> = (0..n).collect();
    for t in 0..n {
        let r = t + (rng.next_u64() % (n - t) as u64) as usize;
        order.swap(t, r);
    }
    let mut corrupted = vec![false; n];
    let mut robot = truth.clone();
    for (k, &p) in order[..bad].iter().enumerate() {
        corrupted[p] = true;
        let dir = rng.normal_vector(1.0).normalize();
        robot[p] = if k % 2 == 0 {
            let dr = UnitQuaternion::from_scaled_axis(dir * 5f64.to_radians());
            isometry(dr * robot[p].rotation, robot[p].translation.vector)
        } else {
            isometry(robot[p].rotation, robot[p].translation.vector + dir * 0.030)
        };
    }
    Data { x, robot, camera, corrupted }
}

fn motions(d: &Data, pairs: PairSelection) -> Vec<Motion> {
    motions_from_poses(&d.robot, &d.camera, Setup::EyeInHand, pairs).unwrap()
}

fn errors(x: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    (
        angle_between(x.rotation.quaternion(), truth.rotation.quaternion()).to_degrees(),
        (x.translation.vector - truth.translation.vector).norm() * 1e3,
    )
}

#[test]
fn ransac_recovers_x_and_flags_bad_poses() {
    for (fraction, seed) in [(0.0, 11), (0.2, 12), (0.4, 13)] {
        let d = random_data(seed, 40, fraction);
        let m = motions(&d, PairSelection::All);
        let start = Instant::now();
        let r = ransac(&m, Method::Daniilidis, &RansacOptions { seed: 5, ..RansacOptions::default() }).unwrap();
        let elapsed = start.elapsed();
        let (er, et) = errors(&r.x, &d.x);
        let plain = handeye::solvers::solve(Method::Daniilidis, &m, &Default::default()).unwrap();
        let (pr, pt) = errors(&plain.x, &d.x);
        let bad = d.corrupted.iter().filter(|&&b| b).count();
        let flagged = d.corrupted.iter().zip(&r.pose_inliers).filter(|(&c, &ok)| c && !ok).count();
        let false_alarms = d.corrupted.iter().zip(&r.pose_inliers).filter(|(&c, &ok)| !c && !ok).count();
        println!(
            "outliers {:.0}%: ransac {er:.4} deg {et:.3} mm (plain daniilidis {pr:.3} deg {pt:.2} mm); \
             inlier motions {}/{}; bad poses flagged {flagged}/{bad}, false alarms {false_alarms}; samples {} \
             (required {}); thresholds {:.2e} rad {:.2e} m; {:.1} ms",
            fraction * 100.0,
            r.inlier_count(),
            m.len(),
            r.samples,
            r.samples_required,
            r.rotation_threshold,
            r.translation_threshold,
            elapsed.as_secs_f64() * 1e3
        );
        assert!(er < 0.2 && et < 2.0, "X error {er} deg {et} mm at {fraction}");
        assert_eq!(r.pose_inliers.len(), 40);
        if bad > 0 {
            assert!(flagged as f64 >= 0.9 * bad as f64, "recall {flagged}/{bad}");
        }
        assert!(false_alarms <= 2, "false alarms {false_alarms}");
    }
}

#[test]
fn ransac_is_deterministic_for_a_seed() {
    let d = random_data(21, 40, 0.3);
    let m = motions(&d, PairSelection::All);
    let options = RansacOptions { seed: 99, ..RansacOptions::default() };
    let a = ransac(&m, Method::Daniilidis, &options).unwrap();
    let b = ransac(&m, Method::Daniilidis, &options).unwrap();
    assert_eq!(a, b);
}

#[test]
fn ransac_on_few_movements_solves_every_sample_once() {
    // 6 poses, one bad: 15 movements, 105 distinct samples, fewer than the 178 random draws of the
    // automatic thresholds. Every sample is solved once (the degenerate ones skipped), so the
    // answer is the same for every seed and the bad pose is found.
    let d = random_data(41, 6, 1.0 / 6.0);
    let m = motions(&d, PairSelection::All);
    assert_eq!(m.len(), 15);
    let run = |seed| ransac(&m, Method::Daniilidis, &RansacOptions { seed, ..RansacOptions::default() }).unwrap();
    let a = run(1);
    assert!(a.samples <= 105 && a.samples >= 100, "{} samples", a.samples);
    for seed in [2, 3, 99] {
        assert_eq!(run(seed), a, "seed {seed}");
    }
    let flagged: Vec<usize> = (0..6).filter(|&p| !a.pose_inliers[p]).collect();
    let bad: Vec<usize> = (0..6).filter(|&p| d.corrupted[p]).collect();
    assert_eq!(flagged, bad);
}

#[test]
fn ransac_with_explicit_thresholds_and_other_inner_solver() {
    let d = random_data(31, 30, 0.2);
    let m = motions(&d, PairSelection::All);
    let options = RansacOptions {
        rotation_threshold: Some(5e-3),
        translation_threshold: Some(5e-3),
        seed: 3,
        ..RansacOptions::default()
    };
    let r = ransac(&m, Method::ParkMartin, &options).unwrap();
    let (er, et) = errors(&r.x, &d.x);
    assert!(er < 0.2 && et < 2.0, "{er} deg {et} mm");
    assert_eq!(r.rotation_threshold, 5e-3);
    // One threshold given, the other derived from the data.
    let half = RansacOptions { rotation_threshold: Some(5e-3), seed: 3, ..RansacOptions::default() };
    let r = ransac(&m, Method::ParkMartin, &half).unwrap();
    assert_eq!(r.rotation_threshold, 5e-3);
    assert!(r.translation_threshold.is_finite() && r.translation_threshold > 0.0 && r.translation_threshold != 5e-3);
}

#[test]
fn ransac_refuses_thresholds_that_are_not_positive() {
    let d = random_data(31, 30, 0.2);
    let m = motions(&d, PairSelection::All);
    for (name, options) in [
        ("rotation_threshold", RansacOptions { rotation_threshold: Some(0.0), ..RansacOptions::default() }),
        ("translation_threshold", RansacOptions { translation_threshold: Some(f64::NAN), ..RansacOptions::default() }),
    ] {
        match ransac(&m, Method::Daniilidis, &options) {
            Err(Error::InvalidInput { location, .. }) => assert_eq!(location.argument, name),
            other => panic!("{options:?}: {other:?}"),
        }
    }
}

#[test]
fn ransac_errors_on_too_little_or_degenerate_data() {
    let d = random_data(41, 2, 0.0);
    let m = motions(&d, PairSelection::Consecutive);
    assert!(matches!(ransac(&m, Method::Daniilidis, &RansacOptions::default()), Err(Error::InsufficientData { .. })));
    assert!(matches!(ransac(&[], Method::Daniilidis, &RansacOptions::default()), Err(Error::InsufficientData { .. })));
    // Every motion about the same axis: no non-degenerate sample.
    let axis = Vector3::z_axis();
    let x = isometry(UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 0.2, 0.3)), Vector3::new(0.01, 0.02, 0.03));
    let parallel: Vec<Motion> = (1..6)
        .map(|k| {
            let a = isometry(UnitQuaternion::from_axis_angle(&axis, 0.3 * k as f64), Vector3::new(0.0, 0.0, 0.1));
            Motion { a, b: x.inverse() * a * x, from: k, to: k }
        })
        .collect();
    let err = ransac(&parallel, Method::Daniilidis, &RansacOptions::default()).unwrap_err();
    assert!(matches!(err, Error::DegenerateMotion { .. }), "{err}");
}

#[test]
fn selection_handles_edge_cases() {
    let d = random_data(51, 6, 0.0);
    let m = motions(&d, PairSelection::All);
    let empty = select_exhaustive(&m, &[], 10);
    assert!(empty.motions.is_empty() && empty.pairs.is_empty());
    assert_eq!(empty.condition_after, f64::INFINITY);
    assert!(select_scalable(&[], &[], 5, 1).pairs.is_empty());
    let cand = preselect(&m, DEFAULT_MIN_ANGLE, DEFAULT_MAX_ANGLE);
    let all_pairs = cand.len() * (cand.len() - 1) / 2;
    let big = select_exhaustive(&m, &cand, 10 * all_pairs);
    assert_eq!(big.pairs.len(), all_pairs);
    assert!(select_exhaustive(&m, &cand, 0).pairs.is_empty());
    assert!(select_exhaustive(&m, &[0, 1, 10_000], 3).pairs.len() <= 1);
    assert_eq!(count_for_fraction(cand.len(), 1.0), all_pairs);
    assert_eq!(count_for_fraction(0, 0.3), 0);
    // Ratings are eq. 10 and sorted, the union deduplicated and ordered.
    let s = select_exhaustive(&m, &cand, 5);
    for w in s.pairs.windows(2) {
        assert!(w[0].2 <= w[1].2);
    }
    for &(i, j, r) in &s.pairs {
        assert!(i < j);
        assert!((rating(&m[i], &m[j]).unwrap() - r).abs() < 1e-15);
    }
    assert!(s.motions.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn preselect_uses_the_camera_angle() {
    let d = random_data(61, 20, 0.0);
    let m = motions(&d, PairSelection::All);
    let cand = preselect(&m, DEFAULT_MIN_ANGLE, DEFAULT_MAX_ANGLE);
    for (k, mo) in m.iter().enumerate() {
        let angle = mo.b.rotation.angle();
        assert_eq!(cand.contains(&k), (DEFAULT_MIN_ANGLE..=DEFAULT_MAX_ANGLE).contains(&angle));
    }
}

/// A continuous trajectory: neighbouring frames differ by small rotations (about 1-2 deg) about
/// a nearly fixed axis (a sweep about `z` with a slow, small wobble about `x` and `y`), and by a few
/// millimetres, as an endoscope pivoting through a port moves.
fn continuous_data(n: usize) -> Data {
    let mut rng = Rng::new(71);
    let x = rng.isometry(0.1);
    let fixed = rng.isometry(0.5);
    let truth: Vec<Isometry3<f64>> = (0..n)
        .map(|k| {
            let t = k as f64;
            let sweep = UnitQuaternion::from_scaled_axis(Vector3::z() * 1.0 * (0.03 * t).sin());
            let wobble = UnitQuaternion::from_scaled_axis(Vector3::new(
                0.15 * (0.021 * t + 1.0).sin(),
                0.15 * (0.017 * t + 2.0).sin(),
                0.0,
            ));
            let p = Vector3::new(0.1 * (0.02 * t).cos(), 0.1 * (0.03 * t).sin(), 0.5 + 0.05 * (0.025 * t).sin());
            isometry(sweep * wobble, p)
        })
        .collect();
    let camera: Vec<Isometry3<f64>> =
        truth.iter().map(|b| perturb(&(x.inverse() * b.inverse() * fixed), &mut rng, ROT_NOISE, TRANS_NOISE)).collect();
    Data { x, robot: truth, camera, corrupted: vec![false; n] }
}

#[test]
fn selection_improves_conditioning_over_temporal_order() {
    let d = continuous_data(100);
    let consecutive = motions(&d, PairSelection::Consecutive);
    let all = motions(&d, PairSelection::All);
    let temporal = condition_number(&consecutive, &(0..consecutive.len()).collect::<Vec<_>>());
    let cand = preselect(&all, DEFAULT_MIN_ANGLE, DEFAULT_MAX_ANGLE);
    let start = Instant::now();
    let s = select_exhaustive(&all, &cand, 300);
    let t_ex = start.elapsed();
    let sol_sel = handeye::solvers::solve(
        Method::Daniilidis,
        &s.motions.iter().map(|&k| all[k]).collect::<Vec<_>>(),
        &Default::default(),
    )
    .unwrap();
    let sol_tmp = handeye::solvers::solve(Method::Daniilidis, &consecutive, &Default::default()).unwrap();
    let (sr, st) = errors(&sol_sel.x, &d.x);
    let (tr, tt) = errors(&sol_tmp.x, &d.x);
    println!(
        "continuous 100 frames: temporal cond {temporal:.1} ({tr:.3} deg {tt:.2} mm); candidates {} of {}, \
         cond before {:.1}, selected {} motions cond {:.1} ({sr:.3} deg {st:.2} mm); exhaustive {:.1} ms",
        cand.len(),
        all.len(),
        s.condition_before,
        s.motions.len(),
        s.condition_after,
        t_ex.as_secs_f64() * 1e3
    );
    assert!(s.condition_after < 0.6 * temporal, "selected {} vs temporal {temporal}", s.condition_after);
    assert!(st < 0.5 * tt && sr < 0.5 * tr, "selected {sr} deg {st} mm vs temporal {tr} deg {tt} mm");
}

#[test]
fn scalable_selection_matches_exhaustive_conditioning() {
    for (frames, seed, count) in [(60, 81, 200), (80, 82, 300), (100, 83, 500)] {
        let d = random_data(seed, frames, 0.0);
        let all = motions(&d, PairSelection::All);
        let cand = preselect(&all, DEFAULT_MIN_ANGLE, DEFAULT_MAX_ANGLE);
        let t0 = Instant::now();
        let ex = select_exhaustive(&all, &cand, count);
        let t1 = Instant::now();
        let sc = select_scalable(&all, &cand, count, 7);
        let t2 = Instant::now();
        let capped = select_scalable_with(&all, &cand, count, 7, Some(4));
        let t3 = Instant::now();
        println!(
            "{frames} frames, {} candidates, {count} pairs: cond all {:.2}, exhaustive {:.2} ({} motions, s_M {:.4}, \
             {:.1} ms), scalable {:.2} ({} motions, s_M {:.4}, {:.1} ms), scalable cap 4 {:.2} ({} motions, \
             s_M {:.4}, {:.1} ms)",
            cand.len(),
            ex.condition_before,
            ex.condition_after,
            ex.motions.len(),
            ex.rating(),
            (t1 - t0).as_secs_f64() * 1e3,
            sc.condition_after,
            sc.motions.len(),
            sc.rating(),
            (t2 - t1).as_secs_f64() * 1e3,
            capped.condition_after,
            capped.motions.len(),
            capped.rating(),
            (t3 - t2).as_secs_f64() * 1e3,
        );
        assert!(sc.condition_after <= 1.1 * ex.condition_after);
        assert!(capped.condition_after <= 1.1 * ex.condition_after);
        assert_eq!(sc.pairs.len(), count);
        assert_eq!(capped.pairs.len(), count);
        assert_eq!(select_scalable(&all, &cand, count, 7), sc);
    }
}

#[test]
fn scalable_selection_matches_exhaustive_on_a_continuous_trajectory() {
    let d = continuous_data(100);
    let all = motions(&d, PairSelection::All);
    let cand = preselect(&all, DEFAULT_MIN_ANGLE, DEFAULT_MAX_ANGLE);
    let ex = select_exhaustive(&all, &cand, 400);
    let sc = select_scalable(&all, &cand, 400, 3);
    let capped = select_scalable_with(&all, &cand, 400, 3, Some(4));
    println!(
        "continuous 100 frames, 400 pairs: exhaustive cond {:.2}, scalable {:.2}, scalable cap 4 {:.2}",
        ex.condition_after, sc.condition_after, capped.condition_after
    );
    assert!(sc.condition_after <= 1.1 * ex.condition_after);
    assert!(capped.condition_after <= 1.1 * ex.condition_after);
}

#[test]
fn selection_then_ransac_pipeline() {
    let d = random_data(91, 40, 0.2);
    let all = motions(&d, PairSelection::All);
    let cand = preselect(&all, DEFAULT_MIN_ANGLE, DEFAULT_MAX_ANGLE);
    let s = select_exhaustive(&all, &cand, count_for_fraction(cand.len(), 0.1));
    let chosen: Vec<Motion> = s.motions.iter().map(|&k| all[k]).collect();
    let r = ransac(&chosen, Method::Daniilidis, &RansacOptions::default()).unwrap();
    let (er, et) = errors(&r.x, &d.x);
    println!("selection ({} motions) + ransac at 20%: {er:.4} deg {et:.3} mm", chosen.len());
    assert!(er < 0.2 && et < 2.0);
}

#[test]
fn large_scalable_selection_runs() {
    // 300 frames: 44850 movements; the scalable selection does not enumerate their ~1e9 pairs.
    let d = random_data(101, 300, 0.0);
    let all = motions(&d, PairSelection::All);
    let cand = preselect(&all, DEFAULT_MIN_ANGLE, DEFAULT_MAX_ANGLE);
    let start = Instant::now();
    let sc = select_scalable(&all, &cand, 1000, 1);
    println!(
        "300 frames: {} candidates, scalable 1000 pairs, cond {:.2} -> {:.2}, {} motions, {:.1} ms",
        cand.len(),
        sc.condition_before,
        sc.condition_after,
        sc.motions.len(),
        start.elapsed().as_secs_f64() * 1e3
    );
    assert_eq!(sc.pairs.len(), 1000);
    assert!(sc.condition_after.is_finite());
}

#[test]
fn exhaustive_selection_is_exactly_the_lowest_rated_pairs() {
    // The fast search (sampled threshold, single-precision screen) against a plain sort of every
    // rated pair, for counts from one pair to all of them; and the scalable search without
    // thinning gives the same pairs.
    for (seed, frames) in [(91, 12), (92, 25), (93, 40)] {
        let d = random_data(seed, frames, 0.0);
        let all = motions(&d, PairSelection::All);
        let cand = preselect(&all, DEFAULT_MIN_ANGLE, DEFAULT_MAX_ANGLE);
        let mut every: Vec<(f64, usize, usize)> = Vec::new();
        for (p, &i) in cand.iter().enumerate() {
            for &j in &cand[p + 1..] {
                every.push((rating(&all[i], &all[j]).unwrap(), i, j));
            }
        }
        every.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        for count in [1, 7, every.len() / 50 + 1, every.len() / 3, every.len(), every.len() + 5] {
            let ex = select_exhaustive(&all, &cand, count);
            let want: Vec<(usize, usize, f64)> = every.iter().take(count).map(|&(s, i, j)| (i, j, s)).collect();
            assert_eq!(ex.pairs, want, "{frames} frames, {count} pairs");
            assert_eq!(select_scalable_with(&all, &cand, count, 5, None).pairs, want);
        }
    }
}

/// The `count` lowest-rated pairs of `cand` by brute force: every pair rated, sorted by (rating,
/// i, j).
fn lowest_pairs(m: &[Motion], cand: &[usize], count: usize) -> Vec<(usize, usize, f64)> {
    let mut all = Vec::new();
    for (a, &i) in cand.iter().enumerate() {
        for &j in &cand[a + 1..] {
            if let Some(s) = rating(&m[i], &m[j]) {
                all.push((i.min(j), i.max(j), s));
            }
        }
    }
    all.sort_by(|x, y| x.2.total_cmp(&y.2).then(x.0.cmp(&y.0)).then(x.1.cmp(&y.1)));
    all.truncate(count);
    all
}

#[test]
fn exhaustive_selection_is_exact_on_large_sets_with_ties() {
    // Thousands of candidates (the sampled threshold's regime), few and many pairs kept, and
    // repeated axes (ties broken by index).
    for (frames, count) in [(20, 19), (20, 150), (60, 500), (60, 20_000), (75, 1000)] {
        let d = random_data(90 + frames as u64, frames, 0.0);
        let mut m = motions(&d, PairSelection::All);
        m.extend_from_within(..50);
        let cand = preselect(&m, DEFAULT_MIN_ANGLE, DEFAULT_MAX_ANGLE);
        let got = select_exhaustive(&m, &cand, count).pairs;
        let want = lowest_pairs(&m, &cand, count);
        assert_eq!(got.len(), want.len(), "{frames} frames, {count} pairs");
        for (g, w) in got.iter().zip(&want) {
            assert_eq!((g.0, g.1), (w.0, w.1), "{frames} frames, {count} pairs");
            assert!((g.2 - w.2).abs() < 1e-15);
        }
    }
}

#[test]
fn ten_poses_with_four_bad_take_fewer_first_samples_and_find_every_bad_pose() {
    // A verdict keeping fewer than 6 poses is not used, so with 10 poses at least 15 of the 45
    // movements agree in any usable consensus: 39 first samples give a clean one with
    // probability 0.99 (178 for the general 84% of bad movements). At the worst usable share (4 of
    // 10 poses bad), the pipeline still finds exactly the bad poses.
    let options = CalibrateOptions { refine: None, ..CalibrateOptions::default() };
    let mut exact = 0;
    for seed in 0..40 {
        let d = random_data(1000 + seed, 10, 0.4);
        let robot: Vec<_> = d.robot.iter().map(|t| t.to_homogeneous()).collect();
        let camera: Vec<_> = d.camera.iter().map(|t| t.to_homogeneous()).collect();
        let cal = calibrate(&robot, &camera, Setup::EyeInHand, &options).unwrap();
        let report = cal.robust.as_ref().unwrap();
        let samples = report.ransac.as_ref().map_or(0, |r| r.samples);
        assert!(samples < 178, "seed {seed}: {samples} samples");
        let flagged: Vec<bool> = report.pose_inliers.iter().map(|ok| !ok).collect();
        exact += usize::from(flagged == d.corrupted);
    }
    eprintln!("bad poses found exactly in {exact} of 40 sets");
    // 99% per set for a clean first sample; the consensus and verdict must follow from it.
    assert!(exact >= 38, "bad poses found exactly in {exact} of 40 sets");
}
