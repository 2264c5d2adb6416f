//! scratch
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod common;
use handeye::{calibrate, CalibrateOptions, Method, PairSelection};
use std::f64::consts::PI;

#[test]
fn scratch() {
    for angle in [179.0f64.to_radians(), 179.9f64.to_radians(), 179.99f64.to_radians(), PI - 1e-6, PI - 1e-9, PI] {
        for setup in common::SETUPS {
            for pairs in [PairSelection::All, PairSelection::Consecutive] {
                for method in Method::ALL {
                    let mut fails = 0; let mut errs = 0; let mut worst: f64 = 0.0;
                    for seed in 0..300u64 {
                        let n = 4 + (seed % 9) as usize;
                        let rig = common::half_turn_rig(seed, n, setup, angle);
                        let o = CalibrateOptions { method, pairs, ..Default::default() };
                        match calibrate(&common::robot_matrices(&rig), &common::camera_matrices(&rig), setup, &o) {
                            Ok(c) => { let e = common::frobenius(&c.x, &rig.x); if e > 1e-9 { fails += 1; worst = worst.max(e);} }
                            Err(_) => errs += 1,
                        }
                    }
                    println!("angle {:.6} {setup} {pairs:?} {method}: wrong {fails}/300 (worst {worst:.3e}), err {errs}", angle.to_degrees());
                }
            }
        }
    }
}
