"""Maximum-likelihood refinement with covariance (`calibrate(..., refine=True)`)."""

from __future__ import annotations

import handeye
import numpy as np
import pytest
from rigs import make_rig


def test_refined_answer_and_uncertainty_on_exact_and_noisy_data():
    exact = make_rig(3, 12, "eye_in_hand", noisy=False)
    cal = handeye.calibrate(exact.robot_poses, exact.camera_poses, refine=True)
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
        cal = handeye.calibrate(s.robot_poses, s.camera_poses, refine=True)
        errors.append(cal.X[:3, 3] - s.X[:3, 3])
        sigmas.append(cal.sigma_translation_mm / 1e3)
    ratio = np.sqrt(np.mean(np.square(sigmas), axis=0)) / np.sqrt(np.mean(np.square(errors), axis=0))
    assert np.all((0.6 < ratio) & (ratio < 1.6)), ratio


def test_refinement_uses_the_poses_robust_kept():
    s = handeye.sim.continuous_sequence(5, frames=60, outlier_fraction=0.2)
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, refine=True)
    assert np.array_equal(~cal.pose_inliers, s.outliers)
    rot, trans = handeye.transform_difference(cal.X, s.X)
    assert rot < 0.2 and trans < 3.0


def test_without_refinement_there_is_no_covariance_and_round_trips_keep_it():
    s = handeye.sim.continuous_sequence(6, frames=30)
    plain = handeye.calibrate(s.robot_poses, s.camera_poses)
    assert plain.covariance is None and plain.sigma_rotation_deg is None and plain.noise_estimate is None
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, refine=True)
    back = handeye.Calibration.from_json(cal.to_json())
    assert np.array_equal(back.covariance, cal.covariance)
    assert back.to_dict() == cal.to_dict()
    old = plain.to_dict()
    del old["refinement"]  # dicts written before the refinement existed
    assert handeye.Calibration.from_dict(old).covariance is None


def test_refine_needs_absolute_poses():
    a = np.tile(np.eye(4), (3, 1, 1))
    with pytest.raises(TypeError):
        handeye.solve_axxb(a, a, refine=True)


def test_refine_refuses_an_unknown_camera_scale():
    rig = make_rig(4, 10, "eye_in_hand", noisy=True)
    with pytest.raises(handeye.InvalidInputError, match="andreff_scale"):
        handeye.calibrate(rig.robot_poses, rig.camera_poses, method="andreff_scale", refine=True)
