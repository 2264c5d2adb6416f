//! Times the stages of one calibration (10 poses, all pairs) in-process; for profiling only.
use handeye::diagnostics::{check_observability, ObservabilityOptions};
use handeye::motion::{motions_from_poses, poses_from_matrices};
use handeye::residuals::motion_residuals;
use handeye::sim::exact_rig;
use handeye::solvers::{solve, Method, SolveOptions};
use handeye::{calibrate, CalibrateOptions, PairSelection, Setup};
use std::time::Instant;

fn time<F: FnMut()>(name: &str, mut f: F) {
    let reps = 20000;
    let t0 = Instant::now();
    for _ in 0..reps {
        f();
    }
    println!("{name:>14}: {:8.3} us", t0.elapsed().as_secs_f64() * 1e6 / reps as f64);
}

fn main() {
    let rig = exact_rig(1, 10, Setup::EyeInHand);
    let robot: Vec<_> = rig.base_t_flange.iter().map(|t| t.to_homogeneous()).collect();
    let camera: Vec<_> = rig.camera_t_target.iter().map(|t| t.to_homogeneous()).collect();
    let r = poses_from_matrices(&robot, "r", 1e-2).unwrap();
    let c = poses_from_matrices(&camera, "c", 1e-2).unwrap();
    let motions = motions_from_poses(&r, &c, Setup::EyeInHand, PairSelection::All).unwrap();
    let opts = SolveOptions::default();
    time("validate", || {
        std::hint::black_box(poses_from_matrices(&robot, "r", 1e-2).unwrap());
    });
    time("motions", || {
        std::hint::black_box(motions_from_poses(&r, &c, Setup::EyeInHand, PairSelection::All).unwrap());
    });
    time("observability", || {
        std::hint::black_box(check_observability(&motions, &ObservabilityOptions::default()).unwrap());
    });
    for m in Method::ALL {
        time(m.as_str(), || {
            std::hint::black_box(solve(m, &motions, &opts).unwrap());
        });
    }
    let t = handeye::solvers::daniilidis::system_matrix(&motions);
    let g: nalgebra::SMatrix<f64, 8, 8> = nalgebra::SMatrix::from_fn(|i, j| (t.transpose() * &t)[(i, j)]);
    let g2 = handeye::solvers::daniilidis::system_gram(&motions);
    println!("gram check: |G - T^T T| = {:.3e} (|G| = {:.3e})", (g - g2).norm(), g.norm());
    time("eigen8x8", || {
        std::hint::black_box(nalgebra::SymmetricEigen::new(std::hint::black_box(g)));
    });
    time("svd8x8", || {
        std::hint::black_box(nalgebra::SVD::new(std::hint::black_box(g), false, true));
    });
    time("dq x90", || {
        for m in &motions {
            std::hint::black_box(handeye::geometry::DualQuat::from_isometry(std::hint::black_box(&m.a)));
            std::hint::black_box(handeye::geometry::DualQuat::from_isometry(std::hint::black_box(&m.b)));
        }
    });
    time("gram", || {
        std::hint::black_box(handeye::solvers::daniilidis::system_gram(std::hint::black_box(&motions)));
    });
    time("chol8", || {
        std::hint::black_box(std::hint::black_box(g2 + nalgebra::SMatrix::<f64, 8, 8>::identity() * 1e-11).cholesky());
    });
    time("residuals", || {
        std::hint::black_box(motion_residuals(&motions, &rig.x));
    });
    time("calibrate", || {
        std::hint::black_box(calibrate(&robot, &camera, Setup::EyeInHand, &CalibrateOptions::default()).unwrap());
    });
}
