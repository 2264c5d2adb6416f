"""Long recordings: the robust pipeline's sample of movements (robust max_motions) through the Python API."""

from __future__ import annotations

import handeye
import numpy as np
import pytest


@pytest.fixture(scope="module")
def recording():
    return handeye.sim.continuous_sequence(31, frames=400, outlier_fraction=0.2)


def test_a_budget_below_every_pair_forms_a_sample(recording):
    s = recording
    n = len(s.robot_poses)
    sampled = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, robust={"max_motions": 32 * n})
    every = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, robust={"max_motions": None})
    r = sampled.robust
    assert r.partners == 32 and every.robust.partners is None
    assert 30 * n < r.formed <= 32 * n and every.robust.formed == n * (n - 1) // 2
    # Everything per movement is about the sample, so it stays linear in the poses.
    assert sampled.n_motions == r.formed == len(sampled.motion_pairs) == len(sampled.residuals)
    assert r.motion_inliers.shape == (r.formed,) and r.pose_inliers.shape == (n,)
    pairs = sampled.motion_pairs
    assert np.all(pairs[:, 0] < pairs[:, 1]) and len(np.unique(pairs, axis=0)) == len(pairs)
    # The same verdicts as every pair, so the same refined X.
    assert np.array_equal(~sampled.pose_inliers, s.outliers)
    assert np.array_equal(sampled.pose_inliers, every.pose_inliers)
    rot, trans = handeye.transform_difference(sampled.X, every.X)
    assert rot < 0.01 * every.sigma_rotation_deg.max() and trans < 0.01 * every.sigma_translation_mm.max()


def test_short_recordings_form_every_pair(recording):
    s = recording
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup)
    n = len(s.robot_poses)
    assert cal.robust.partners is None and cal.n_motions == n * (n - 1) // 2
    assert "max_motions" in handeye.ROBUST_KEYS


def test_the_sample_survives_the_round_trip(recording):
    s = recording
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, robust={"max_motions": 10_000})
    back = handeye.Calibration.from_json(cal.to_json())
    assert back.robust.partners == cal.robust.partners == 32
    assert back.to_dict() == cal.to_dict()
    # Results written before the sample existed have no "partners": they formed every pair.
    d = cal.to_dict()
    del d["robust"]["partners"]
    assert handeye.Calibration.from_dict(d).robust.partners is None


@pytest.mark.parametrize("value", [0, -1, 1.5, True, "many"])
def test_bad_budgets_name_the_key(value, recording):
    s = recording
    with pytest.raises(handeye.InvalidInputError, match="max_motions"):
        handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, robust={"max_motions": value})


def test_the_doctor_checks_a_sample_of_a_long_recording():
    s = handeye.sim.continuous_sequence(32, frames=1200)
    defects, pairs = handeye._core.check_poses(s.robot_poses, s.camera_poses, setup=s.setup)
    n = len(s.robot_poses)
    assert len(defects) == len(pairs) < n * (n - 1) // 2
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, refine=False)
    assert cal.robust.partners is not None
    assert np.array_equal(np.array(pairs), cal.motion_pairs), "the doctor checks the movements calibrate forms"
