"""The Python API's contract: types, shapes, echoes, derived quantities, serialisation, input forms."""

from __future__ import annotations

import json

import handeye
import numpy as np
import pytest
from rigs import SETUPS, as_version_1, frobenius, inverse, make_rig
from scipy.spatial.transform import Rotation

PAIRS = ("all", "consecutive")


def test_constants():
    assert handeye.SOLVERS == (
        "tsai_lenz", "park_martin", "horaud_dornaika", "andreff", "andreff_scale", "chou_kamel",
        "daniilidis", "zhang", "zhang_closed_form", "shah", "li",
    )
    assert handeye.METHODS == ("robust",) + handeye.SOLVERS
    assert handeye.DEFAULT_METHOD == "robust"
    assert handeye.SETUPS == ("eye_in_hand", "eye_to_hand")
    assert handeye.PAIRS == ("all", "consecutive")
    descriptions = handeye.method_descriptions()
    assert tuple(descriptions) == handeye.METHODS
    assert all(isinstance(v, str) and v for v in descriptions.values())
    assert isinstance(handeye.__version__, str) and handeye.__version__


def test_exception_hierarchy():
    assert issubclass(handeye.InvalidInputError, handeye.HandEyeError)
    assert issubclass(handeye.InvalidInputError, ValueError)
    assert issubclass(handeye.DegenerateMotionError, handeye.HandEyeError)
    assert issubclass(handeye.ConvergenceError, handeye.HandEyeError)
    assert issubclass(handeye.PoseFileError, handeye.InvalidInputError)


def assert_rigid(X: np.ndarray) -> None:
    assert isinstance(X, np.ndarray)
    assert X.dtype == np.float64
    assert X.shape == (4, 4)
    assert np.all(np.isfinite(X))
    assert np.array_equal(X[3], [0.0, 0.0, 0.0, 1.0])
    r = X[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(r) - 1.0) < 1e-12


@pytest.mark.parametrize("pairs", PAIRS)
@pytest.mark.parametrize("method", handeye.METHODS)
@pytest.mark.parametrize("setup", SETUPS)
def test_calibration_contract(setup, method, pairs):
    rig = make_rig(3, 9, setup, noisy=True)
    n = rig.n
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method, pairs=pairs)

    assert isinstance(cal, handeye.Calibration)
    assert_rigid(cal.X)
    assert cal.setup == setup
    assert cal.method == method
    if method == "zhang":
        assert isinstance(cal.iterations, int) and not isinstance(cal.iterations, bool)
        assert 1 <= cal.iterations <= 100
    else:
        assert cal.iterations is None
    assert cal.n_poses == n

    expected_pairs = (
        [(i, j) for i in range(n) for j in range(i + 1, n)] if pairs == "all" else [(i, i + 1) for i in range(n - 1)]
    )
    assert cal.n_motions == (n * (n - 1) // 2 if pairs == "all" else n - 1)
    assert isinstance(cal.motion_pairs, np.ndarray)
    assert cal.motion_pairs.dtype == np.int64
    assert cal.motion_pairs.shape == (cal.n_motions, 2)
    assert [tuple(p) for p in cal.motion_pairs.tolist()] == expected_pairs

    res = cal.residuals
    for arr in (res.rotation_deg, res.translation_mm):
        assert isinstance(arr, np.ndarray)
        assert arr.dtype == np.float64
        assert arr.shape == (cal.n_motions,)
        assert np.all(np.isfinite(arr)) and np.all(arr >= 0)
    rot, tr = res.rotation_deg, res.translation_mm
    assert res.rotation_deg_rms == pytest.approx(np.sqrt(np.mean(rot**2)), rel=1e-12)
    assert res.rotation_deg_median == pytest.approx(np.median(rot), rel=1e-12)
    assert res.rotation_deg_max == np.max(rot)
    assert res.translation_mm_rms == pytest.approx(np.sqrt(np.mean(tr**2)), rel=1e-12)
    assert res.translation_mm_median == pytest.approx(np.median(tr), rel=1e-12)
    assert res.translation_mm_max == np.max(tr)
    summary = res.summary()
    assert summary == {
        "rotation_deg_rms": res.rotation_deg_rms,
        "rotation_deg_median": res.rotation_deg_median,
        "rotation_deg_max": res.rotation_deg_max,
        "translation_mm_rms": res.translation_mm_rms,
        "translation_mm_median": res.translation_mm_median,
        "translation_mm_max": res.translation_mm_max,
    }
    # Noise of ~0.002 rad / ~2 mm on the camera poses: residuals of that order, not zero.
    assert 0.0 < res.rotation_deg_rms < 1.0
    assert 0.0 < res.translation_mm_rms < 20.0

    np.testing.assert_array_equal(cal.rotation, cal.X[:3, :3])
    np.testing.assert_array_equal(cal.translation, cal.X[:3, 3])
    np.testing.assert_allclose(cal.translation_mm, cal.X[:3, 3] * 1000.0, rtol=1e-15)

    obs = cal.observability
    assert isinstance(obs, handeye.Observability)
    assert 2 <= obs.rotating_motions <= cal.n_motions
    assert 1.0 <= obs.axis_spread_deg <= 180.0
    assert len(obs.dominant_axis) == 3
    assert np.linalg.norm(obs.dominant_axis) == pytest.approx(1.0, abs=1e-9)
    assert isinstance(repr(cal), str) and method in repr(cal)


def test_residuals_match_an_independent_computation(noisy_rig):
    """The residuals are the documented disagreement of A X and X B per motion (i, j), with
    A_ij = inv(g_i) g_j (g = base_T_flange, or its inverse eye-to-hand), B_ij = c_i inv(c_j)."""
    rig = noisy_rig
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup)
    X = cal.X
    for k, (i, j) in enumerate(cal.motion_pairs.tolist()):
        ax = rig.robot_motion(i, j) @ X
        xb = X @ rig.camera_motion(i, j)
        angle = np.degrees(Rotation.from_matrix(ax[:3, :3].T @ xb[:3, :3]).magnitude())
        assert cal.residuals.rotation_deg[k] == pytest.approx(angle, abs=1e-9)
        assert cal.residuals.translation_mm[k] == pytest.approx(np.linalg.norm(ax[:3, 3] - xb[:3, 3]) * 1e3, abs=1e-9)


@pytest.mark.parametrize("method", handeye.METHODS)
def test_quaternions(noisy_rig, method):
    cal = handeye.calibrate(noisy_rig.robot_poses, noisy_rig.camera_poses, setup=noisy_rig.setup, method=method)
    wxyz, xyzw = cal.quaternion_wxyz, cal.quaternion_xyzw
    assert wxyz.shape == (4,) and xyzw.shape == (4,)
    assert np.linalg.norm(wxyz) == pytest.approx(1.0, abs=1e-12)
    assert wxyz[0] >= 0.0
    np.testing.assert_array_equal(xyzw, [wxyz[1], wxyz[2], wxyz[3], wxyz[0]])
    scipy_xyzw = Rotation.from_matrix(cal.X[:3, :3]).as_quat()
    assert min(np.linalg.norm(xyzw - scipy_xyzw), np.linalg.norm(xyzw + scipy_xyzw)) < 1e-12
    # And back: the quaternion is Hamilton (SciPy's convention), not JPL.
    np.testing.assert_allclose(Rotation.from_quat(xyzw).as_matrix(), cal.X[:3, :3], atol=1e-12)


def test_trace_of_iterative_method(noisy_rig):
    cal = handeye.calibrate(noisy_rig.robot_poses, noisy_rig.camera_poses, setup=noisy_rig.setup, method="zhang")
    assert isinstance(cal.trace, np.ndarray)
    assert cal.trace.dtype == np.float64
    assert cal.trace.ndim == 3 and cal.trace.shape[1:] == (4, 4)
    assert cal.trace.shape[0] == cal.iterations
    np.testing.assert_allclose(cal.trace[-1], cal.X, rtol=0, atol=1e-12)
    for x in cal.trace:
        np.testing.assert_allclose(x[:3, :3].T @ x[:3, :3], np.eye(3), atol=1e-9)
        np.testing.assert_array_equal(x[3], [0, 0, 0, 1])


@pytest.mark.parametrize("method", ["daniilidis", "zhang_closed_form"])
def test_no_trace_for_closed_form_methods(exact_rig, method):
    cal = handeye.calibrate(exact_rig.robot_poses, exact_rig.camera_poses, setup=exact_rig.setup, method=method)
    assert cal.trace is None


def test_keep_trace_false_keeps_no_iterates(exact_rig):
    cal = handeye.calibrate(exact_rig.robot_poses, exact_rig.camera_poses, setup=exact_rig.setup, method="zhang",
                            keep_trace=False)
    assert cal.trace is None or cal.trace.shape[0] == 0
    assert isinstance(cal.iterations, int)


def _assert_same_calibration(a: handeye.Calibration, b: handeye.Calibration) -> None:
    for name in ("X", "motion_pairs", "trace", "singular_values"):
        va, vb = getattr(a, name), getattr(b, name)
        if va is None:
            assert vb is None, name
            continue
        assert isinstance(vb, np.ndarray), name
        assert va.dtype == vb.dtype, name
        assert va.shape == vb.shape, name
        assert np.array_equal(va, vb), name
    for name in ("rotation_deg", "translation_mm"):
        va, vb = getattr(a.residuals, name), getattr(b.residuals, name)
        assert va.dtype == vb.dtype and va.shape == vb.shape and np.array_equal(va, vb), name
    assert a.residuals.summary() == b.residuals.summary()
    for name in ("setup", "method", "iterations", "n_poses", "n_motions"):
        assert getattr(a, name) == getattr(b, name), name
        assert type(getattr(a, name)) is type(getattr(b, name)), name
    assert a.observability.to_dict() == b.observability.to_dict()
    assert np.array_equal(a.quaternion_wxyz, b.quaternion_wxyz)
    assert np.array_equal(a.translation_mm, b.translation_mm)


@pytest.mark.parametrize("keep_trace", [True, False])
@pytest.mark.parametrize("method", handeye.METHODS)
@pytest.mark.parametrize("setup", SETUPS)
def test_json_round_trip_is_lossless(setup, method, keep_trace):
    rig = make_rig(11, 7, setup, noisy=True)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method, keep_trace=keep_trace)
    text = cal.to_json()
    back = handeye.Calibration.from_json(text)
    _assert_same_calibration(cal, back)
    # And a second trip gives the same text.
    assert back.to_json() == text
    d = cal.to_dict()
    json.dumps(d, allow_nan=False)  # plain JSON types only, no NaN
    assert d["format"] == "handeye.calibration/2"
    assert d["X"] == cal.X.tolist()
    _assert_same_calibration(cal, handeye.Calibration.from_dict(d))


@pytest.mark.parametrize("method", ["robust", "daniilidis"])
def test_version_1_files_are_migrated(method):
    rig = make_rig(11, 7, "eye_in_hand", noisy=True)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", method=method)
    back = handeye.Calibration.from_dict(as_version_1(cal.to_dict()))
    _assert_same_calibration(cal, back)
    if cal.refinement is not None:
        assert np.array_equal(back.covariance, cal.covariance)
        assert back.refinement["converged"] is None  # version 1 did not record it
        assert back.to_dict()["format"] == "handeye.calibration/2"


def test_a_version_2_file_must_have_every_key():
    rig = make_rig(11, 7, "eye_in_hand", noisy=True)
    d = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand").to_dict()
    del d["reprojection"]
    with pytest.raises(handeye.InvalidInputError, match="reprojection.*missing"):
        handeye.Calibration.from_dict(d)
    d = as_version_1(handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand").to_dict())
    d["format"] = "handeye.calibration/2"
    with pytest.raises(handeye.InvalidInputError, match="missing|shape"):
        handeye.Calibration.from_dict(d)
    d["format"] = "handeye.calibration/99"
    with pytest.raises(handeye.InvalidInputError, match="newer handeye"):
        handeye.Calibration.from_dict(d)


AXXB_METHODS = tuple(m for m in handeye.METHODS if m not in ("shah", "li"))


@pytest.mark.parametrize("method", ["shah", "li"])
def test_robot_world_methods_need_absolute_poses(method):
    rig = make_rig(2, 6, "eye_in_hand")
    A = np.array([rig.robot_motion(i, i + 1) for i in range(rig.n - 1)])
    B = np.array([rig.camera_motion(i, i + 1) for i in range(rig.n - 1)])
    with pytest.raises(handeye.InvalidInputError, match="absolute poses"):
        handeye.solve_axxb(A, B, method=method)


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", ["shah", "li"])
def test_robot_world_methods_return_y(setup, method):
    rig = make_rig(4, 8, setup)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
    # Y closes the loop: base_T_target (eye-in-hand) or flange_T_target (eye-to-hand).
    robot0 = rig.robot_poses[0] if setup == "eye_in_hand" else inverse(rig.robot_poses[0])
    assert frobenius(cal.Y, robot0 @ rig.X @ rig.camera_poses[0]) < 1e-9
    assert cal.pose_residuals is not None and len(cal.pose_residuals) == rig.n
    assert cal.pose_residuals.translation_mm_max < 1e-6
    assert cal.n_motions == rig.n * (rig.n - 1) // 2
    back = handeye.Calibration.from_json(cal.to_json())
    assert np.array_equal(back.Y, cal.Y)
    assert np.array_equal(back.pose_residuals.rotation_deg, cal.pose_residuals.rotation_deg)


def test_other_methods_have_no_y():
    rig = make_rig(4, 8, "eye_in_hand")
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup, method="tsai_lenz")
    assert cal.Y is None and cal.pose_residuals is None and cal.scale is None


@pytest.mark.parametrize("method", AXXB_METHODS)
def test_json_round_trip_of_solve_axxb(method):
    rig = make_rig(2, 6, "eye_in_hand", noisy=True)
    A = np.array([rig.robot_motion(i, i + 1) for i in range(rig.n - 1)])
    B = np.array([rig.camera_motion(i, i + 1) for i in range(rig.n - 1)])
    cal = handeye.solve_axxb(A, B, method=method)
    _assert_same_calibration(cal, handeye.Calibration.from_json(cal.to_json()))


def test_from_dict_rejects_foreign_data():
    with pytest.raises(handeye.InvalidInputError):
        handeye.Calibration.from_dict({"format": "something/else"})
    with pytest.raises(handeye.InvalidInputError):
        handeye.Calibration.from_json('{"X": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}')


def _variants(poses: np.ndarray):
    """The same poses as lists of lists, float32, and several non-contiguous layouts."""
    padded = np.zeros((poses.shape[0] * 2, 4, 8))
    padded[::2, :, ::2] = poses
    fortran_per_matrix = np.swapaxes(np.swapaxes(poses, 1, 2).copy(), 1, 2)
    yield "lists", poses.tolist(), 0.0
    yield "float32", poses.astype(np.float32), 1e-5
    yield "strided", padded[::2, :, ::2], 0.0
    yield "transposed-layout", fortran_per_matrix, 0.0
    yield "fortran", np.asfortranarray(poses), 0.0
    yield "tuple", tuple(tuple(map(tuple, m)) for m in poses), 0.0


@pytest.mark.parametrize("method", handeye.METHODS)
def test_input_forms(exact_rig, method):
    rig = exact_rig
    reference = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup, method=method).X
    robot_variants = list(_variants(rig.robot_poses))
    camera_variants = list(_variants(rig.camera_poses))
    assert not robot_variants[2][1].flags.c_contiguous and not robot_variants[3][1].flags.c_contiguous
    # Each form on both arguments, and each robot form against float64 camera poses.
    cases = [(r, c) for r, c in zip(robot_variants, camera_variants)]
    cases += [(r, ("float64", rig.camera_poses, 0.0)) for r in robot_variants]
    for (name_r, robot, tol_r), (name_c, camera, tol_c) in cases:
        cal = handeye.calibrate(robot, camera, setup=rig.setup, method=method)
        assert cal.X.dtype == np.float64 and cal.X.shape == (4, 4)
        err = frobenius(cal.X, reference)
        assert err <= max(tol_r, tol_c) + 1e-12, (name_r, name_c, err)
    # The inputs are not modified.
    np.testing.assert_array_equal(robot_variants[2][1], rig.robot_poses)


def test_reversed_order_gives_the_same_x(exact_rig):
    rig = exact_rig
    cal = handeye.calibrate(rig.robot_poses[::-1], rig.camera_poses[::-1], setup=rig.setup)
    assert frobenius(cal.X, rig.X) < 1e-9


@pytest.mark.parametrize("method", AXXB_METHODS)
def test_solve_axxb(method):
    rig = make_rig(5, 8, "eye_in_hand")
    pairs = [(i, j) for i in range(rig.n) for j in range(i + 1, rig.n)]
    A = np.array([rig.robot_motion(i, j) for i, j in pairs])
    B = np.array([rig.camera_motion(i, j) for i, j in pairs])
    np.testing.assert_allclose(A[0] @ rig.X, rig.X @ B[0], atol=1e-12)  # the rig really has A X = X B

    cal = handeye.solve_axxb(A, B, method=method)
    assert isinstance(cal, handeye.Calibration)
    assert_rigid(cal.X)
    assert frobenius(cal.X, rig.X) < 1e-9
    assert cal.setup is None and cal.n_poses is None
    assert cal.method == method
    assert cal.n_motions == len(pairs)
    assert cal.motion_pairs.dtype == np.int64 and cal.motion_pairs.shape == (len(pairs), 2)
    assert cal.residuals.rotation_deg.shape == (len(pairs),)
    assert cal.residuals.rotation_deg_max < 1e-6

    swapped = handeye.solve_axxb(B, A, method=method)
    assert frobenius(swapped.X, inverse(rig.X)) < 1e-9
    assert frobenius(swapped.X @ cal.X, np.eye(4)) < 1e-9


def test_solve_axxb_accepts_lists():
    rig = make_rig(6, 5, "eye_in_hand")
    A = [rig.robot_motion(i, i + 1).tolist() for i in range(rig.n - 1)]
    B = [rig.camera_motion(i, i + 1).tolist() for i in range(rig.n - 1)]
    assert frobenius(handeye.solve_axxb(A, B).X, rig.X) < 1e-9


def test_transform_difference():
    a = np.eye(4)
    b = np.eye(4)
    b[:3, :3] = Rotation.from_euler("z", 10, degrees=True).as_matrix()
    b[:3, 3] = [0.003, 0.0, -0.004]
    rot, trans = handeye.transform_difference(a, b)
    assert rot == pytest.approx(10.0, abs=1e-9)
    assert trans == pytest.approx(5.0, abs=1e-9)
    assert handeye.transform_difference(b, b) == pytest.approx((0.0, 0.0), abs=1e-6)
    assert handeye.transform_difference(b.tolist(), a.tolist()) == pytest.approx((rot, trans))
    with pytest.raises(handeye.InvalidInputError):
        handeye.transform_difference(np.eye(3), np.eye(4))


def _public_callables():
    import inspect

    import handeye.io
    import handeye.opencv
    import handeye.sim
    import handeye.vision

    for module in (handeye, handeye.io, handeye.sim, handeye.vision, handeye.opencv):
        for name in getattr(module, "__all__", dir(module)):
            obj = getattr(module, name, None)
            if callable(obj) and not name.startswith("_") and not isinstance(obj, type(inspect)):
                yield f"{module.__name__}.{name}", obj


def test_no_signature_shows_an_ellipsis_for_a_default():
    # PyO3 renders a default it cannot write as `...`; help() then shows `method=Ellipsis`.
    import inspect

    checked = 0
    for name, obj in _public_callables():
        try:
            sig = inspect.signature(obj)
        except (TypeError, ValueError):
            continue
        checked += 1
        bad = [p.name for p in sig.parameters.values() if p.default is Ellipsis]
        assert not bad, f"{name}: {bad} default to Ellipsis"
    assert checked > 30
    assert "method='robust'" in str(inspect.signature(handeye.calibrate))



def test_the_key_descriptions_state_the_defaults_the_core_uses():
    # Written from RobustOptions::default() and the like (crates/handeye-py/src/keys.rs).
    assert "(10)" in handeye.ROBUST_KEYS["min_angle_deg"] and "(170)" in handeye.ROBUST_KEYS["max_angle_deg"]
    assert "(2000)" in handeye.ROBUST_KEYS["max_samples"] and "('consensus')" in handeye.ROBUST_KEYS["refit"]
    assert "None = from the data" in handeye.ROBUST_KEYS["rotation_threshold_deg"]
    assert "(50)" in handeye.REFINE_KEYS["max_iterations"] and "('squared')" in handeye.REFINE_KEYS["loss"]
    assert "('fixed')" in handeye.PIXEL_KEYS["intrinsics"] and "(0.999;" in handeye.PIXEL_KEYS["reject_quantile"]
