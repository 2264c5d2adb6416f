"""The bundled MoveIt calibration sample (real eye-to-hand data) against MoveIt's published answer."""

from __future__ import annotations

import handeye
import handeye.io
import numpy as np
import pytest
from rigs import MOVEIT_DIR


def test_sample_file(moveit_samples):
    assert isinstance(moveit_samples, handeye.io.PoseData)
    assert moveit_samples.robot_poses.shape == (50, 4, 4)
    assert moveit_samples.camera_poses.shape == (50, 4, 4)
    assert moveit_samples.robot_poses.dtype == np.float64
    assert moveit_samples.setup is None  # MoveIt's file does not store it
    assert moveit_samples.source == str(MOVEIT_DIR / "pose_samples.json")
    np.testing.assert_allclose(moveit_samples.robot_poses[:, 3], np.tile([0, 0, 0, 1], (50, 1)))


def test_load_poses_detects_moveit_format(moveit_samples):
    data = handeye.io.load_poses(MOVEIT_DIR / "pose_samples.json")
    np.testing.assert_array_equal(data.robot_poses, moveit_samples.robot_poses)
    np.testing.assert_array_equal(data.camera_poses, moveit_samples.camera_poses)


def test_reference_file(moveit_reference):
    assert moveit_reference["setup"] == "eye_to_hand"
    assert moveit_reference["X"].shape == (4, 4)
    assert moveit_reference["tolerance"] == {"rotation_deg": 0.5, "translation_mm": 2.0}


@pytest.mark.parametrize("pairs", ["all", "consecutive"])
@pytest.mark.parametrize("method", handeye.METHODS)
def test_matches_moveit_reference(moveit_samples, moveit_reference, method, pairs):
    cal = handeye.calibrate(moveit_samples.robot_poses, moveit_samples.camera_poses, setup="eye_to_hand",
                            method=method, pairs=pairs)
    rot, trans = handeye.transform_difference(cal.X, moveit_reference["X"])
    assert rot < 0.5
    assert trans < 2.0
    assert cal.n_poses == 50
    assert cal.n_motions == (1225 if pairs == "all" else 49)
    # Real data: residuals of a good calibration, neither zero nor large.
    assert 0.01 < cal.residuals.rotation_deg_rms < 1.0
    assert 0.1 < cal.residuals.translation_mm_rms < 20.0


def test_default_method_matches_moveit_reference(moveit_samples, moveit_reference):
    cal = handeye.calibrate(moveit_samples.robot_poses, moveit_samples.camera_poses, setup="eye_to_hand")
    assert cal.method == "robust" and cal.robust.inner_method == "daniilidis"
    rot, trans = handeye.transform_difference(cal.X, moveit_reference["X"])
    assert rot < 0.5 and trans < 2.0
    # This real recording has no bad pose: the robust default rejects none, so before its
    # refinement it is exactly the plain solve on every motion.
    assert cal.pose_inliers.all()
    assert cal.covariance is not None
    closed_form = handeye.calibrate(moveit_samples.robot_poses, moveit_samples.camera_poses, setup="eye_to_hand",
                                    refine=False)
    plain = handeye.calibrate(moveit_samples.robot_poses, moveit_samples.camera_poses, setup="eye_to_hand",
                              method="daniilidis")
    assert np.allclose(closed_form.X, plain.X, atol=1e-12)


def test_wrong_setup_is_refused_and_visibly_wrong_unchecked(moveit_samples, moveit_reference):
    with pytest.raises(handeye.InvalidInputError, match='pass setup="eye_to_hand"'):
        handeye.calibrate(moveit_samples.robot_poses, moveit_samples.camera_poses, setup="eye_in_hand")
    # Unchecked, a named solver's answer is far off (the example: 155.6 deg, 4.4 m) and the
    # residuals say so.
    cal = handeye.calibrate(moveit_samples.robot_poses, moveit_samples.camera_poses, setup="eye_in_hand",
                            method="daniilidis", check=False)
    rot, trans = handeye.transform_difference(cal.X, moveit_reference["X"])
    assert rot > 5.0 or trans > 50.0
    assert cal.residuals.translation_mm_rms > 20.0
