//! Runs the default calibration (robust pipeline, refinement, checks) on `n` noisy poses `calls`
//! times, or one stage of it, for a profiler (`valgrind --tool=callgrind` counts instructions,
//! which the load of a shared machine does not change):
//! `target/release/examples/profile_default 10 1000 [all|pipeline|refine|plain|plain-nocheck]`
//! ("plain": daniilidis on all pairs, with and without the convention and unit checks).
#![allow(clippy::unwrap_used)]

use handeye::refine::poses::refine;
use handeye::refine::RefineOptions;
use handeye::sim::{exact_rig, perturb, Rng};
use handeye::{calibrate, CalibrateOptions, Setup};
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let arg = |k: usize| std::env::args().nth(k);
    let n: usize = arg(1).and_then(|a| a.parse().ok()).unwrap_or(10);
    let calls: usize = arg(2).and_then(|a| a.parse().ok()).unwrap_or(1000);
    let stage = arg(3).unwrap_or_else(|| "all".into());
    let rig = exact_rig(1, n, Setup::EyeInHand);
    let mut rng = Rng::new(2);
    let robot: Vec<_> = rig.base_t_flange.iter().map(|t| t.to_homogeneous()).collect();
    let camera: Vec<_> =
        rig.camera_t_target.iter().map(|t| perturb(t, &mut rng, 1e-3, 1e-3).to_homogeneous()).collect();
    let options = match stage.as_str() {
        "pipeline" => CalibrateOptions { refine: None, ..CalibrateOptions::default() },
        "plain" => CalibrateOptions::plain(handeye::Method::Daniilidis),
        "plain-nocheck" => CalibrateOptions { check: false, ..CalibrateOptions::plain(handeye::Method::Daniilidis) },
        _ => CalibrateOptions::default(),
    };
    let cal = calibrate(&robot, &camera, Setup::EyeInHand, &options).unwrap();
    if let Some(r) = &cal.robust {
        println!(
            "robust: {} movements formed, {} selected, {} poses kept",
            r.formed,
            r.selection.motions.len(),
            r.pose_inliers.iter().filter(|&&k| k).count()
        );
    }
    if let Some(r) = &cal.refinement {
        println!("refinement: {} iterations, converged {}", r.iterations, r.converged);
    }
    let pairs: Vec<_> = rig
        .base_t_flange
        .iter()
        .copied()
        .zip(camera.iter().map(|c| {
            let r = nalgebra::Rotation3::from_matrix_unchecked(c.fixed_view::<3, 3>(0, 0).into_owned());
            nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::from(c.fixed_view::<3, 1>(0, 3).into_owned()),
                r.into(),
            )
        }))
        .collect();
    // Y of the first pose from the calibrated X, as the pipeline starts the refinement.
    let y0 = pairs[0].0 * cal.x * pairs[0].1;
    let t0 = Instant::now();
    for _ in 0..calls {
        if stage == "refine" {
            black_box(refine(black_box(&pairs), Setup::EyeInHand, &cal.x, &y0, &RefineOptions::default()).unwrap());
        } else {
            black_box(calibrate(black_box(&robot), &camera, Setup::EyeInHand, &options).unwrap());
        }
    }
    println!(
        "{n} poses, {stage}: {:.1} us per call over {calls} calls",
        t0.elapsed().as_secs_f64() * 1e6 / calls as f64
    );
}
