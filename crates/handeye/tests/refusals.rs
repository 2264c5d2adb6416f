//! A refusal must come from the data (issue 16): before "the data cannot determine X" is given,
//! the other estimates of the same data are checked, and the first that determines X answers.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::diagnostics::{check_determined, check_determined_verified, Alternative, ObservabilityOptions};
use handeye::geometry::rotation::so3_exp;
use handeye::motion::{poses_from_matrices, robot_world_pairs};
use handeye::refine::{mean_y, refine, RefineOptions, Refinement};
use handeye::sim::{perturb, Rng};
use handeye::{Error, Setup};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use std::cell::Cell;

/// The refinement, from the true X, of eye-in-hand poses whose rotations turn about axes within
/// `cone_deg` of z by 15-30 deg, with camera noise 2 mrad / 2 mm (as tests/degenerate.rs).
fn refinement(seed: u64, cone_deg: f64) -> Refinement {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.1);
    let target = Isometry3::from_parts(Vector3::new(0.0, 0.0, -0.6).into(), UnitQuaternion::identity());
    let start = Isometry3::from_parts(Vector3::new(0.4, 0.0, 0.0).into(), UnitQuaternion::identity());
    let (mut robot, mut camera) = (Vec::new(), Vec::new());
    for _ in 0..12 {
        let tilt = rng.normal_vector(1.0).cross(&Vector3::z()).normalize() * (cone_deg.to_radians() * rng.uniform());
        let axis = (so3_exp(&tilt) * Vector3::z()).normalize();
        let angle = (15.0 + 15.0 * rng.uniform()).to_radians() * if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
        let r = Isometry3::from_parts(rng.normal_vector(0.05).into(), so3_exp(&(axis * angle))) * start;
        robot.push(r.to_homogeneous());
        camera.push(perturb(&(x.inverse() * r.inverse() * target), &mut rng, 2e-3, 2e-3).to_homogeneous());
    }
    let robot = poses_from_matrices(&robot, "robot_poses", 1e-2).unwrap();
    let camera = poses_from_matrices(&camera, "camera_poses", 1e-2).unwrap();
    let pairs = robot_world_pairs(&robot, &camera, Setup::EyeInHand);
    refine(&pairs, Setup::EyeInHand, &x, &mean_y(&pairs, &x), &RefineOptions::default()).unwrap()
}

fn verdict(r: &Refinement) -> handeye::Result<()> {
    check_determined(r, &r.x.rotation, "flange", "the distance", &ObservabilityOptions::default())
}

fn verified(
    first: Refinement,
    alternatives: Vec<Alternative<'_, Refinement>>,
) -> handeye::Result<(Refinement, Option<String>)> {
    let read = |r: &Refinement| (r.into(), r.x.rotation);
    check_determined_verified(first, alternatives, read, "flange", "the distance", &ObservabilityOptions::default())
}

#[test]
fn a_determined_answer_needs_no_check() {
    let good = refinement(3, 90.0);
    verdict(&good).unwrap();
    let called = Cell::new(false);
    let (answer, note) = verified(
        good.clone(),
        vec![(
            "another estimate",
            Box::new(|| {
                called.set(true);
                Ok(refinement(3, 2.0))
            }),
        )],
    )
    .unwrap();
    assert_eq!(answer, good);
    assert!(note.is_none() && !called.get(), "the alternatives are computed only for a refusal");
}

#[test]
fn a_refusal_that_another_estimate_of_the_data_contradicts_is_not_given() {
    let (bad, good) = (refinement(3, 2.0), refinement(3, 90.0));
    assert!(verdict(&bad).is_err(), "the nearly parallel axes are refused on their own");
    let alternatives: Vec<Alternative<'_, Refinement>> = vec![
        ("an estimate that fails", Box::new(|| Err(Error::DegenerateMotion { reason: "failed".into() }))),
        ("an estimate that is refused too", Box::new(|| Ok(refinement(4, 2.0)))),
        ("the plain solve", Box::new(|| Ok(refinement(3, 90.0)))),
        ("a later estimate", Box::new(|| panic!("not computed once one determines X"))),
    ];
    let (answer, note) = verified(bad, alternatives).unwrap();
    assert_eq!(answer, good);
    let note = note.unwrap();
    assert!(note.contains("the plain solve determines X") && note.contains("cannot determine X"), "{note}");
}

#[test]
fn a_refusal_that_every_estimate_confirms_is_given_as_first_found() {
    let bad = refinement(3, 2.0);
    let first = verdict(&bad).unwrap_err().to_string();
    let alternatives: Vec<Alternative<'_, Refinement>> = vec![("the plain solve", Box::new(|| Ok(refinement(5, 2.0))))];
    let err = verified(bad, alternatives).unwrap_err();
    assert_eq!(err.to_string(), first);
    assert!(matches!(err, Error::DegenerateMotion { .. }));
}

#[test]
fn an_internal_error_of_an_alternative_is_passed_on_not_skipped_for_the_next() {
    // Issue 14: a bug is never taken for a failure of the data. An alternative failing for a
    // reason of the data is passed over (above); one failing with Error::Internal ends the check,
    // even though a later alternative would determine X.
    let bad = refinement(3, 2.0);
    assert!(verdict(&bad).is_err());
    let later = Cell::new(false);
    let alternatives: Vec<Alternative<'_, Refinement>> = vec![
        ("an estimate that fails on the data", Box::new(|| Err(Error::DegenerateMotion { reason: "failed".into() }))),
        ("an estimate with a bug", Box::new(|| Err(Error::internal("the solver broke")))),
        (
            "the plain solve",
            Box::new(|| {
                later.set(true);
                Ok(refinement(3, 90.0))
            }),
        ),
    ];
    let err = verified(bad, alternatives).unwrap_err();
    assert!(matches!(&err, Error::Internal { what } if what == "the solver broke"), "{err}");
    assert!(!later.get(), "no alternative is tried after an internal error");
}
