//! The per-stage profile of the default calibration (handeye::profile): it records every stage of
//! the default and leaves the answer as it is.
#![allow(clippy::unwrap_used)]

use handeye::profile::profiled;
use handeye::sim::{exact_rig, perturb, Rng};
use handeye::{calibrate, CalibrateOptions, Setup};

#[test]
fn profiling_names_every_stage_and_changes_nothing() {
    let rig = exact_rig(3, 12, Setup::EyeInHand);
    let mut rng = Rng::new(4);
    let robot: Vec<_> = rig.base_t_flange.iter().map(|t| t.to_homogeneous()).collect();
    let camera: Vec<_> =
        rig.camera_t_target.iter().map(|t| perturb(t, &mut rng, 1e-3, 1e-3).to_homogeneous()).collect();
    let options = CalibrateOptions::default();
    let plain = calibrate(&robot, &camera, Setup::EyeInHand, &options).unwrap();
    let (timed, stages) = profiled(|| calibrate(&robot, &camera, Setup::EyeInHand, &options));
    let timed = timed.unwrap();
    assert_eq!(timed.x, plain.x);
    assert_eq!(timed.refinement.as_ref().map(|r| r.covariance.clone()), plain.refinement.map(|r| r.covariance));
    let names: Vec<&str> = stages.iter().map(|(n, _)| *n).collect();
    for want in [
        "checks",
        "motions",
        "observability",
        "robust pipeline",
        "selection",
        "ransac",
        "refinement",
        "covariance",
        "diagnostics",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    // Nested stages are measured inside the outer ones.
    let t = |name: &str| stages.iter().find(|(n, _)| *n == name).map(|(_, t)| *t).unwrap();
    assert!(t("selection") + t("ransac") <= t("robust pipeline"));
    assert!(t("covariance") <= t("refinement"));
    // Off outside `profiled`: a second call records nothing of the first.
    let (_, again) = profiled(|| ());
    assert!(again.is_empty());
}
