//! The next best pose: which robot poses to record next so that X is determined fastest (after
//! Yang, Rebello, Waslander 2023, "Next-Best-View Selection for Robot Eye-in-Hand Calibration",
//! arXiv 2303.06766, which picks the view of largest expected information gain).
//!
//! For a candidate robot pose, X and Y predict the camera pose it would see
//! (`C = X^-1 M^-1 Y`, [`PoseModel::predicted_camera`]), and the refinement's Jacobian there with
//! the noise model's weight gives the information the measurement would add, `J^T W J` (12 x 12,
//! over X and Y). Adding it to the current information `H = P^-1` predicts the covariance after
//! the pose, `(H + J^T W J)^-1`, before the robot moves.
//!
//! Criterion: D-optimality on X alone (Ds-optimality, Y being a nuisance): the candidate that most
//! reduces `log det` of X's 6 x 6 block of the predicted covariance, i.e. shrinks the volume of
//! its uncertainty ellipsoid most. Unlike the trace (A-optimality), the determinant does not
//! depend on the units: changing metres to millimetres multiplies every candidate's determinant
//! by the same factor, so rotation and translation need no exchange rate. `k` poses are chosen
//! greedily, each with the information of those chosen before it; the log-determinant is
//! submodular in the information added, so greedy selection is within `1 - 1/e` of the best set
//! of `k` (Nemhauser, Wolsey, Fisher 1978) for the total gain.

use crate::calibrate::{absolute_poses, calibrate, CalibrateOptions};
use crate::error::{Error, Location, Result};
use crate::geometry::rotation::so3_exp;
use crate::information::{spd_inverse, Matrix12, PoseModel};
use crate::motion::Setup;
use crate::sim::Rng;
use nalgebra::{Isometry3, Matrix4, Matrix6, Translation3, Vector3};

/// The poses [`suggest`] picks, best first, and what it predicts for each.
#[derive(Debug, Clone, PartialEq)]
pub struct Suggestion {
    /// Indices into the candidates, best first.
    pub indices: Vec<usize>,
    /// X's 6 x 6 covariance (`(w_x, v_x)`, as [`PoseModel::covariance_x`]) predicted after each
    /// suggested pose is added, in order.
    pub predicted_covariance_x: Vec<Matrix6<f64>>,
    /// The reduction of `log det` of X's covariance each pose brings, in order (nats; `exp` of
    /// half of it is the factor by which the uncertainty ellipsoid's volume shrinks).
    pub gains: Vec<f64>,
    /// X's covariance now, before any suggested pose.
    pub current_covariance_x: Matrix6<f64>,
}

/// The model to plan from: the calibration of the poses so far (`base_T_flange`,
/// `camera_T_target`, 4x4 row-major, metres) with `options`, and its refinement's X, Y,
/// covariance and noise model.
///
/// Errors: those of [`crate::calibrate`] (bad poses, data that cannot determine X yet).
pub fn model_from_poses(
    base_t_flange: &[Matrix4<f64>],
    camera_t_target: &[Matrix4<f64>],
    setup: Setup,
    options: &CalibrateOptions,
) -> Result<PoseModel> {
    let cal = calibrate(base_t_flange, camera_t_target, setup, options)?;
    let (robot, camera) = absolute_poses(base_t_flange, camera_t_target, options.rotation_tolerance)?;
    PoseModel::from_calibration(&cal, &robot, &camera)
}

/// `log det` of X's block of `H^-1`, or `None` when `H` is not positive definite.
fn log_det_x(h: &Matrix12) -> Option<f64> {
    let p = spd_inverse(h)?;
    let px = p.fixed_view::<6, 6>(0, 0).into_owned();
    let chol = px.cholesky()?;
    Some(2.0 * chol.l().diagonal().iter().map(|d| d.ln()).sum::<f64>())
}

/// Picks `k` of `candidates` (robot poses `base_T_flange`) greedily by the criterion of the
/// module documentation, from the information of `model`; `allowed[j] = false` leaves
/// candidate j out (e.g. it would not see the target).
///
/// Errors: [`Error::InvalidInput`] for `k = 0`, fewer usable candidates than `k`, a length of
/// `allowed` other than the candidates', or a model whose covariance is not positive definite.
pub fn suggest(
    model: &PoseModel,
    candidates: &[Isometry3<f64>],
    k: usize,
    allowed: Option<&[bool]>,
) -> Result<Suggestion> {
    if k == 0 {
        return Err(Error::invalid(Location::whole("k"), "is 0", "ask for at least one pose"));
    }
    if let Some(a) = allowed {
        if a.len() != candidates.len() {
            return Err(Error::ShapeMismatch {
                location: Location::whole("allowed"),
                expected: format!("one flag per candidate ({})", candidates.len()),
                got: format!("{} flags", a.len()),
                remedy: "pass a boolean mask as long as the candidates".into(),
            });
        }
    }
    let mut h = spd_inverse(&model.covariance).ok_or_else(|| {
        Error::invalid(
            Location::whole("model"),
            "the covariance of X and Y is not positive definite",
            "calibrate on poses that determine X first (at least three, rotating about two axes)",
        )
    })?;
    let infos: Vec<Option<Matrix12>> = candidates
        .iter()
        .enumerate()
        .map(|(j, c)| if allowed.is_none_or(|a| a[j]) { model.candidate_information(c) } else { None })
        .collect();
    let usable = infos.iter().filter(|i| i.is_some()).count();
    if usable < k {
        return Err(Error::invalid(
            Location::whole("candidates"),
            format!("{usable} of the {} candidates are usable, fewer than k = {k}", candidates.len()),
            "give more candidate poses (e.g. from candidate_poses), relax the visibility filter, or ask for fewer",
        ));
    }
    let mut current =
        log_det_x(&h).ok_or_else(|| Error::invalid(Location::whole("model"), "singular", "recalibrate"))?;
    let current_covariance_x = model.covariance_x();
    let mut chosen = vec![false; candidates.len()];
    let mut out = Suggestion {
        indices: Vec::with_capacity(k),
        predicted_covariance_x: Vec::with_capacity(k),
        gains: Vec::with_capacity(k),
        current_covariance_x,
    };
    for _ in 0..k {
        let best = infos
            .iter()
            .enumerate()
            .filter(|(j, _)| !chosen[*j])
            .filter_map(|(j, info)| info.as_ref().and_then(|i| log_det_x(&(h + i)).map(|v| (j, v))))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((j, value)) = best else { break };
        chosen[j] = true;
        if let Some(info) = &infos[j] {
            h += info;
        }
        let p = spd_inverse(&h).unwrap_or_else(Matrix12::zeros);
        out.indices.push(j);
        out.predicted_covariance_x.push(p.fixed_view::<6, 6>(0, 0).into_owned());
        out.gains.push(current - value);
        current = value;
    }
    Ok(out)
}

/// `count` robot poses around `start` (`base_T_flange`), seeded: each rotated about an axis of
/// the flange frame drawn uniformly, by an angle drawn uniformly from 0 to `max_rotation`, and
/// shifted in the base frame uniformly within `+-max_translation` per axis: the region
/// easy_handeye's fixed pattern samples (+-25 deg, +-10 cm by default), with its angles spread
/// as the pattern spreads them (none, half and full angle), for [`suggest`] to choose from.
///
/// With a `pivot` (a point in the flange frame, metres), each rotation turns the flange about that
/// point instead of its origin: with the pivot on the target (eye-in-hand: where the camera looks
/// at it; eye-to-hand: the target's centre on the flange) the target stays in view.
///
/// Errors: [`Error::InvalidInput`] for a non-finite or negative range, a rotation range over
/// 180 deg, a non-finite pivot, or no poses asked for.
pub fn candidate_poses(
    start: &Isometry3<f64>,
    max_rotation: f64,
    max_translation: f64,
    count: usize,
    seed: u64,
    pivot: Option<Vector3<f64>>,
) -> Result<Vec<Isometry3<f64>>> {
    if !(max_rotation.is_finite() && (0.0..=std::f64::consts::PI).contains(&max_rotation)) {
        return Err(Error::invalid(
            Location::whole("rotation_deg"),
            format!("is {} deg", max_rotation.to_degrees()),
            "give a rotation range from 0 to 180 degrees, e.g. 25",
        ));
    }
    if !(max_translation.is_finite() && max_translation >= 0.0) {
        return Err(Error::invalid(
            Location::whole("translation_mm"),
            format!("is {} mm", max_translation * 1e3),
            "give a non-negative translation range, e.g. 100",
        ));
    }
    if count == 0 {
        return Err(Error::invalid(Location::whole("count"), "is 0", "ask for at least one candidate, e.g. 500"));
    }
    if pivot.is_some_and(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(Error::invalid(
            Location::whole("pivot"),
            "contains NaN or infinity",
            "give a point in the flange frame in metres, or None",
        ));
    }
    let pivot = pivot.unwrap_or_else(Vector3::zeros);
    let mut rng = Rng::new(seed);
    Ok((0..count)
        .map(|_| {
            let axis = loop {
                let v = rng.normal_vector(1.0);
                if v.norm() > 1e-9 {
                    break v.normalize();
                }
            };
            let angle = max_rotation * rng.uniform();
            let shift = Vector3::from_fn(|_, _| (2.0 * rng.uniform() - 1.0) * max_translation);
            // Turning about the pivot p (flange frame): the flange moves by (I - R) p in its frame.
            let turn = so3_exp(&(axis * angle));
            let moved = start.rotation * (pivot - turn * pivot);
            Isometry3::from_parts(Translation3::from(start.translation.vector + moved + shift), start.rotation * turn)
        })
        .collect())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::refine::NoiseModel;

    fn model(seed: u64, setup: Setup) -> PoseModel {
        let mut rng = Rng::new(seed);
        let noise = NoiseModel {
            camera_rotation: 1e-3,
            camera_translation: 1e-3,
            camera_axes: [1e-3; 6],
            robot_rotation: 0.0,
            robot_translation: 0.0,
            estimated: false,
            chi2_per_dof: 1.0,
        };
        let (x, y) = (rng.isometry(0.1), rng.isometry(0.5));
        let mut m = PoseModel { setup, x, y, covariance: Matrix12::identity(), noise, noise_dof: f64::INFINITY };
        // The information of three poses rotating about two axes.
        let start = rng.isometry(0.5);
        let mut h = Matrix12::zeros();
        for w in [Vector3::zeros(), Vector3::new(0.4, 0.0, 0.0), Vector3::new(0.0, 0.4, 0.0)] {
            let b = Isometry3::from_parts(start.translation, start.rotation * so3_exp(&w));
            h += m.candidate_information(&b).unwrap();
        }
        m.covariance = spd_inverse(&h).unwrap();
        m
    }

    #[test]
    fn the_greedy_choice_is_the_brute_force_best_single_pose_and_gains_shrink() {
        for setup in [Setup::EyeInHand, Setup::EyeToHand] {
            let m = model(4, setup);
            let cands = candidate_poses(&m.x, 0.5, 0.1, 60, 9, None).unwrap();
            let s = suggest(&m, &cands, 3, None).unwrap();
            let h = spd_inverse(&m.covariance).unwrap();
            let best = (0..cands.len())
                .min_by(|&a, &b| {
                    let v = |j: usize| log_det_x(&(h + m.candidate_information(&cands[j]).unwrap())).unwrap();
                    v(a).total_cmp(&v(b))
                })
                .unwrap();
            assert_eq!(s.indices[0], best);
            assert!(s.gains[0] >= s.gains[1] - 1e-12 && s.gains[1] >= s.gains[2] - 1e-12, "{:?}", s.gains);
            // Predicted sigmas only shrink.
            for k in 0..6 {
                assert!(s.predicted_covariance_x[2][(k, k)] <= s.current_covariance_x[(k, k)]);
            }
        }
    }

    #[test]
    fn excluded_candidates_are_never_chosen_and_too_few_is_an_error() {
        let m = model(5, Setup::EyeInHand);
        let cands = candidate_poses(&m.x, 0.5, 0.1, 10, 1, None).unwrap();
        let mut allowed = vec![false; 10];
        allowed[3] = true;
        allowed[7] = true;
        let s = suggest(&m, &cands, 2, Some(&allowed)).unwrap();
        let mut got = s.indices.clone();
        got.sort();
        assert_eq!(got, vec![3, 7]);
        let e = suggest(&m, &cands, 3, Some(&allowed)).unwrap_err().to_string();
        assert!(e.contains("2 of the 10 candidates are usable, fewer than k = 3"), "{e}");
    }

    #[test]
    fn candidates_stay_within_their_ranges() {
        let start = Rng::new(3).isometry(0.5);
        let cands = candidate_poses(&start, 25f64.to_radians(), 0.1, 500, 2, None).unwrap();
        for c in &cands {
            let d = start.inverse() * c;
            assert!(d.rotation.angle() <= 25f64.to_radians() + 1e-12);
            let shift = c.translation.vector - start.translation.vector;
            assert!(shift.amax() <= 0.1 + 1e-12);
        }
        // About a pivot without shifts, the pivot stays where it was.
        let p = Vector3::new(0.0, 0.02, 0.5);
        for c in candidate_poses(&start, 0.6, 0.0, 50, 3, Some(p)).unwrap() {
            assert!((c * nalgebra::Point3::from(p) - start * nalgebra::Point3::from(p)).norm() < 1e-12);
        }
        assert!(candidate_poses(&start, 4.0, 0.1, 5, 0, None).is_err());
        assert!(candidate_poses(&start, 0.4, f64::NAN, 5, 0, None).is_err());
        assert!(candidate_poses(&start, 0.4, 0.1, 5, 0, Some(Vector3::new(f64::NAN, 0.0, 0.0))).is_err());
    }
}
