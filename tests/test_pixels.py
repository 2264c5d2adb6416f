"""Calibration from the pixels through the bindings (handeye._core.calibrate_pixels, the default
of handeye.vision.calibrate_from_images): settings, errors, warnings and the stored form, on
simulated board views of a real arm's kinematics (handeye.vision.simulate)."""

from __future__ import annotations

import json
import warnings

import handeye
import numpy as np
import pytest
from handeye import _core
from handeye.vision import calibrate_from_detections, simulate


@pytest.fixture(scope="module")
def views():
    return simulate.board_views(2, "eye_in_hand", 12)


def run(v, **kw):
    cams = v.camera_poses()
    return _core.calibrate_pixels(v.robot_poses, cams, v.object_points, v.image_points, v.intrinsics.K,
                                  v.intrinsics.dist, setup=v.setup, **kw)


def test_the_answer_is_near_the_truth_and_carries_its_report(views):
    cal = run(views)
    rot, trans = handeye.transform_difference(cal.X, views.X)
    assert rot < 0.1 and trans < 1.0, (rot, trans)
    assert cal.Y is not None and cal.covariance.shape == (6, 6)
    fit = cal.reprojection
    assert len(fit["views"]) == 12 and all(v["used"] for v in fit["views"])
    assert 0.2 < fit["pixel_sigma_px"] < 0.45  # simulated at 0.3 px
    assert fit["converged"] and cal.refinement["converged"]
    assert cal.pose_inliers.all()


def test_round_trip_keeps_the_pixel_report(views):
    cal = run(views)
    back = handeye.Calibration.from_json(cal.to_json())
    assert json.loads(json.dumps(back.reprojection)) == json.loads(json.dumps(cal.reprojection))
    assert back.to_json() == cal.to_json()
    assert np.array_equal(back.covariance, cal.covariance) and np.array_equal(back.Y, cal.Y)
    assert np.array_equal(back.pose_inliers, cal.pose_inliers)
    bad = cal.to_dict()
    del bad["reprojection"]["views"][0]["statistic"]
    with pytest.raises(handeye.InvalidInputError, match="reprojection.*statistic"):
        handeye.Calibration.from_dict(bad)


@pytest.mark.parametrize("pixels, match", [
    ({"intrinsics": "sometimes"}, "intrinsics"),
    ({"pixel_noise_px": -1}, "pixel_noise"),
    ({"robot_noise_deg_mm": (0, 1)}, "robot_noise"),
    ({"loss": "l1"}, "loss"),
    ({"reject_quantile": 2}, "reject_quantile"),
    ({"max_iterations": True}, "max_iterations"),
    ({"unknown": 1}, "unknown key"),
    ("huber", "not a dict"),
])
def test_bad_settings_name_the_key(views, pixels, match):
    with pytest.raises(handeye.InvalidInputError, match=match):
        run(views, pixels=pixels)


def test_bad_arrays_name_the_argument(views):
    v = views
    cams = v.camera_poses()
    args = [v.robot_poses, cams, v.object_points, v.image_points, v.intrinsics.K, v.intrinsics.dist]
    cases = [
        (2, [p[:, :2] for p in v.object_points], r"board_points\[0\]"),
        (3, v.image_points[:-1], "image_points"),
        (4, np.eye(4), "camera_matrix"),
        (5, np.zeros(3), "distortion"),
        (4, np.array([[900.0, 1.0, 600], [0, 900, 400], [0, 0, 1]]), "skew"),
    ]
    for slot, value, match in cases:
        bad = list(args)
        bad[slot] = value
        with pytest.raises(handeye.InvalidInputError, match=match):
            _core.calibrate_pixels(*bad, setup="eye_in_hand")
    with pytest.raises(TypeError):
        _core.calibrate_pixels(*args)  # the setup has no default
    nan = [p.copy() for p in v.image_points]
    nan[3][0, 0] = np.nan
    with pytest.raises(handeye.InvalidInputError, match=r"views\[3\]"):
        _core.calibrate_pixels(*args[:3], nan, *args[4:], setup="eye_in_hand")


def test_an_iteration_cap_warns(views):
    with pytest.warns(handeye.ConvergenceWarning, match="iteration cap"):
        cal = run(views, pixels={"max_iterations": 1})
    assert cal.reprojection["converged"] is False
    assert any(f["code"] == "not_converged" for f in cal.diagnostics.findings)
    with warnings.catch_warnings():
        warnings.simplefilter("error", handeye.ConvergenceWarning)
        run(views)


def test_detections_give_the_same_answer_as_the_arrays(views):
    cal, report = calibrate_from_detections(views.detections(), views.robot_poses, views.board, views.intrinsics,
                                            setup="eye_in_hand")
    direct = run(views)
    assert handeye.transform_difference(cal.X, direct.X)[0] < 1e-9
    assert report.final_intrinsics is report.intrinsics  # BIC keeps the right intrinsics
