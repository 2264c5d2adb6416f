"""handeye.Calibrator (python/handeye/stream.py, crates/handeye/src/stream.rs): result() is
calibrate on the same poses, the incremental estimate stays with it, bad poses are refused one at a
time without changing anything, the drift check holds its false-alarm rate and catches a knock, and
restart re-calibrates from the previous answer."""

from __future__ import annotations

import math
import warnings

import handeye
import numpy as np
import pytest


def same(u, v) -> bool:
    """Two Updates are equal field by field (arrays by value)."""
    return all(np.array_equal(a, b) if isinstance(a, np.ndarray) or isinstance(b, np.ndarray) else a == b
               for a, b in zip(vars(u).values(), vars(v).values()))


def fill(stream, robot, camera):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        return [stream.add(r, c, stamp=0.1 * i) for i, (r, c) in enumerate(zip(robot, camera))]


@pytest.mark.parametrize("options", [{}, {"inner_method": "zhang", "refine": {"loss": "huber"}}])
def test_result_is_calibrate_on_the_same_poses(setup, options):
    cell = handeye.sim.Cell(11, setup)
    robot, camera = cell.record(119)  # the full pipeline last ran at 60 poses, next at 120
    stream = handeye.Calibrator(setup=setup, **options)
    updates = fill(stream, robot, camera)
    assert not updates[-1].full_run
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        direct = handeye.calibrate(robot, camera, setup=setup, **options)
        at_60 = handeye.calibrate(robot[:60], camera[:60], setup=setup, **options)
        result = stream.result()
    assert np.array_equal(result.X, direct.X)
    assert np.array_equal(result.covariance, direct.covariance)
    # The streamed estimate, 59 poses after the last full run, stays within the tolerance
    # of calibrate, and far closer to it than that run's X.
    rot, trans = handeye.transform_difference(updates[-1].X, direct.X)
    assert rot < 0.02 and trans < 0.2, (rot, trans)
    assert rot < 0.5 * handeye.transform_difference(at_60.X, direct.X)[0]
    assert [u.stamp for u in updates[:3]] == [0.0, 0.1, 0.2]


def test_updates_say_what_is_missing_until_x_is_determined():
    cell = handeye.sim.Cell(12, "eye_in_hand")
    robot, camera = cell.record(30)
    stream = handeye.Calibrator(setup="eye_in_hand", ready_sigma_deg_mm=(0.05, 0.5))
    updates = fill(stream, robot, camera)
    first = updates[0]
    assert (first.n_poses, first.ready, first.X, first.sigma_rotation_deg) == (1, False, None, None)
    assert "need at least 3 pose pairs" in first.message
    ready = [u for u in updates if u.ready]
    assert ready, updates[-1].message
    k = updates.index(ready[0])
    before = updates[k - 1]
    assert not before.ready and "is not yet determined to 0.050 deg / 0.50 mm" in before.message
    assert "record poses that rotate about axes perpendicular to it" in before.message
    u = ready[0]
    assert u.X.shape == (4, 4) and u.sigma_rotation_deg.shape == (3,) and u.sigma_translation_mm.shape == (3,)
    assert max(u.sigma_rotation_deg) <= 0.05 and max(u.sigma_translation_mm) <= 0.5
    assert "X is determined to" in u.message
    for v in updates:
        for a in (v.sigma_rotation_deg, v.sigma_translation_mm, v.statistic, v.threshold):
            assert a is None or np.all(np.isfinite(a))


def test_bad_poses_are_refused_one_at_a_time_and_change_nothing(setup):
    cell = handeye.sim.Cell(13, setup)
    robot, camera = cell.record(26)
    stream = handeye.Calibrator(setup=setup)
    fill(stream, robot[:25], camera[:25])
    before = stream.status()
    nan = robot[25].copy()
    nan[1, 1] = np.nan
    scaled = robot[25].copy()
    scaled[:3, :3] *= 1.3
    millimetres = camera[25].copy()
    millimetres[:3, 3] *= 1000
    cases = [
        ((nan, camera[25]), "base_T_flange[25]: contains NaN"),
        ((scaled, camera[25]), "base_T_flange[26]: rotation block is not orthonormal"),
        ((robot[25], millimetres), "camera_T_target[27]: translation is"),
        ((robot[25][:3], camera[25]), "base_T_flange: expected an array of shape (4, 4)"),
    ]
    for args, start in cases:
        with pytest.raises(handeye.InvalidInputError) as info:
            stream.add(*args)
        assert str(info.value).startswith(start), str(info.value)
    assert "millimetres" in str(pytest.raises(handeye.InvalidInputError, stream.add, robot[25], millimetres).value)
    assert same(stream.status(), before)
    assert stream.n_poses == 25 and len(stream.history) == 25
    u = stream.add(robot[25], camera[25])
    assert u.index == 25 and not u.outlier


def test_poses_that_contradict_the_setup_are_refused_from_when_that_shows():
    cell = handeye.sim.Cell(18, "eye_in_hand")
    robot, camera = cell.record(8)
    stream = handeye.Calibrator(setup="eye_in_hand")
    inverted = np.linalg.inv(camera)  # target_T_camera given as camera_T_target
    accepted = []
    for k, (r, c) in enumerate(zip(robot, inverted)):
        try:
            stream.add(r, c)
            accepted.append(k)
            last = stream.status()
        except handeye.InvalidInputError as e:
            assert same(stream.status(), last)
            assert str(e).startswith(f"camera_T_target[{k}]: with this pose, the poses so far say"), str(e)
            assert "invert the camera poses" in str(e)
    assert accepted == list(range(len(accepted))) and len(accepted) < 8
    assert stream.n_poses == len(accepted) and stream.refused == 8 - len(accepted)


def test_nothing_but_bad_poses_says_so_and_never_reports_nan():
    stream = handeye.Calibrator(setup="eye_in_hand")
    bad = np.full((4, 4), np.nan)
    for _ in range(4):
        with pytest.raises(handeye.InvalidInputError):
            stream.add(bad, bad)
    with pytest.raises(handeye.DegenerateMotionError, match=r"every pose offered so far was refused \(4 of 4\)"):
        stream.result()
    with pytest.raises(handeye.DegenerateMotionError, match="before a drift check"):
        stream.check(np.eye(4), np.eye(4))
    s = stream.status()
    assert (s.ready, s.X, s.sigma_rotation_deg, s.statistic, s.threshold) == (False, None, None, None, None)
    assert stream.refused == 4 and stream.n_poses == 0


def test_a_bad_robot_pose_is_flagged_and_left_out():
    cell = handeye.sim.Cell(14, "eye_to_hand")
    robot, camera = cell.record(41)
    stream = handeye.Calibrator(setup="eye_to_hand")
    fill(stream, robot[:40], camera[:40])
    x = stream.status().X
    bad = robot[40].copy()
    bad[:3, 3] += [0.01, 0.0, 0.0]  # 10 mm off
    u = stream.add(bad, camera[40])
    assert u.outlier and u.statistic > u.threshold and "disagrees with X" in u.message
    assert np.array_equal(u.X, x)  # left out of the estimate
    assert stream.flagged[-1]


def drift_rates(setup, rigs, checks, seed):
    """False alarms of single-pose checks on unchanged rigs, and whether a 0.5 deg / 2 mm knock is
    flagged by one of the single-pose checks of the first 10 poses after it."""
    alarms, caught = [], []
    for k in range(rigs):
        cell = handeye.sim.Cell(seed + k, setup)
        stream = handeye.Calibrator(setup=setup)
        fill(stream, *cell.record(30))
        robot, camera = cell.record(checks)
        alarms += [stream.check(r, c).moved for r, c in zip(robot, camera)]
        cell.knock(0.5, 2.0)
        robot, camera = cell.record(10)
        caught.append(any(stream.check(r, c).moved for r, c in zip(robot, camera)))
    return np.array(alarms), np.array(caught)


def test_the_drift_check_holds_its_false_alarm_rate_and_catches_a_knock():
    alarms, caught = [], []
    for setup, seed in (("eye_in_hand", 500), ("eye_to_hand", 700)):
        a, c = drift_rates(setup, 20, 25, seed)
        alarms.append(a)
        caught.append(c)
    alarms, caught = np.concatenate(alarms), np.concatenate(caught)
    n = len(alarms)
    # 1% at most, with three binomial standard errors of this sample as the margin.
    assert alarms.mean() <= 0.01 + 3 * math.sqrt(0.01 * 0.99 / n), (alarms.mean(), n)
    assert caught.mean() == 1.0


def test_a_run_of_poses_estimates_the_knock_and_restart_recovers_from_two_poses():
    cell = handeye.sim.Cell(15, "eye_in_hand")
    stream = handeye.Calibrator(setup="eye_in_hand")
    fill(stream, *cell.record(40))
    old_x = cell.X.copy()
    cell.knock(0.5, 2.0)
    robot, camera = cell.record(4)
    check = stream.check(robot, camera)
    assert check.moved and check.n_poses == 4
    assert abs(check.rotation_deg - 0.5) < 0.1 and abs(check.translation_mm - 2.0) < 1.0, check
    rot, trans = handeye.transform_difference(check.X_moved, cell.X)
    assert rot < 0.1 and trans < 1.0
    stream.restart()
    assert stream.n_poses == 0
    updates = fill(stream, robot[:2], camera[:2])
    assert updates[-1].ready, updates[-1].message
    rot, trans = handeye.transform_difference(updates[-1].X, cell.X)
    old_rot, _ = handeye.transform_difference(updates[-1].X, old_x)
    assert rot < 0.1 and trans < 1.0 and old_rot > 0.3
    # Without the target's pose, three new poses are the least.
    stream.restart(check.X_moved, keep_target=False)
    assert fill(stream, robot[:2], camera[:2])[-1].X is None
    with pytest.raises(handeye.InvalidInputError, match="x0: is not given"):
        handeye.Calibrator(setup="eye_in_hand").restart()


def test_options_and_check_inputs_are_checked():
    with pytest.raises(handeye.InvalidInputError, match="unknown option 'x0'"):
        handeye.Calibrator(setup="eye_in_hand", x0=np.eye(4))
    with pytest.raises(handeye.InvalidInputError, match="ready_sigma_deg_mm"):
        handeye.Calibrator(setup="eye_in_hand", ready_sigma_deg_mm=(0.1, -1))
    with pytest.raises(handeye.InvalidInputError, match="false_alarm"):
        handeye.Calibrator(setup="eye_in_hand", false_alarm=0.7)
    with pytest.raises(handeye.InvalidInputError, match="setup"):
        handeye.Calibrator(setup="eye_on_hand")
    cell = handeye.sim.Cell(16, "eye_in_hand")
    robot, camera = cell.record(25)
    stream = handeye.Calibrator(setup="eye_in_hand")
    fill(stream, robot[:22], camera[:22])
    with pytest.raises(handeye.InvalidInputError, match=r"camera_T_target: expected as many poses"):
        stream.check(robot[22:], camera[22:24])
    bad = camera[22:].copy()
    bad[1, 0, 0] = np.inf
    with pytest.raises(handeye.InvalidInputError, match=r"camera_T_target\[1\]: contains NaN"):
        stream.check(robot[22:], bad)
    with pytest.raises(handeye.InvalidInputError, match=r"stamp\[22\]"):
        stream.add(robot[22], camera[22], stamp=float("nan"))


def test_the_live_estimate_plans_the_next_pose():
    cell = handeye.sim.Cell(17, "eye_in_hand")
    stream = handeye.Calibrator(setup="eye_in_hand")
    fill(stream, *cell.record(8))
    candidates = handeye.candidate_poses(stream.robot_poses[-1], count=100)
    s = stream.suggest_poses(candidates, k=2)
    assert s.indices.shape == (2,) and np.all(s.predicted_sigma_rotation_deg[1] <= s.sigma_rotation_deg + 1e-12)
