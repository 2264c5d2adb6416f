"""Every method in handeye.METHODS: exact recovery of a random X (and Y for the robot-world
methods) in both setups, andreff_scale's free scale, the same kind of error as daniilidis on
degenerate and bad input, and the `handeye methods` listing.

cv2 is imported at module level on purpose (the suite needs OpenCV; without it this fails, it does
not skip). It is used to cross-check the robot-world Y against cv2.calibrateRobotWorldHandEye.
"""

from __future__ import annotations

import re
import subprocess
import sys

import cv2
import handeye
import numpy as np
import pytest
from rigs import SETUPS, frobenius, inverse, make_rig, transform
from scipy.spatial.transform import Rotation

ROBOT_WORLD = ("shah", "li")
ALL_METHODS = (
    "tsai_lenz", "park_martin", "horaud_dornaika", "andreff", "andreff_scale", "chou_kamel", "daniilidis", "zhang",
    "zhang_closed_form", "shah", "li",
)


def test_the_eleven_methods():
    assert tuple(handeye.SOLVERS) == ALL_METHODS
    assert tuple(handeye.METHODS) == ("robust",) + ALL_METHODS
    assert set(handeye.method_descriptions()) == {"robust", *ALL_METHODS}


# --- exact recovery ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", [3, 5, 10, 20])
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", ALL_METHODS)
def test_exact_recovery_of_a_random_x(method, setup, n, seed):
    """Random X, random target pose, uniformly random robot orientations, exact camera poses."""
    rig = make_rig(300 + 10 * seed + n, n, setup)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
    assert frobenius(cal.X, rig.X) < 1e-9
    assert np.all(np.isfinite(cal.X))
    assert cal.method == method and cal.setup == setup and cal.n_poses == n
    if method in ROBOT_WORLD:
        # Y = base_T_target (eye-in-hand) or flange_T_target (eye-to-hand)
        assert cal.Y is not None
        assert frobenius(cal.Y, rig.W) < 1e-9
        assert cal.pose_residuals is not None and cal.pose_residuals.rotation_deg_max < 1e-6
    else:
        assert cal.Y is None
    if method == "andreff_scale":
        assert abs(cal.scale - 1.0) < 1e-9
    elif method != "andreff_scale":
        assert cal.scale is None


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", ROBOT_WORLD)
def test_robot_world_y_is_opencvs_base2world(method, setup):
    """Y agrees with OpenCV's base2world inverted (world = the target; for eye-to-hand OpenCV is
    given base_T_flange as base2gripper and returns target_T_flange)."""
    rig = make_rig(77, 8, setup)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
    b2g = [inverse(p) for p in rig.robot_poses] if setup == "eye_in_hand" else list(rig.robot_poses)
    code = {"shah": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH, "li": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}[method]
    r_b2w, t_b2w, _, _ = cv2.calibrateRobotWorldHandEye(
        [c[:3, :3] for c in rig.camera_poses], [c[:3, 3].reshape(3, 1) for c in rig.camera_poses],
        [b[:3, :3] for b in b2g], [b[:3, 3].reshape(3, 1) for b in b2g], method=code)
    assert frobenius(cal.Y, inverse(transform(r_b2w, t_b2w.ravel()))) < 1e-9


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("setup", SETUPS)
def test_andreff_scale_recovers_x_and_the_scale(setup, seed):
    """Camera translations divided by a random s in [0.01, 100] (a monocular / SfM camera): X is
    metric and cal.scale == s (metric = scale x given)."""
    rng = np.random.default_rng(400 + seed)
    s = float(10.0 ** rng.uniform(-2.0, 2.0))
    rig = make_rig(400 + seed, 8 + seed, setup)
    cameras = rig.camera_poses.copy()
    cameras[:, :3, 3] /= s
    cal = handeye.calibrate(rig.robot_poses, cameras, setup=setup, method="andreff_scale")
    assert frobenius(cal.X, rig.X) < 1e-9
    assert abs(cal.scale - s) < 1e-9, (s, cal.scale)
    assert cal.residuals.rotation_deg_max < 1e-6
    # A rotation-first method that assumes a metric camera does not recover X from the same data
    # (the joint Kronecker solve of plain andreff absorbs the scale, as OpenCV's does): the checks
    # refuse it, naming andreff_scale (or the unit, beyond a factor of 30); unchecked, X is off.
    if abs(np.log(s)) > np.log(1.25):
        with pytest.raises(handeye.InvalidInputError, match="andreff_scale|one length unit"):
            handeye.calibrate(rig.robot_poses, cameras, setup=setup, method="tsai_lenz")
    plain = handeye.calibrate(rig.robot_poses, cameras, setup=setup, method="tsai_lenz", check=False)
    if abs(s - 1.0) > 0.05:
        assert frobenius(plain.X, rig.X) > 1e-4


# Regression: the residuals of an andreff_scale calibration once ignored the scale it found and
# compared A X with X B using the camera translations as given (18194 mm max for seed 400,
# s = 0.11, with X and the scale exact).
@pytest.mark.parametrize("setup", SETUPS)
def test_andreff_scale_residuals_use_the_scale(setup):
    rig = make_rig(460, 8, setup)
    cameras = rig.camera_poses.copy()
    cameras[:, :3, 3] /= 2.0
    cal = handeye.calibrate(rig.robot_poses, cameras, setup=setup, method="andreff_scale")
    assert frobenius(cal.X, rig.X) < 1e-9 and abs(cal.scale - 2.0) < 1e-9
    assert cal.residuals.rotation_deg_max < 1e-6
    assert cal.residuals.translation_mm_max < 1e-6, cal.residuals.translation_mm_max


@pytest.mark.parametrize("s", [0.01, 100.0])
def test_andreff_scale_at_the_ends_of_the_range(s):
    rig = make_rig(450, 10, "eye_in_hand")
    cameras = rig.camera_poses.copy()
    cameras[:, :3, 3] /= s
    cal = handeye.calibrate(rig.robot_poses, cameras, setup="eye_in_hand", method="andreff_scale")
    assert frobenius(cal.X, rig.X) < 1e-9
    assert abs(cal.scale - s) < 1e-9


# --- degenerate and bad input: every method fails as daniilidis does ------------------------------

def _one_axis_rig(setup: str):
    """The robot rotates about one fixed axis only (eye-in-hand: the flange's axis stays the base z
    axis): every motion rotates about parallel axes, so part of X is undetermined."""
    rng = np.random.default_rng(11)
    robot = np.array([transform(Rotation.from_euler("z", rng.uniform(-2.5, 2.5)).as_matrix(), rng.uniform(-0.5, 0.5, 3))
                      for _ in range(8)])
    return make_rig(11, 8, setup, robot_poses=robot)


def _case(name: str, setup: str):
    rig = make_rig(12, 8, setup)
    if name == "two poses":
        return rig.robot_poses[:2], rig.camera_poses[:2]
    if name == "one pose":
        return rig.robot_poses[:1], rig.camera_poses[:1]
    if name == "rotations about one axis":
        one = _one_axis_rig(setup)
        return one.robot_poses, one.camera_poses
    if name == "pure translations":
        robot = rig.robot_poses.copy()
        robot[:, :3, :3] = robot[0, :3, :3]
        return robot, make_rig(12, 8, setup, robot_poses=robot).camera_poses
    if name == "nan in a robot pose":
        robot = rig.robot_poses.copy()
        robot[3, 1, 3] = np.nan
        return robot, rig.camera_poses
    if name == "nan in a camera rotation":
        camera = rig.camera_poses.copy()
        camera[5, 0, 1] = np.nan
        return rig.robot_poses, camera
    if name == "inf in a camera translation":
        camera = rig.camera_poses.copy()
        camera[2, 2, 3] = np.inf
        return rig.robot_poses, camera
    raise ValueError(name)


EXPECTED = {
    "two poses": handeye.DegenerateMotionError,
    "one pose": handeye.DegenerateMotionError,
    "rotations about one axis": handeye.DegenerateMotionError,
    "pure translations": handeye.DegenerateMotionError,
    "nan in a robot pose": handeye.InvalidInputError,
    "nan in a camera rotation": handeye.InvalidInputError,
    "inf in a camera translation": handeye.InvalidInputError,
}


def _outcome(robot, camera, setup, method):
    try:
        cal = handeye.calibrate(robot, camera, setup=setup, method=method)
    except handeye.HandEyeError as exc:
        return type(exc), str(exc)
    return None, cal


@pytest.mark.parametrize("case", sorted(EXPECTED))
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", ALL_METHODS)
def test_degenerate_and_bad_input_fail_as_daniilidis_does(method, setup, case):
    robot, camera = _case(case, setup)
    reference, _ = _outcome(robot, camera, setup, "daniilidis")
    assert reference is EXPECTED[case]
    kind, result = _outcome(robot, camera, setup, method)
    if kind is None:  # no method may return a matrix where daniilidis raises
        pytest.fail(f"{method} returned X = {result.X.tolist()} where daniilidis raises {reference.__name__}")
    assert kind is reference, (kind, result)
    if reference is handeye.InvalidInputError:
        assert re.search(r"(robot|camera)_poses\[\d\]", result), result  # names the argument and index
    else:
        assert not issubclass(kind, ValueError)


@pytest.mark.parametrize("method", ALL_METHODS)
def test_one_axis_message_says_what_is_undetermined(method):
    one = _one_axis_rig("eye_in_hand")
    with pytest.raises(handeye.DegenerateMotionError) as info:
        handeye.calibrate(one.robot_poses, one.camera_poses, setup="eye_in_hand", method=method)
    assert "parallel" in str(info.value)


# --- the listing ---------------------------------------------------------------------------------------------

def _methods_listing() -> str:
    out = subprocess.run([sys.executable, "-m", "handeye", "methods"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_handeye_methods_lists_every_method():
    lines = [line for line in _methods_listing().splitlines() if line.strip()]
    names = [line.split()[0] for line in lines]
    assert names == ["robust", *ALL_METHODS], names
    for line in lines:
        assert len(line.split(None, 1)) == 2 and len(line.split(None, 1)[1]) > 20, line  # one line of text


# Regression: zhang_closed_form's line once had no reference (year, paper) as every other has.
@pytest.mark.parametrize("method", ALL_METHODS)
def test_handeye_methods_gives_each_a_reference(method):
    line = next(line for line in _methods_listing().splitlines() if line.split() and line.split()[0] == method)
    text = line.split(None, 1)[1]
    reference = text[text.index("("):] if "(" in text else ""
    assert re.search(r"\b(19|20)\d\d\b", reference), f"no reference (year) for {method}: {text!r}"


INVARIANT_TO_UNITS = ["tsai_lenz", "park_martin", "horaud_dornaika", "chou_kamel", "andreff", "shah", "robust"]
UNIT_DEPENDENT = ["daniilidis", "zhang", "zhang_closed_form", "li"]


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_length_units(setup):
    """docs/methods.md: the same noisy data in millimetres give the same X (in metres) for the
    two-step methods, andreff, shah and the refined default, and a different one for the joint
    algebraic solvers, which weigh rotation against translation equations by the unit."""
    rig = make_rig(7, 12, setup, noisy=True)
    robot_mm, camera_mm = rig.robot_poses.copy(), rig.camera_poses.copy()
    robot_mm[:, :3, 3] *= 1e3
    camera_mm[:, :3, 3] *= 1e3
    for method in INVARIANT_TO_UNITS + UNIT_DEPENDENT:
        metres = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method).X
        millimetres = handeye.calibrate(robot_mm, camera_mm, setup=setup, method=method).X.copy()
        millimetres[:3, 3] *= 1e-3
        rot, trans = handeye.transform_difference(metres, millimetres)
        if method in INVARIANT_TO_UNITS:
            assert rot < 1e-6 and trans < 1e-6, (method, rot, trans)
        else:
            assert rot > 1e-3 or trans > 1e-3, (method, rot, trans)
