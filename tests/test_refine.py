"""Maximum-likelihood refinement with covariance (`calibrate(..., refine=True)`)."""

from __future__ import annotations

import handeye
import numpy as np
import pytest
from rigs import as_version_1, make_rig
from scipy.spatial.transform import Rotation


def test_refined_answer_and_uncertainty_on_exact_and_noisy_data():
    exact = make_rig(3, 12, "eye_in_hand", noisy=False)
    cal = handeye.calibrate(exact.robot_poses, exact.camera_poses, setup=exact.setup, refine=True)
    assert np.allclose(cal.X, exact.X, atol=1e-9)
    noisy = make_rig(3, 12, "eye_to_hand", noisy=True)
    cal = handeye.calibrate(noisy.robot_poses, noisy.camera_poses, setup="eye_to_hand", refine=True)
    assert cal.covariance.shape == (6, 6)
    assert np.allclose(cal.covariance, cal.covariance.T)
    assert np.all(np.linalg.eigvalsh(cal.covariance) > 0)
    assert np.allclose(cal.sigma_rotation_deg, np.degrees(np.sqrt(np.diag(cal.covariance)[:3])))
    assert np.allclose(cal.sigma_translation_mm, 1e3 * np.sqrt(np.diag(cal.covariance)[3:]))
    rot, trans = handeye.transform_difference(cal.X, noisy.X)
    # Within a generous 5 sigma of what it reports.
    assert rot < 5 * np.linalg.norm(cal.sigma_rotation_deg)
    assert trans < 5 * np.linalg.norm(cal.sigma_translation_mm)
    assert cal.noise_estimate[0] > 0 and cal.noise_estimate[1] > 0


def test_reported_sigma_matches_the_spread_over_repetitions():
    errors, sigmas = [], []
    for seed in range(40):
        s = handeye.sim.continuous_sequence(seed, frames=40)
        cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, refine=True)
        errors.append(cal.X[:3, 3] - s.X[:3, 3])
        sigmas.append(cal.sigma_translation_mm / 1e3)
    ratio = np.sqrt(np.mean(np.square(sigmas), axis=0)) / np.sqrt(np.mean(np.square(errors), axis=0))
    assert np.all((0.6 < ratio) & (ratio < 1.6)), ratio


def test_refinement_uses_the_poses_robust_kept():
    s = handeye.sim.continuous_sequence(5, frames=60, outlier_fraction=0.2)
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, refine=True)
    assert np.array_equal(~cal.pose_inliers, s.outliers)
    rot, trans = handeye.transform_difference(cal.X, s.X)
    assert rot < 0.2 and trans < 3.0


def test_without_refinement_there_is_no_covariance_and_round_trips_keep_it():
    s = handeye.sim.continuous_sequence(6, frames=30)
    plain = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, refine=False)
    assert plain.covariance is None and plain.sigma_rotation_deg is None and plain.noise_estimate is None
    assert plain.refinement is None
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup)
    back = handeye.Calibration.from_json(cal.to_json())
    assert np.array_equal(back.covariance, cal.covariance)
    assert back.to_dict() == cal.to_dict()
    # A refined calibration as dicts written before the refinement existed stored it: its X and
    # residuals load, with no covariance, refinement or sigma (nothing is made up).
    old = as_version_1(cal.to_dict())
    assert old["refinement"] is not None
    del old["refinement"]
    restored = handeye.Calibration.from_dict(old)
    assert restored.covariance is None and restored.refinement is None and restored.sigma_rotation_deg is None
    np.testing.assert_array_equal(restored.X, cal.X)
    assert restored.residuals.rotation_deg_median == cal.residuals.rotation_deg_median
    # The same dict with its refinement keeps the covariance through the migration.
    np.testing.assert_allclose(handeye.Calibration.from_dict(as_version_1(cal.to_dict())).covariance, cal.covariance)


def test_refinement_is_on_by_default_for_the_robust_method_only():
    s = handeye.sim.continuous_sequence(2, frames=30)
    assert handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup).covariance is not None
    assert handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, method="daniilidis").covariance is None
    named = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, method="tsai_lenz", refine=True)
    assert named.covariance.shape == (6, 6)


def test_solve_axxb_refines_over_the_motions():
    rig = make_rig(4, 12, "eye_in_hand", noisy=False)
    a = [np.linalg.inv(rig.robot_poses[i]) @ rig.robot_poses[i + 1] for i in range(11)]
    b = [rig.camera_poses[i] @ np.linalg.inv(rig.camera_poses[i + 1]) for i in range(11)]
    cal = handeye.solve_axxb(np.array(a), np.array(b))
    assert cal.covariance.shape == (6, 6)
    assert handeye.transform_difference(cal.X, rig.X)[0] < 1e-6
    assert len(cal.refinement["weights"]) == 11
    assert handeye.solve_axxb(np.array(a), np.array(b), refine=False).covariance is None


def test_refinement_settings_are_checked_key_by_key():
    s = handeye.sim.continuous_sequence(3, frames=20)
    bad = [
        ({"loss": "l1"}, "loss"),
        ({"loss": 3}, "loss"),
        ({"loss_scale": -1.0}, "loss_scale"),
        ({"camera_noise_deg_mm": (0.0, 1.0)}, "camera_noise_deg_mm"),
        ({"camera_noise_deg_mm": "0.1"}, "camera_noise_deg_mm"),
        ({"robot_noise_deg_mm": (float("nan"), 0.1)}, "robot_noise_deg_mm"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"max_iterations": True}, "max_iterations"),
        ({"lossy": "huber"}, "unknown key"),
        ({"camera_errors": "drifting"}, "camera_errors"),
        ({"camera_errors": 1}, "camera_errors"),
        ("yes", "refine"),
    ]
    for settings, needle in bad:
        with pytest.raises(handeye.InvalidInputError, match=needle):
            handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, refine=settings)
    assert set(handeye.REFINE_KEYS) == {"loss", "loss_scale", "camera_noise_deg_mm", "robot_noise_deg_mm",
                                        "max_iterations", "camera_errors"}


def test_stated_noise_is_used_and_checked():
    s = handeye.sim.continuous_sequence(5, frames=40, camera_noise_deg_mm=(np.degrees(1e-3), 1.0),
                                        robot_noise_deg_mm=(0.0, 0.0))
    stated = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup,
                               refine={"camera_noise_deg_mm": (np.degrees(1e-3), 1.0), "robot_noise_deg_mm": (0, 0)})
    r = stated.refinement
    assert r["noise_estimated"] is False
    assert 0.6 < r["chi2_per_dof"] < 1.6
    too_small = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup,
                                  refine={"camera_noise_deg_mm": (np.degrees(1e-4), 0.1),
                                          "robot_noise_deg_mm": (0, 0)})
    assert too_small.refinement["chi2_per_dof"] > 50
    # Stating the noise ten times too small shrinks the reported sigma tenfold: it is the caller's
    # claim (no misfit widening for a stated noise), and chi2_per_dof is what shows it is wrong.
    assert np.all(too_small.sigma_rotation_deg < 0.2 * stated.sigma_rotation_deg)
    assert too_small.refinement["misfit"] == [1.0] * 4


def test_robust_losses_discount_a_bad_pose_the_pipeline_kept():
    s = handeye.sim.continuous_sequence(7, frames=40)
    camera = s.camera_poses.copy()
    # A moderate error on one pose, below what RANSAC is asked to catch here.
    camera[13][:3, 3] += [0.008, -0.006, 0.004]
    off = {"ransac": False}
    cauchy = handeye.calibrate(s.robot_poses, camera, setup=s.setup, robust=off, refine={"loss": "cauchy"})
    squared = handeye.calibrate(s.robot_poses, camera, setup=s.setup, robust=off)
    assert cauchy.refinement["loss"] == "cauchy"
    w = np.array(cauchy.refinement["weights"])
    assert w[13] < 0.1 and np.all(np.delete(w, 13) > 0.3)
    assert handeye.transform_difference(cauchy.X, s.X)[1] < handeye.transform_difference(squared.X, s.X)[1]


def test_refine_refuses_an_unknown_camera_scale():
    rig = make_rig(4, 10, "eye_in_hand", noisy=True)
    with pytest.raises(handeye.InvalidInputError, match="andreff_scale"):
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup, method="andreff_scale", refine=True)


def test_camera_poses_from_odometry_are_refined_over_their_steps():
    # Camera poses integrated from steps (visual odometry): their errors accumulate along the path,
    # the pose residuals in time order show it, and X comes from the steps (refine/drift.rs).
    s = handeye.sim.continuous_sequence(8, frames=60, step_rotation_deg=6.0, step_translation_mm=30.0,
                                        smoothness=0.7, camera_noise_deg_mm=(0.0, 0.0),
                                        camera_drift_deg_mm=(np.degrees(1e-3), 1.0))
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup)
    r = cal.refinement
    assert r["camera_errors"] == "accumulating"
    rotation, translation = r["serial_ratios"]
    assert min(rotation, translation) < 0.6, r["serial_ratios"]
    independent = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup,
                                    refine={"camera_errors": "independent"})
    assert independent.refinement["camera_errors"] == "independent"
    assert independent.refinement["serial_ratios"] is None
    # The steps' answer lies within its error bars; the pose model's does not.
    def mahalanobis(c):
        dr = handeye.transform_difference(c.X, s.X)
        e = np.r_[Rotation.from_matrix((np.linalg.inv(s.X) @ c.X)[:3, :3]).as_rotvec(), c.X[:3, 3] - s.X[:3, 3]]
        assert dr[0] < 5
        return float(e @ np.linalg.solve(c.covariance, e))
    assert mahalanobis(cal) < 20.06 < mahalanobis(independent)
    # Round trips keep the model.
    back = handeye.Calibration.from_json(cal.to_json())
    assert back.refinement["camera_errors"] == "accumulating"
    assert back.refinement["serial_ratios"] == r["serial_ratios"]
    # Independent camera noise on the same path keeps the pose refinement.
    white = handeye.sim.continuous_sequence(8, frames=60, step_rotation_deg=6.0, step_translation_mm=30.0,
                                            smoothness=0.7)
    assert handeye.calibrate(white.robot_poses, white.camera_poses, setup=white.setup).refinement[
        "camera_errors"] == "independent"
