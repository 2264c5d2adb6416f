"""The convention and unit checks run on every method (issue 14, item 1): each of the 12 methods,
given one of four common mistakes, raises with the fix in its message instead of answering.

The mistakes: the setup left out, the wrong setup, inverted camera poses (target_T_camera for
camera_T_target), camera translations in millimetres against robot ones in metres. On the bundled
MoveIt recording (real, eye-to-hand) and on a simulated eye-in-hand rig.
"""

from __future__ import annotations

import json
import warnings

import handeye
import numpy as np
import pytest
from handeye import cli
from rigs import make_rig

MISTAKES = ("setup left out", "wrong setup", "inverted camera", "camera in mm")
OTHER = {"eye_in_hand": "eye_to_hand", "eye_to_hand": "eye_in_hand"}


@pytest.fixture(scope="module", params=["moveit", "simulated eye-in-hand"])
def recording(request, moveit_samples):
    if request.param == "moveit":
        return moveit_samples.robot_poses, moveit_samples.camera_poses, "eye_to_hand"
    rig = make_rig(21, 20, "eye_in_hand", noisy=True)
    return rig.robot_poses, rig.camera_poses, "eye_in_hand"


def _calibrate(robot, camera, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        return handeye.calibrate(robot, camera, **kwargs)


def _mistake(robot, camera, setup, mistake):
    """(robot, camera, keyword arguments) with `mistake` made."""
    if mistake == "setup left out":
        return robot, camera, {}
    if mistake == "wrong setup":
        return robot, camera, {"setup": OTHER[setup]}
    if mistake == "inverted camera":
        return robot, np.linalg.inv(camera), {"setup": setup}
    mm = camera.copy()
    mm[:, :3, 3] *= 1000.0
    return robot, mm, {"setup": setup}


#: What each mistake's error says: the fix, in the caller's words.
FIX = {
    "setup left out": (TypeError, "setup"),
    "wrong setup": (handeye.InvalidInputError, r"pass setup=\"{right}\""),
    "inverted camera": (handeye.InvalidInputError, "invert the camera poses if they are target_T_camera"),
    "camera in mm": (handeye.InvalidInputError, "convert both to metres"),
}


#: Every method with every mistake, but andreff_scale with millimetres: it estimates the camera's
#: scale, so millimetres are no mistake for it (test_andreff_scale_takes_camera_poses_in_any_unit).
CASES = [(m, k) for m in handeye.METHODS for k in MISTAKES if (m, k) != ("andreff_scale", "camera in mm")]


@pytest.mark.parametrize(("method", "mistake"), CASES)
def test_every_method_refuses_every_mistake_naming_the_fix(recording, method, mistake):
    robot, camera, setup = recording
    robot, camera, kwargs = _mistake(robot, camera, setup, mistake)
    error, fix = FIX[mistake]
    with pytest.raises(error, match=fix.format(right=setup)):
        _calibrate(robot, camera, method=method, **kwargs)


@pytest.mark.parametrize("method", handeye.METHODS)
def test_every_entry_point_refuses_a_left_out_setup_for_every_method(recording, method, tmp_path, capsys):
    """Leaving the setup out is refused by each way in that takes a method, for each method: the
    Python calls with a TypeError naming `setup`, the command line (a file that does not state the
    setup) with usage status 2 naming --setup. With the setup given, each answers."""
    robot, camera, setup = recording
    calls = {
        "calibrate": lambda **kw: _calibrate(robot, camera, method=method, **kw),
        "calibrate_many": lambda **kw: handeye.calibrate_many([(robot, camera)], method=method, **kw),
        "Calibrator": lambda **kw: handeye.Calibrator(method=method, **kw),
    }
    for name, call in calls.items():
        with pytest.raises(TypeError, match="setup"):
            call()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", handeye.WeakDataWarning)
            assert call(setup=setup) is not None, name
    path = tmp_path / "poses.json"
    path.write_text(json.dumps({"units": "m", "robot_poses": robot.tolist(), "camera_poses": camera.tolist()}))
    capsys.readouterr()
    assert cli.main(["calibrate", str(path), "--method", method]) == 2
    assert "does not state the setup; pass --setup eye_in_hand or eye_to_hand" in capsys.readouterr().err
    assert cli.main(["calibrate", str(path), "--method", method, "--setup", setup]) == 0


#: Bounds on each method's X without a mistake: from the robust default, and from the truth (the
#: simulated rig) or MoveIt's reference (a solver's answer, checked by MoveIt to its stated tolerance).
#: Measured: every method within 0.03 deg / 0.39 mm of the default on both; from the truth of the
#: simulated rig 0.017 deg / 0.47 mm at most; from MoveIt's 0.33 deg / 1.16 mm at most (the default
#: 0.32 deg / 1.0 mm).
FROM_DEFAULT = (0.1, 1.0)


def test_the_data_pass_the_checks_for_every_method(recording, moveit_reference):
    # The same data without the mistake: every method answers, close to the robust default and the truth.
    robot, camera, setup = recording
    if setup == "eye_to_hand":
        truth = moveit_reference["X"]
        tolerance = (moveit_reference["tolerance"]["rotation_deg"], moveit_reference["tolerance"]["translation_mm"])
    else:
        truth, tolerance = make_rig(21, 20, "eye_in_hand").X, (0.05, 1.0)
    default = _calibrate(robot, camera, setup=setup)
    for method in handeye.SOLVERS:
        cal = _calibrate(robot, camera, setup=setup, method=method)
        from_default = handeye.transform_difference(cal.X, default.X)
        from_truth = handeye.transform_difference(cal.X, truth)
        assert np.all(np.less(from_default, FROM_DEFAULT)), (method, from_default)
        assert np.all(np.less(from_truth, tolerance)), (method, from_truth)


def test_andreff_scale_takes_camera_poses_in_any_unit(recording):
    robot, camera, setup = recording
    robot, mm, kwargs = _mistake(robot, camera, setup, "camera in mm")
    metres = _calibrate(robot, camera, setup=setup, method="andreff_scale")
    scaled = _calibrate(robot, mm, method="andreff_scale", **kwargs)
    assert scaled.scale == pytest.approx(metres.scale / 1000.0, rel=1e-6)
    assert handeye.transform_difference(scaled.X, metres.X)[0] < 1e-6


def test_check_false_skips_the_checks_for_callers_who_know():
    rig = make_rig(22, 15, "eye_in_hand", noisy=True)
    inverted = np.linalg.inv(rig.camera_poses)
    with pytest.raises(handeye.InvalidInputError, match="invert the camera poses"):
        _calibrate(rig.robot_poses, inverted, setup="eye_in_hand", method="daniilidis")
    cal = _calibrate(rig.robot_poses, inverted, setup="eye_in_hand", method="daniilidis", check=False)
    # Answered as asked: the misfit shows in the residuals.
    assert cal.residuals.rotation_deg_median > 1.0


def test_setup_is_required_everywhere_it_decides_the_answer():
    rig = make_rig(23, 8, "eye_in_hand")
    pairs = [(rig.robot_poses, rig.camera_poses)]
    for call in (lambda: handeye.calibrate(rig.robot_poses, rig.camera_poses),
                 lambda: handeye.calibrate_many(pairs),
                 lambda: handeye.Calibrator(),
                 lambda: handeye._core.check_poses(rig.robot_poses, rig.camera_poses)):
        with pytest.raises(TypeError, match="setup"):
            call()


def test_the_rust_defaults_are_the_python_defaults():
    # CalibrateOptions::default() in the core is the robust pipeline with the refinement; the
    # Python defaults give the same (a robust report and a covariance).
    rig = make_rig(24, 12, "eye_in_hand", noisy=True)
    cal = _calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand")
    assert cal.method == "robust" and cal.robust is not None and cal.covariance is not None
    sig = __import__("inspect").signature(handeye.calibrate)
    assert sig.parameters["method"].default == handeye.DEFAULT_METHOD == "robust"
    assert sig.parameters["check"].default is True
    assert sig.parameters["setup"].default is sig.parameters["setup"].empty
