"""scale="estimate": the default pipeline with the camera's length scale unknown (monocular
cameras, a target of unknown size), through the Python API, the stored form and the command line.
The Monte-Carlo check of its covariance is in crates/handeye/tests/camera_scale.rs."""

from __future__ import annotations

import json
from dataclasses import replace

import handeye
import numpy as np
import pytest
from handeye import cli
from handeye.report import html_report, pose_residuals
from posefiles import write_json
from rigs import SETUPS, frobenius, make_rig


def unscaled(rig, s: float):
    """The rig as a camera of scale `s` sees it (metric = s x given)."""
    cameras = rig.camera_poses.copy()
    cameras[:, :3, 3] /= s
    return replace(rig, camera_poses=cameras)


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("s", [0.37, 2.5])
def test_exact_data_give_x_and_the_scale(setup, s):
    truth = make_rig(70, 12, setup)
    rig = unscaled(truth, s)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, scale="estimate")
    assert cal.method == "robust" and cal.covariance is not None
    assert frobenius(cal.X, truth.X) < 1e-8
    assert abs(cal.scale / s - 1.0) < 1e-9, cal.scale
    assert cal.scale_sigma is not None and 0.0 <= cal.scale_sigma < 1e-6 * s
    # Residuals and per-pose diagnostics are metric: the scale is applied.
    assert cal.residuals.translation_mm_max < 1e-6
    assert cal.pose_residuals.translation_mm_max < 1e-6


def test_noisy_data_give_the_scale_within_its_sigma():
    truth = make_rig(71, 20, "eye_in_hand", noisy=True, rot_noise=1e-3, trans_noise=1e-3)
    rig = unscaled(truth, 0.37)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", scale="estimate")
    assert abs(cal.scale - 0.37) < 4 * cal.scale_sigma, (cal.scale, cal.scale_sigma)
    assert 0.0 < cal.scale_sigma < 0.01
    # The report states it, and its per-pose residuals apply it (metric, near the noise).
    html = html_report(cal, rig.robot_poses, rig.camera_poses)
    assert "camera scale (metric = scale x given)" in html
    assert np.median(pose_residuals(cal, rig.robot_poses, rig.camera_poses)[:, 1]) < 10.0  # mm


def test_the_metric_default_names_the_option():
    rig = unscaled(make_rig(72, 12, "eye_to_hand"), 0.37)
    with pytest.raises(handeye.InvalidInputError, match='scale="estimate"') as err:
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_to_hand")
    assert "--scale estimate" in str(err.value)
    with pytest.raises(handeye.InvalidInputError, match="scale"):
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_to_hand", scale="metres")
    with pytest.raises(handeye.InvalidInputError, match="scale"):
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_to_hand", method="andreff_scale",
                          scale="estimate")


def test_rotations_about_the_flange_origin_are_refused_naming_the_scale():
    robot = make_rig(73, 10, "eye_in_hand").robot_poses.copy()
    robot[:, :3, 3] = 0.0
    rig = unscaled(make_rig(73, 10, "eye_in_hand", robot_poses=robot), 0.37)
    with pytest.raises(handeye.DegenerateMotionError, match="length scale is undetermined"):
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", scale="estimate")


def test_the_scale_and_its_sigma_are_stored():
    rig = unscaled(make_rig(74, 12, "eye_in_hand", noisy=True), 2.5)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", scale="estimate")
    back = handeye.Calibration.from_json(cal.to_json())
    assert back.scale == cal.scale and back.scale_sigma == cal.scale_sigma and cal.scale_sigma > 0
    old = cal.to_dict()
    del old["scale_sigma"]  # dicts written before scale="estimate"
    assert handeye.Calibration.from_dict(old).scale_sigma is None


def test_the_command_line_estimates_the_scale(tmp_path, capsys):
    rig = unscaled(make_rig(75, 12, "eye_in_hand", noisy=True), 0.37)
    path = write_json(tmp_path / "poses.json", rig)
    assert cli.main(["calibrate", str(path), "--scale", "estimate", "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["scale"] - 0.37) < 5 * out["scale_sigma"]
    assert cli.main(["calibrate", str(path), "--scale", "estimate"]) == 0
    assert "camera translation scale: 0.3" in capsys.readouterr().out
    # Without the option the same file is refused, naming it.
    assert cli.main(["calibrate", str(path)]) != 0
    assert "--scale estimate" in capsys.readouterr().err
    assert np.isfinite(out["scale"])
