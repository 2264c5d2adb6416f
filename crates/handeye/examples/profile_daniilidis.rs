//! Runs Daniilidis on a fixed noisy 10-pose rig many times, for instruction-level profiling.
use handeye::motion::{motions_from_poses, PairSelection};
use handeye::sim::{exact_rig, perturb, Rng};
use handeye::solvers::{solve, Method, SolveOptions};
use handeye::Setup;

fn main() {
    let rig = exact_rig(3, 10, Setup::EyeInHand);
    let mut rng = Rng::new(9);
    let camera: Vec<_> = rig.camera_t_target.iter().map(|t| perturb(t, &mut rng, 1e-3, 1e-3)).collect();
    let motions = motions_from_poses(&rig.base_t_flange, &camera, Setup::EyeInHand, PairSelection::All).unwrap();
    let opts = SolveOptions::default();
    for _ in 0..20000 {
        std::hint::black_box(solve(Method::Daniilidis, std::hint::black_box(&motions), &opts).unwrap());
    }
}
