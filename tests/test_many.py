"""handeye.calibrate_many: many calibrations at once, each the answer (or the error) of calibrate."""

from __future__ import annotations

import threading
import time
import warnings

import handeye
import numpy as np
import pytest


@pytest.fixture(scope="module")
def recordings():
    return [handeye.sim.continuous_sequence(seed, frames=25, outlier_fraction=0.2) for seed in range(8)]


def _calibrate_or_error(robot, camera, **kwargs):
    try:
        return handeye.calibrate(robot, camera, **kwargs)
    except handeye.HandEyeError as exc:
        return exc


def _same(a, b):
    """The same result: equal dicts for calibrations, the same class and message for errors."""
    if isinstance(a, handeye.HandEyeError) or isinstance(b, handeye.HandEyeError):
        return type(a) is type(b) and str(a) == str(b)
    return a.to_dict() == b.to_dict()


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"method": "daniilidis"}, {"inner_method": "zhang", "robust": {"seed": 3}, "refine": False},
     {"setup": "eye_in_hand", "refine": {"loss": "huber"}}],
)
def test_the_answers_of_a_loop_over_calibrate(kwargs, recordings):
    kwargs = {"setup": "eye_in_hand", **kwargs}  # the recordings' setup
    pairs = [(s.robot_poses, s.camera_poses) for s in recordings]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        loop = [_calibrate_or_error(r, c, **kwargs) for r, c in pairs]
        many = handeye.calibrate_many(pairs, **kwargs)
        stacked = handeye.calibrate_many(np.stack([r for r, _ in pairs]), np.stack([c for _, c in pairs]), **kwargs)
        one_thread = handeye.calibrate_many(pairs, threads=1, **kwargs)
    assert len(many) == len(stacked) == len(one_thread) == len(pairs)
    for results in (many, stacked, one_thread):
        assert all(isinstance(r, handeye.Calibration) for r in results)
        assert all(_same(a, b) for a, b in zip(loop, results))


def test_one_bad_input_never_stops_the_rest(recordings):
    good = [(s.robot_poses, s.camera_poses) for s in recordings[:3]]
    nan = good[0][0].copy()
    nan[4, 0, 3] = np.nan
    inputs = [
        good[0],
        (good[1][0][:2], good[1][1][:2]),  # two poses: too few
        "not a pair",
        (nan, good[0][1]),  # NaN in a robot pose
        (good[1][0], good[1][1][:-1]),  # one camera pose short
        (good[2][0], np.zeros((25, 3, 3))),  # not 4x4
        good[2],
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        out = handeye.calibrate_many(inputs, setup="eye_in_hand")
    kinds = [type(r).__name__ for r in out]
    assert kinds == ["Calibration", "DegenerateMotionError", "InvalidInputError", "InvalidInputError",
                     "InvalidInputError", "InvalidInputError", "Calibration"]
    assert "inputs[2]" in str(out[2]) and "pair" in str(out[2])
    assert "robot_poses[4]" in str(out[3]) and "NaN" in str(out[3])
    # Each error is what calibrate raises for that input (an instance, with its attributes).
    for k in (1, 3, 4, 5):
        robot, camera = inputs[k]
        with pytest.raises(handeye.HandEyeError) as raised:
            handeye.calibrate(robot, camera, setup="eye_in_hand")
        assert _same(raised.value, out[k])
    assert out[3].argument == "robot_poses" and out[3].index == 4
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        assert _same(out[0], handeye.calibrate(*good[0], setup="eye_in_hand")) and _same(
            out[6], handeye.calibrate(*good[2], setup="eye_in_hand"))


def test_errors_that_apply_to_every_input_are_raised(recordings):
    pairs = [(s.robot_poses, s.camera_poses) for s in recordings[:2]]
    with pytest.raises(handeye.InvalidInputError, match="method"):
        handeye.calibrate_many(pairs, setup="eye_in_hand", method="nonsense")
    with pytest.raises(handeye.InvalidInputError, match="seed"):
        handeye.calibrate_many(pairs, setup="eye_in_hand", robust={"seed": -1})
    with pytest.raises(handeye.InvalidInputError, match="setup"):
        handeye.calibrate_many(pairs, setup="eye_on_hand")
    with pytest.raises(handeye.InvalidInputError, match="threads"):
        handeye.calibrate_many(pairs, setup="eye_in_hand", threads=0)
    robot = np.stack([r for r, _ in pairs])
    camera = np.stack([c for _, c in pairs])
    with pytest.raises(handeye.InvalidInputError, match="camera_poses"):
        handeye.calibrate_many(robot, camera[:1], setup="eye_in_hand")
    with pytest.raises(handeye.InvalidInputError, match="sequence"):
        handeye.calibrate_many(3.0, setup="eye_in_hand")
    assert handeye.calibrate_many([], setup="eye_in_hand") == []


def test_warnings_name_their_input():
    # Rotations about nearly one axis: usable, but calibrate warns (narrow axes).
    s = handeye.sim.continuous_sequence(4, frames=40, step_rotation_deg=0.5)
    with warnings.catch_warnings(record=True) as single:
        warnings.simplefilter("always")
        handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup)
    with warnings.catch_warnings(record=True) as many:
        warnings.simplefilter("always")
        handeye.calibrate_many([(s.robot_poses, s.camera_poses)] * 2, setup="eye_in_hand")
    assert single, "the fixture must give a warning"
    texts = [str(w.message) for w in many if issubclass(w.category, handeye.WeakDataWarning)]
    assert len(texts) == 2 * len(single)
    assert texts[0].startswith("calibrate_many input 0: ") and texts[-1].startswith("calibrate_many input 1: ")
    assert texts[0].endswith(str(single[0].message))


def test_other_threads_run_while_it_works():
    s = handeye.sim.continuous_sequence(6, frames=300)
    pairs = [(s.robot_poses, s.camera_poses)] * 4
    start = time.perf_counter()
    handeye.calibrate_many(pairs, setup="eye_in_hand")
    solo = time.perf_counter() - start
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.0005)

    worker = threading.Thread(target=ticker)
    worker.start()
    time.sleep(0.005)
    t0 = time.perf_counter()
    handeye.calibrate_many(pairs, setup="eye_in_hand")
    t1 = time.perf_counter()
    stop.set()
    worker.join()
    during = [t for t in ticks if t0 < t < t1]
    assert solo > 0.005, f"the work is too short ({solo * 1e3:.2f} ms) to tell"
    assert len(during) >= 3, f"only {len(during)} ticks during {(t1 - t0) * 1e3:.1f} ms"
