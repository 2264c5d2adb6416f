"""Fuzzing the Python API and the Rust core through the bindings (issue 19): arrays of random
shapes, dtypes, layouts and values, and random options, into every entry point that takes user
data; malformed calibration documents into Calibration.from_json / from_dict. Allowed outcomes: a
HandEyeError, or a finite, rigid answer. A Rust panic (pyo3's PanicException, a BaseException),
a TypeError from numpy or any other exception fails.

Budget and longer runs: tests/fuzzing.py.
"""

from __future__ import annotations

import json
from typing import Any

import handeye
import handeye.opencv as hcv
import numpy as np
import pytest
from fuzzing import SCALARS, budget, mutated, nested, outcome, values
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from rigs import make_rig
from scipy.spatial.transform import Rotation

pytestmark = pytest.mark.fuzz

RIG = make_rig(9, 6, "eye_in_hand")
#: dtypes a caller may hand over, most of them wrong.
DTYPES = [np.float64, np.float32, np.float16, np.int8, np.int64, np.uint8, np.bool_, np.complex128, np.object_,
          np.dtype("U3"), np.dtype("S2"), np.dtype("M8[s]"), np.dtype("m8[ms]"),
          np.dtype([("a", "f8"), ("b", "i4")]), np.dtype(">f8"), np.longdouble]


def assert_rigid(m: Any) -> None:
    m = np.asarray(m, dtype=np.float64)
    assert m.shape == (4, 4) and np.all(np.isfinite(m)), m
    np.testing.assert_allclose(m[:3, :3].T @ m[:3, :3], np.eye(3), atol=1e-6)
    np.testing.assert_array_equal(m[3], [0, 0, 0, 1])


def assert_sane(cal: Any) -> None:
    """A result: X (and Y) finite and rigid, its residuals finite, and its document readable back."""
    assert_rigid(cal.X)
    if cal.Y is not None:
        assert_rigid(cal.Y)
    assert np.all(np.isfinite(cal.residuals.rotation_deg)) and np.all(np.isfinite(cal.residuals.translation_mm))
    again = handeye.Calibration.from_json(cal.to_json())
    np.testing.assert_array_equal(again.X, cal.X)


@st.composite
def layouts(draw, arr: np.ndarray) -> Any:
    """The same values handed over differently: C or Fortran order, a strided or reversed view,
    read-only, as nested lists or tuples."""
    kind = draw(st.sampled_from(["c", "fortran", "strided", "reversed", "readonly", "list", "tuple"]))
    if kind == "fortran":
        return np.asfortranarray(arr)
    if kind == "strided" and arr.ndim:
        wide = np.repeat(arr, 2, axis=-1)
        return wide[..., ::2]
    if kind == "reversed" and arr.ndim:
        return arr[::-1][::-1]
    if kind == "readonly":
        out = arr.copy()
        out.flags.writeable = False
        return out
    if kind == "list":
        return arr.tolist()
    if kind == "tuple":
        return tuple(arr.tolist()) if arr.ndim else arr.tolist()
    return arr


@st.composite
def rigid(draw, n: int) -> np.ndarray:
    """n valid rigid transforms (seeded), with at most two entries replaced by special values."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix() if n else poses[:, :3, :3]
    poses[:, :3, 3] = rng.normal(size=(n, 3)) * draw(st.sampled_from([1e-9, 1e-3, 1.0, 1e3, 1e200]))
    for _ in range(draw(st.integers(0, 2)) if n else 0):
        k, r, c = rng.integers(0, n), rng.integers(0, 4), rng.integers(0, 4)
        poses[k, r, c] = draw(st.sampled_from([np.nan, np.inf, -np.inf, 1e308, -0.0, 5e-324, poses[k, r, c] * 1.01]))
    return poses


def arrays() -> st.SearchStrategy:
    """Arrays of random shape, dtype and values, or valid pose stacks, in random layouts; or
    things that are no array at all."""
    shapes = st.one_of(st.tuples(st.integers(0, 7), st.just(4), st.just(4)),
                       hnp.array_shapes(min_dims=0, max_dims=5, min_side=0, max_side=5))
    raw = st.sampled_from(DTYPES).flatmap(lambda dt: hnp.arrays(np.dtype(dt), shapes))
    valid = st.integers(0, 7).flatmap(rigid)
    cast = st.tuples(valid, st.sampled_from([np.float32, np.int64, np.complex128, np.object_, np.float16])).map(
        lambda a: a[0].astype(a[1]))
    others = st.one_of(SCALARS, values(), st.just(np.matrix(np.eye(4))), st.just(np.ma.masked_array(np.eye(4))))
    return st.one_of(valid.flatmap(layouts), valid, raw.flatmap(layouts), cast, others)


def pairs_of_arrays() -> st.SearchStrategy:
    """Two pose stacks: both valid (same length, maybe corrupted) or anything."""
    same = st.integers(0, 7).flatmap(lambda n: st.tuples(rigid(n), rigid(n)))
    return st.one_of(same, same, st.tuples(arrays(), arrays()))


@budget(150)
@given(data=pairs_of_arrays(), setup=st.sampled_from(handeye.SETUPS), method=st.sampled_from(handeye.METHODS))
def test_calibrate_takes_any_array(data, setup, method):
    robot, camera = data
    cal = outcome("calibrate (arrays)", lambda: handeye.calibrate(robot, camera, setup=setup, method=method))
    if cal is not None:
        assert_sane(cal)


@budget(120)
@given(data=pairs_of_arrays(), method=st.sampled_from(handeye.METHODS))
def test_solve_axxb_takes_any_array(data, method):
    a, b = data
    cal = outcome("solve_axxb (arrays)", lambda: handeye.solve_axxb(a, b, method=method))
    if cal is not None:
        assert_sane(cal)


def option_values() -> st.SearchStrategy:
    return st.one_of(SCALARS, st.lists(SCALARS, max_size=3), st.dictionaries(st.text(max_size=4), SCALARS, max_size=2))


#: Random values for every option. Options the bindings type as str, float or bool get values of
#: that type (any text, any float): other types raise PyO3's TypeError before handeye sees them.
TEXT = st.text(max_size=12)
NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-(2**70), 2**70).map(float))
OPTIONS = {
    "setup": st.one_of(st.sampled_from(handeye.SETUPS), TEXT),
    "method": st.one_of(st.sampled_from(handeye.METHODS), TEXT),
    "inner_method": st.one_of(st.sampled_from(handeye.INNER_METHODS), TEXT),
    "pairs": st.one_of(st.sampled_from(handeye.PAIRS), TEXT),
    "robust": st.one_of(st.none(), st.dictionaries(st.sampled_from(sorted(handeye.ROBUST_KEYS) + ["x"]),
                                                   option_values(), max_size=3), SCALARS),
    "refine": st.one_of(st.none(), st.booleans(), st.dictionaries(st.sampled_from(sorted(handeye.REFINE_KEYS) + ["x"]),
                                                                  option_values(), max_size=3), SCALARS),
    "x0": st.one_of(st.none(), arrays()),
    "max_iterations": option_values(),
    "tolerance": NUMBER,
    "rotation_tolerance": NUMBER,
    "keep_trace": st.booleans(),
    "check": st.booleans(),
}


@budget(150)
@given(options=st.fixed_dictionaries({"setup": OPTIONS["setup"]}, optional={k: v for k, v in OPTIONS.items()
                                                                           if k != "setup"}),
       noisy=st.booleans())
def test_calibrate_takes_any_options(options, noisy):
    rig = make_rig(9, 6, "eye_in_hand", noisy=noisy)
    cal = outcome("calibrate (options)", lambda: handeye.calibrate(rig.robot_poses, rig.camera_poses, **options))
    if cal is not None:
        assert_sane(cal)


@budget(60)
@given(options=st.fixed_dictionaries({}, optional={k: v for k, v in OPTIONS.items() if k not in ("setup", "pairs",
                                                                                                "check")}))
def test_solve_axxb_takes_any_options(options):
    a = np.array([RIG.robot_motion(0, k) for k in range(1, 6)])
    b = np.array([RIG.camera_motion(0, k) for k in range(1, 6)])
    cal = outcome("solve_axxb (options)", lambda: handeye.solve_axxb(a, b, **options))
    if cal is not None:
        assert_sane(cal)


def opencv_lists() -> st.SearchStrategy:
    """OpenCV's per-pose lists (rotations as 3x3 or rotation vectors, translations as 3-vectors),
    valid or corrupted, or anything."""
    def rotation(r: np.ndarray, rvec: bool) -> np.ndarray:
        valid = np.all(np.isfinite(r)) and np.allclose(r.T @ r, np.eye(3), atol=1e-9)
        return Rotation.from_matrix(r).as_rotvec() if rvec and valid else r  # a corrupted matrix stays one

    def split(poses: np.ndarray, rvec: bool):
        return [rotation(p[:3, :3], rvec) for p in poses], [p[:3, 3] for p in poses]
    valid = st.integers(0, 6).flatmap(lambda n: st.tuples(rigid(n), rigid(n), st.booleans())).map(
        lambda x: (*split(x[0], x[2]), *split(x[1], x[2])))
    anything = st.tuples(arrays(), arrays(), arrays(), arrays())
    return st.one_of(valid, valid, anything)


@budget(120)
@given(args=opencv_lists(), method=st.one_of(st.sampled_from([0, 1, 2, 3, 4, "daniilidis", "zhang", "shah"]),
                                             SCALARS))
def test_opencv_calibrate_hand_eye_takes_anything(args, method):
    out = outcome("opencv.calibrate_hand_eye", lambda: hcv.calibrate_hand_eye(*args, method=method))
    if out is not None:
        r, t = out
        assert r.shape == (3, 3) and t.shape == (3, 1) and np.all(np.isfinite(r)) and np.all(np.isfinite(t))
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-6)


@budget(80)
@given(args=opencv_lists(), method=st.one_of(st.sampled_from([0, 1, "shah", "li"]), SCALARS))
def test_opencv_calibrate_robot_world_hand_eye_takes_anything(args, method):
    out = outcome("opencv.calibrate_robot_world_hand_eye",
                  lambda: hcv.calibrate_robot_world_hand_eye(*args, method=method))
    if out is not None:
        assert len(out) == 4
        for r, t in (out[:2], out[2:]):
            assert r.shape == (3, 3) and t.shape == (3, 1) and np.all(np.isfinite(r)) and np.all(np.isfinite(t))


@budget(80)
@given(a=arrays(), b=arrays())
def test_transform_difference_takes_anything(a, b):
    out = outcome("transform_difference", lambda: handeye.transform_difference(a, b))
    if out is not None:
        assert all(np.isfinite(v) and v >= 0 for v in out)


# -- calibration documents ----------------------------------------------------------------------------

def _documents():
    robust = handeye.calibrate(RIG.robot_poses, RIG.camera_poses, setup="eye_in_hand")
    shah = handeye.calibrate(RIG.robot_poses, RIG.camera_poses, setup="eye_in_hand", method="shah")
    return [robust.to_dict(), shah.to_dict()]


DOCUMENTS = _documents()


def test_calibration_documents_read_back():
    for d in DOCUMENTS:
        assert_sane(handeye.Calibration.from_dict(d))
        assert_sane(handeye.Calibration.from_json(json.dumps(d)))


@budget(150)
@given(which=st.sampled_from([0, 1]), data=st.data())
def test_from_json_takes_any_text(which, data):
    base = json.dumps(DOCUMENTS[which]).encode()
    raw = data.draw(st.one_of(mutated(base), nested(), st.binary(max_size=200)))
    text = raw.decode("utf-8", "replace")
    cal = outcome("Calibration.from_json", lambda: handeye.Calibration.from_json(text))
    if cal is not None:
        assert_sane(cal)


@st.composite
def edited_documents(draw) -> dict:
    """A valid document with keys removed, replaced by anything (also inside its nested parts),
    or added."""
    doc = json.loads(json.dumps(DOCUMENTS[draw(st.sampled_from([0, 1]))]))
    for _ in range(draw(st.integers(1, 3))):
        target = doc
        nested_keys = [k for k, v in doc.items() if isinstance(v, dict)]
        if nested_keys and draw(st.booleans()):
            target = doc[draw(st.sampled_from(sorted(nested_keys)))]
        if not target:
            continue
        key = draw(st.sampled_from(sorted(target)))
        action = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if action == "delete":
            del target[key]
        elif action == "replace":
            target[key] = draw(st.one_of(SCALARS, values(), st.just(np.full((4, 4), np.nan).tolist())))
        else:
            target[draw(st.text(max_size=5))] = draw(values())
    return doc


@budget(150)
@given(doc=st.one_of(edited_documents(), values()))
def test_from_dict_takes_any_document(doc):
    cal = outcome("Calibration.from_dict", lambda: handeye.Calibration.from_dict(doc))
    if cal is not None:
        assert_sane(cal)


def test_from_json_refuses_text_that_is_not_json():
    for text in ("", "{", "[" * 100000, "nan", '{"format": 1}'):
        with pytest.raises(handeye.InvalidInputError):
            handeye.Calibration.from_json(text)


def test_a_document_without_the_full_covariance_reads_back():
    """Files written before the refinement recorded every parameter's covariance have it null; such a
    calibration wrote it back as an empty list, which it then refused (found by the test above)."""
    doc = json.loads(json.dumps(DOCUMENTS[0]))
    assert doc["refinement"] is not None
    doc["refinement"]["covariance"] = None
    cal = handeye.Calibration.from_dict(doc)
    again = cal.to_dict()
    assert again["refinement"]["covariance"] is None
    assert_sane(handeye.Calibration.from_dict(again))
