//! Times the stages of one calibration (10 noisy poses, all 45 pairs) in-process, to see where the
//! time goes. Not a benchmark against peers (that is benchmarks/speed_vs_opencv.py):
//! `cargo run --release -p handeye --example profile_pipeline`.
#![allow(clippy::unwrap_used)]

use handeye::diagnostics::{check_observability, ObservabilityOptions};
use handeye::motion::{motions_from_poses, poses_from_matrices};
use handeye::residuals::motion_residuals;
use handeye::sim::{exact_rig, perturb, Rng};
use handeye::solvers::{solve, Method, SolveOptions};
use handeye::{calibrate, CalibrateOptions, PairSelection, Setup};
use std::hint::black_box;
use std::time::Instant;

fn time<F: FnMut()>(name: &str, mut f: F) {
    let reps = std::env::var("REPS").ok().and_then(|r| r.parse().ok()).unwrap_or(20000);
    let t0 = Instant::now();
    for _ in 0..reps {
        f();
    }
    println!("{name:>18}: {:8.3} us", t0.elapsed().as_secs_f64() * 1e6 / reps as f64);
}

fn main() {
    let rig = exact_rig(1, 10, Setup::EyeInHand);
    let mut rng = Rng::new(2);
    let robot: Vec<_> = rig.base_t_flange.iter().map(|t| t.to_homogeneous()).collect();
    let camera: Vec<_> =
        rig.camera_t_target.iter().map(|t| perturb(t, &mut rng, 1e-3, 1e-3).to_homogeneous()).collect();
    let r = poses_from_matrices(&robot, "robot_poses", 1e-2).unwrap();
    let c = poses_from_matrices(&camera, "camera_poses", 1e-2).unwrap();
    let motions = motions_from_poses(&r, &c, Setup::EyeInHand, PairSelection::All).unwrap();
    let opts = SolveOptions::default();
    time("check both inputs", || {
        black_box(poses_from_matrices(black_box(&robot), "robot_poses", 1e-2).unwrap());
        black_box(poses_from_matrices(black_box(&camera), "camera_poses", 1e-2).unwrap());
    });
    time("form motions", || {
        black_box(motions_from_poses(&r, &c, Setup::EyeInHand, PairSelection::All).unwrap());
    });
    time("observability", || {
        black_box(check_observability(black_box(&motions), &ObservabilityOptions::default()).unwrap());
    });
    time("daniilidis gram", || {
        black_box(handeye::conditioning::system_gram(black_box(&motions)));
    });
    // The robot-world methods (shah, li) need absolute poses; `calibrate (all)` below times the rest.
    for m in Method::ALL.into_iter().filter(|m| !m.is_robot_world()) {
        time(m.as_str(), || {
            black_box(solve(m, black_box(&motions), &opts).unwrap());
        });
    }
    time("residuals", || {
        black_box(motion_residuals(black_box(&motions), &rig.x));
    });
    time("calibrate (all)", || {
        black_box(
            calibrate(
                black_box(&robot),
                &camera,
                Setup::EyeInHand,
                &CalibrateOptions::plain(handeye::Method::Daniilidis),
            )
            .unwrap(),
        );
    });
    // The default (robust pipeline, refinement, checks) and with each stage left out, to see its share.
    let default = CalibrateOptions::default();
    let variants: [(&str, CalibrateOptions); 5] = [
        ("default", default.clone()),
        ("  no check", CalibrateOptions { check: false, ..default.clone() }),
        ("  no refine", CalibrateOptions { refine: None, ..default.clone() }),
        ("  no exhaustive", {
            let mut o = default.clone();
            if let Some(r) = o.robust.as_mut() {
                r.exhaustive_frames = 0;
            }
            o
        }),
        ("  no ransac", {
            let mut o = default.clone();
            if let Some(r) = o.robust.as_mut() {
                r.ransac = false;
            }
            o
        }),
    ];
    for (name, o) in variants {
        time(name, || {
            black_box(calibrate(black_box(&robot), &camera, Setup::EyeInHand, &o).unwrap());
        });
    }
}
