"""Errors: the exception class, its message and attributes, for every kind of bad input; and a
property test that no input ever gives a NaN X, a Rust panic or a foreign exception."""

from __future__ import annotations

import handeye
import numpy as np
import pytest
from fuzzing import budget
from fuzzing import record as count
from hypothesis import event, given
from hypothesis import strategies as st
from rigs import SETUPS, frobenius, make_rig, transform
from scipy.spatial.transform import Rotation


@pytest.fixture
def rig(setup):
    return make_rig(1, 6, setup)


def calibrate(rig, robot=None, camera=None, **kwargs):
    kwargs.setdefault("setup", rig.setup)
    return handeye.calibrate(rig.robot_poses if robot is None else robot,
                             rig.camera_poses if camera is None else camera, **kwargs)


# --- invalid values -----------------------------------------------------------------------------

def test_nan_in_robot_pose_names_argument_and_index(rig):
    robot = rig.robot_poses.copy()
    robot[3, 1, 2] = np.nan
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, robot=robot)
    exc = info.value
    assert isinstance(exc, ValueError)
    assert isinstance(exc, handeye.HandEyeError)
    assert "robot_poses[3]" in str(exc)
    assert "NaN" in str(exc)
    assert exc.argument == "robot_poses"
    assert exc.index == 3


def test_inf_in_camera_pose(rig):
    camera = rig.camera_poses.copy()
    camera[2, 0, 3] = np.inf
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, camera=camera)
    assert "camera_poses[2]" in str(info.value)
    assert "infinity" in str(info.value)
    assert info.value.argument == "camera_poses"
    assert info.value.index == 2


def test_negative_infinity_in_translation(rig):
    robot = rig.robot_poses.copy()
    robot[0, 2, 3] = -np.inf
    with pytest.raises(handeye.InvalidInputError, match=r"robot_poses\[0\]"):
        calibrate(rig, robot=robot)


@pytest.mark.parametrize("which", ["robot_poses", "camera_poses"])
def test_wrong_shape(rig, which):
    robot, camera = rig.robot_poses, rig.camera_poses
    if which == "robot_poses":
        robot = robot[:, :3, :]
    else:
        camera = camera[:, :3, :]
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, robot=robot, camera=camera)
    msg = str(info.value)
    assert which in msg
    assert "(N, 4, 4)" in msg
    assert "(6, 3, 4)" in msg
    assert info.value.argument == which
    assert info.value.index is None


@pytest.mark.parametrize("shape", [(4, 4), (6, 4), (6, 4, 4, 1), (), (6, 3, 3)])
def test_other_wrong_shapes(rig, shape):
    robot = np.zeros(shape) if shape != (4, 4) else np.eye(4)
    with pytest.raises(handeye.InvalidInputError, match=r"\(N, 4, 4\)"):
        calibrate(rig, robot=robot)


def test_different_numbers_of_poses(rig):
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, camera=rig.camera_poses[:5])
    msg = str(info.value)
    assert "robot_poses" in msg and "camera_poses" in msg
    assert "6" in msg and "5" in msg


def test_not_numbers(rig):
    with pytest.raises(handeye.InvalidInputError, match="robot_poses"):
        calibrate(rig, robot="not poses")
    with pytest.raises(handeye.InvalidInputError, match="camera_poses"):
        calibrate(rig, camera=[[1, 2], [3]])


def test_scaled_rotation(rig):
    robot = rig.robot_poses.copy()
    robot[2, :3, :3] *= 2.0
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, robot=robot)
    msg = str(info.value)
    assert "robot_poses[2]" in msg
    assert "scaled" in msg
    assert "2.0" in msg
    assert info.value.index == 2


def test_reflection(rig):
    camera = rig.camera_poses.copy()
    camera[4, :3, 0] *= -1.0
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, camera=camera)
    msg = str(info.value)
    assert "camera_poses[4]" in msg
    assert "determinant" in msg
    assert info.value.argument == "camera_poses" and info.value.index == 4


def test_wrong_last_row(rig):
    robot = rig.robot_poses.copy()
    robot[1, 3, 0] = 0.1
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, robot=robot)
    assert "robot_poses[1]" in str(info.value)
    assert "last row" in str(info.value)


def test_column_major_matrices_are_refused(rig):
    """Transposed (column-major) matrices have the translation in the last row."""
    with pytest.raises(handeye.InvalidInputError, match="last row"):
        calibrate(rig, robot=np.swapaxes(rig.robot_poses, 1, 2))


def test_skewed_rotation_beyond_tolerance(rig):
    robot = rig.robot_poses.copy()
    robot[0, :3, :3] = robot[0, :3, :3] @ np.array([[1, 0.2, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(handeye.InvalidInputError, match="orthonormal"):
        calibrate(rig, robot=robot)


def test_near_rotation_is_projected(rig):
    """(I + [dv]x) R with |dv| = 0.03 is accepted and projected onto SO(3)."""
    rng = np.random.default_rng(3)
    robot = rig.robot_poses.copy()
    camera = rig.camera_poses.copy()
    for poses, k in ((robot, 1), (camera, 4)):
        dv = rng.normal(size=3)
        dv *= 0.03 / np.linalg.norm(dv)
        skew = np.array([[0, -dv[2], dv[1]], [dv[2], 0, -dv[0]], [-dv[1], dv[0], 0]])
        poses[k, :3, :3] = (np.eye(3) + skew) @ poses[k, :3, :3]
        r = poses[k, :3, :3]
        assert 1e-4 < np.linalg.norm(r.T @ r - np.eye(3)) < 1e-2
    for method in handeye.METHODS:
        cal = calibrate(rig, robot=robot, camera=camera, method=method)
        assert np.all(np.isfinite(cal.X))
        np.testing.assert_allclose(cal.X[:3, :3].T @ cal.X[:3, :3], np.eye(3), atol=1e-12)
        rot, trans = handeye.transform_difference(cal.X, rig.X)
        assert rot < 5.0 and trans < 200.0  # a 0.03 rad perturbation of two poses, no more


def test_rotation_tolerance_is_honoured(rig):
    robot = rig.robot_poses.copy()
    dv = np.array([0.03, 0.0, 0.0])
    skew = np.array([[0, -dv[2], dv[1]], [dv[2], 0, -dv[0]], [-dv[1], dv[0], 0]])
    robot[1, :3, :3] = (np.eye(3) + skew) @ robot[1, :3, :3]
    with pytest.raises(handeye.InvalidInputError, match=r"robot_poses\[1\]"):
        calibrate(rig, robot=robot, rotation_tolerance=1e-5)


# --- unknown options and bad settings ----------------------------------------------------------

def test_unknown_method_lists_the_valid_ones(rig):
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, method="tsai")
    msg = str(info.value)
    assert "tsai" in msg
    for name in handeye.METHODS:
        assert name in msg
    assert info.value.argument == "method"


def test_unknown_setup_lists_the_valid_ones(rig):
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, setup="eye_on_hand")
    msg = str(info.value)
    assert "eye_on_hand" in msg
    assert "eye_in_hand" in msg and "eye_to_hand" in msg
    assert info.value.argument == "setup"


def test_unknown_pairs_lists_the_valid_ones(rig):
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, pairs="random")
    msg = str(info.value)
    assert "random" in msg
    assert "all" in msg and "consecutive" in msg
    assert info.value.argument == "pairs"


def test_unknown_method_in_solve_axxb():
    rig = make_rig(1, 4, "eye_in_hand")
    A = [rig.robot_motion(0, k) for k in (1, 2, 3)]
    B = [rig.camera_motion(0, k) for k in (1, 2, 3)]
    with pytest.raises(handeye.InvalidInputError, match="zhang_closed_form"):
        handeye.solve_axxb(A, B, method="park")


def test_max_iterations_zero(rig):
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, method="zhang", max_iterations=0)
    assert "max_iterations" in str(info.value)
    assert info.value.argument == "max_iterations"


def test_negative_max_iterations():
    rig = make_rig(1, 6, "eye_in_hand")
    # Regression: this once raised OverflowError from the conversion to an unsigned integer.
    for bad in (-1, 2**70, 2.5, "ten"):
        with pytest.raises(handeye.InvalidInputError, match="max_iterations"):
            calibrate(rig, method="zhang", max_iterations=bad)


@pytest.mark.parametrize("kwargs, name", [
    ({"tolerance": -1.0}, "tolerance"),
    ({"tolerance": float("nan")}, "tolerance"),
    ({"rotation_tolerance": 0.0}, "rotation_tolerance"),
    ({"rotation_tolerance": float("inf")}, "rotation_tolerance"),
])
def test_bad_tolerances(rig, kwargs, name):
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, method="zhang", **kwargs)
    assert name in str(info.value)


def test_convergence_error(rig):
    with pytest.raises(handeye.ConvergenceError) as info:
        calibrate(rig, method="zhang", max_iterations=1, tolerance=0.0)
    msg = str(info.value)
    assert "1 iterations" in msg or "1 iteration" in msg
    assert "max_iterations" in msg
    assert not isinstance(info.value, ValueError)


@pytest.mark.parametrize("method", handeye.METHODS)
def test_x0_with_nan(rig, method):
    x0 = rig.X.copy()
    x0[0, 1] = np.nan
    with pytest.raises(handeye.InvalidInputError) as info:
        calibrate(rig, method=method, x0=x0)
    assert "x0" in str(info.value)
    assert info.value.argument == "x0"


@pytest.mark.parametrize("x0", [np.eye(3), np.zeros((4, 4)), np.eye(4)[None]])
def test_bad_x0(rig, x0):
    with pytest.raises(handeye.InvalidInputError, match="x0"):
        calibrate(rig, method="zhang", x0=x0)


# --- data that cannot determine X --------------------------------------------------------------

@pytest.mark.parametrize("n", [0, 1, 2])
def test_too_few_poses(rig, n):
    with pytest.raises(handeye.DegenerateMotionError) as info:
        calibrate(rig, robot=rig.robot_poses[:n], camera=rig.camera_poses[:n])
    assert "3" in str(info.value)
    assert not isinstance(info.value, ValueError)


@pytest.mark.parametrize("method", handeye.METHODS)
def test_rotations_about_one_fixed_axis(method):
    """Eye-in-hand, the robot rotates only about the base z axis: the camera rotation axes are all
    parallel, and the translation of X along that axis is undetermined."""
    rng = np.random.default_rng(5)
    robot = np.array([
        transform(Rotation.from_euler("z", rng.uniform(-2.5, 2.5)).as_matrix(), rng.uniform(-0.5, 0.5, 3))
        for _ in range(8)
    ])
    rig = make_rig(5, 8, "eye_in_hand", robot_poses=robot)
    with pytest.raises(handeye.DegenerateMotionError) as info:
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", method=method)
    msg = str(info.value)
    assert "parallel" in msg
    assert "translation" in msg


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", handeye.METHODS)
def test_pure_translations(setup, method):
    rng = np.random.default_rng(6)
    r = Rotation.random(random_state=rng).as_matrix()
    robot = np.array([transform(r, rng.uniform(-0.5, 0.5, 3)) for _ in range(6)])
    rig = make_rig(6, 6, setup, robot_poses=robot)
    with pytest.raises(handeye.DegenerateMotionError) as info:
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
    assert "rotat" in str(info.value)


def test_identical_poses():
    rig = make_rig(7, 5, "eye_in_hand", robot_poses=np.repeat(np.eye(4)[None], 5, axis=0))
    with pytest.raises(handeye.DegenerateMotionError):
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand")


def test_solve_axxb_errors():
    rig = make_rig(8, 5, "eye_in_hand")
    A = np.array([rig.robot_motion(0, k) for k in range(1, 5)])
    B = np.array([rig.camera_motion(0, k) for k in range(1, 5)])
    with pytest.raises(handeye.InvalidInputError) as info:
        handeye.solve_axxb(A, B[:3])
    assert "A" in str(info.value) and "B" in str(info.value)
    bad = A.copy()
    bad[2, 0, 0] = np.nan
    with pytest.raises(handeye.InvalidInputError) as info:
        handeye.solve_axxb(bad, B)
    assert "A[2]" in str(info.value)
    assert info.value.argument == "A" and info.value.index == 2
    with pytest.raises(handeye.DegenerateMotionError):
        handeye.solve_axxb(A[:1], B[:1])
    with pytest.raises(handeye.InvalidInputError, match="B"):
        handeye.solve_axxb(A, B[:, :3, :3])


# --- no NaN, no panic, no foreign exception for any input --------------------------------------

SPECIAL = [np.nan, np.inf, -np.inf, 1e308, -1e308, 1e-308, 5e-324, 0.0, -0.0, 1.0, -1.0, 1e150]


def _assert_sane(call, record=False, target=None):
    """Either a finite rigid X, or a HandEyeError; anything else (PanicException, TypeError,
    OverflowError, ...) fails. `target` counts the input for benchmarks/fuzz.py."""
    try:
        cal = call()
    except handeye.HandEyeError as exc:
        assert not isinstance(exc, handeye.InternalError), exc  # a bug, not a refusal
        if record:
            event(type(exc).__name__)
        if target:
            count(target, str(exc))
        return
    if record:
        event("result")
    if target:
        count(target)
    X = cal.X
    assert X.shape == (4, 4)
    assert np.all(np.isfinite(X)), X
    np.testing.assert_allclose(X[:3, :3].T @ X[:3, :3], np.eye(3), atol=1e-6)
    np.testing.assert_array_equal(X[3], [0, 0, 0, 1])
    assert np.all(np.isfinite(cal.residuals.rotation_deg))


@st.composite
def pose_arrays(draw, n, valid=False):
    """Random arrays: shapes among (N, 4, 4), (N, 3, 3), (4, 4); values raw (any float, huge,
    NaN, Inf), or valid rigid transforms with optional corruption of some entries."""
    kind = "rigid" if valid else draw(st.sampled_from(["rigid", "rigid", "raw", "special"]))
    shape = (n, 4, 4) if valid else draw(st.sampled_from([(n, 4, 4), (n, 4, 4), (n, 3, 3), (4, 4)]))
    size = int(np.prod(shape))
    if kind == "raw":
        values = draw(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=size, max_size=size))
        return np.array(values, dtype=float).reshape(shape)
    if kind == "special":
        values = draw(st.lists(st.sampled_from(SPECIAL), min_size=size, max_size=size))
        return np.array(values, dtype=float).reshape(shape)
    seed = draw(st.integers(0, 2**32 - 1))
    scale = draw(st.sampled_from([1e-9, 1e-3, 1.0, 1e3, 1e12, 1e200]))
    rng = np.random.default_rng(seed)
    m = max(n, 1)
    poses = np.tile(np.eye(4), (m, 1, 1))
    poses[:, :3, :3] = Rotation.random(m, random_state=rng).as_matrix()
    poses[:, :3, 3] = rng.normal(size=(m, 3)) * scale
    if draw(st.booleans()):  # all rotations about one axis, or none
        poses[:, :3, :3] = poses[0, :3, :3] if draw(st.booleans()) else Rotation.from_euler(
            "z", rng.uniform(-3, 3, (m, 1))).as_matrix()
    for _ in range(draw(st.integers(0, 1 if valid else 2))):
        k, r, c = rng.integers(0, m), rng.integers(0, 4), rng.integers(0, 4)
        poses[k, r, c] = draw(st.sampled_from(SPECIAL + [poses[k, r, c] * 1.001]))
    poses = poses[:n]
    if shape == (4, 4):
        return poses[0] if n else np.eye(4)
    if shape[1:] == (3, 3):
        return poses[:, :3, :3]
    return poses


@st.composite
def calibrate_inputs(draw):
    n = draw(st.integers(0, 7))
    if draw(st.booleans()):  # rigid (N, 4, 4) pairs, at most one corrupted entry each
        return draw(pose_arrays(n, valid=True)), draw(pose_arrays(n, valid=True))
    n2 = n if draw(st.integers(0, 5)) else draw(st.integers(0, 7))
    return draw(pose_arrays(n)), draw(pose_arrays(n2))


@pytest.mark.fuzz
@budget(300)
@given(data=calibrate_inputs(), setup=st.sampled_from(SETUPS), method=st.sampled_from(handeye.METHODS),
       pairs=st.sampled_from(["all", "consecutive"]))
def test_calibrate_never_panics_or_returns_nan(data, setup, method, pairs):
    robot, camera = data
    _assert_sane(lambda: handeye.calibrate(robot, camera, setup=setup, method=method, pairs=pairs), record=True,
                 target="calibrate (pose arrays, tests/test_errors.py)")


@pytest.mark.fuzz
@budget(300)
@given(data=calibrate_inputs(), method=st.sampled_from(handeye.METHODS))
def test_solve_axxb_never_panics_or_returns_nan(data, method):
    a, b = data
    _assert_sane(lambda: handeye.solve_axxb(a, b, method=method), record=True,
                 target="solve_axxb (motion arrays, tests/test_errors.py)")


@pytest.mark.fuzz
@budget(100)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 8), setup=st.sampled_from(SETUPS),
       method=st.sampled_from(handeye.METHODS), scale=st.sampled_from([1e-6, 1e-3, 1.0, 1e3, 1e6]))
def test_unrelated_valid_poses_give_finite_x_or_an_error(seed, n, setup, method, scale):
    """Valid rigid transforms that do not fit any X (robot and camera poses drawn independently):
    the solver still returns a finite rigid X or says why not."""
    rng = np.random.default_rng(seed)

    def poses():
        p = np.tile(np.eye(4), (n, 1, 1))
        p[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
        p[:, :3, 3] = rng.normal(size=(n, 3)) * scale
        return p

    robot, camera = poses(), poses()
    _assert_sane(lambda: handeye.calibrate(robot, camera, setup=setup, method=method), record=True,
                 target="calibrate (unrelated valid poses, tests/test_errors.py)")


@pytest.mark.parametrize("method", handeye.METHODS)
def test_returned_x_is_never_nan_on_the_error_cases(method):
    """Every bad input above ends in an exception, never in a result carrying NaN."""
    rig = make_rig(2, 6, "eye_in_hand")
    cases = []
    for k, value in enumerate([np.nan, np.inf, -np.inf, 1e308]):
        r = rig.robot_poses.copy()
        r[k % 6, k % 3, k % 4] = value
        cases.append((r, rig.camera_poses))
    cases.append((rig.robot_poses * 2.0, rig.camera_poses))
    cases.append((rig.robot_poses[:2], rig.camera_poses[:2]))
    for robot, camera in cases:
        _assert_sane(lambda robot=robot, camera=camera: handeye.calibrate(robot, camera, setup="eye_in_hand",
                                                                          method=method))
    assert frobenius(handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", method=method).X,
                     rig.X) < 1e-9
