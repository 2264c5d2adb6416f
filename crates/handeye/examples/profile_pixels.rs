//! Times the pixel refinement on simulated board views: `cargo run --release -p handeye --example
//! profile_pixels -- [views] [grid] [intrinsics: fixed|refine|auto]`.

use handeye::motion::Setup;
use handeye::refine::mean_y;
use handeye::refine::reprojection::{refine_pixels, IntrinsicsMode, PixelOptions, View};
use handeye::sim::{board_views, BoardOptions};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let views = args.get(1).and_then(|v| v.parse().ok()).unwrap_or(30);
    let grid = args.get(2).and_then(|v| v.parse().ok()).unwrap_or(20);
    let mode = args
        .get(3)
        .map_or(Ok(IntrinsicsMode::Fixed), |m| IntrinsicsMode::from_name(m))
        .unwrap_or(IntrinsicsMode::Fixed);
    let options = BoardOptions { views, grid, spacing: 0.3 / grid as f64, ..BoardOptions::default() };
    let rig = board_views(7, Setup::EyeInHand, &options);
    let data: Vec<View> = rig
        .robot
        .iter()
        .zip(&rig.pixels)
        .map(|(m, u)| View { robot: *m, board: rig.board.clone(), pixels: u.clone(), camera_pose: None })
        .collect();
    // Start a little off the truth, as a pose-based answer would be.
    let x0 = rig.x
        * handeye::geometry::se3::isometry(
            nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(0.002, -0.001, 0.001)),
            nalgebra::Vector3::new(0.001, 0.002, -0.001),
        );
    let pairs: Vec<_> = rig.robot.iter().zip(&rig.camera_t_target).map(|(m, c)| (*m, *c)).collect();
    let y0 = mean_y(&pairs, &x0);
    let pixel_options = PixelOptions { intrinsics: mode, ..PixelOptions::default() };
    let start = Instant::now();
    let runs = std::env::var("RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(5);
    let mut fit = None;
    for _ in 0..runs {
        fit = refine_pixels(&data, Setup::EyeInHand, &rig.camera, &x0, &y0, &pixel_options).ok();
    }
    let ms = start.elapsed().as_secs_f64() * 1e3 / runs as f64;
    match fit {
        Some(f) => println!(
            "{views} views x {} points, intrinsics {}: {ms:.1} ms, {} iterations, converged {}, pixel sigma {:.3}, robot {:.2e} rad {:.2e} m",
            grid * grid,
            mode.as_str(),
            f.iterations,
            f.converged,
            f.pixel_sigma,
            f.robot_sigma.0,
            f.robot_sigma.1
        ),
        None => println!("failed"),
    }
}
