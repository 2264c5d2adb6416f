"""handeye.suggest_poses (python/handeye/plan.py, crates/handeye/src/plan/): its shapes and
errors, that its predicted sigma is what calibrating with the pose gives, that the visibility
filter keeps exactly the views that hold the board, the candidate generators, that guided
poses beat random ones on a small seeded set, and that before the poses determine X the
suggestion spreads the rotation axes (from the first pose on)."""

from __future__ import annotations

import math
import warnings

import handeye
import numpy as np
import pytest
from handeye.plan import board_outline, target_pivot, visible_views

BOARD = "charuco:5x7:0.04:0.02:DICT_6X6_250"
K = np.array([[800.0, 0, 640], [0, 800.0, 480], [0, 0, 1]])
SIZE = (1280, 960)


def recorded(seed, setup, n):
    cell = handeye.sim.Cell(seed, setup)
    robot, camera = cell.record(n)
    return cell, robot, camera


def test_shapes_and_order(setup):
    cell, robot, camera = recorded(21, setup, 8)
    candidates = handeye.candidate_poses(robot[-1], count=80, seed=2)
    s = handeye.suggest_poses(robot, camera, candidates, setup=setup, k=4)
    assert s.indices.shape == (4,) and len(set(s.indices.tolist())) == 4
    assert np.array_equal(s.poses, candidates[s.indices])
    assert s.predicted_sigma_rotation_deg.shape == (4, 3) == s.predicted_sigma_translation_mm.shape
    assert s.camera_poses.shape == (4, 4, 4) and s.gains.shape == (4,)
    assert np.all(np.diff(s.gains) <= 1e-9) and np.all(s.gains > 0)
    # Each pose adds information: no sigma grows.
    sigmas = np.vstack([s.sigma_rotation_deg, s.predicted_sigma_rotation_deg])
    assert np.all(np.diff(sigmas, axis=0) <= 1e-12)
    assert s.criterion.startswith("D-optimal")


def test_the_predicted_sigma_is_what_calibrating_with_the_pose_gives(setup):
    # With the noise stated, the weights are fixed: measuring the suggested pose exactly where X and Y
    # predict it gives the covariance the planner predicted (to first order).
    cell, robot, camera = recorded(22, setup, 10)
    refine = {"camera_noise_deg_mm": (0.05, 0.5), "robot_noise_deg_mm": (0.0, 0.0)}
    candidates = handeye.candidate_poses(robot[-1], count=60, seed=3)
    s = handeye.suggest_poses(robot, camera, candidates, setup=setup, k=2, refine=refine)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        now = handeye.calibrate(robot, camera, setup=setup, refine=refine)
        assert np.allclose(s.sigma_rotation_deg, now.sigma_rotation_deg)
        r2 = np.concatenate([robot, s.poses])
        c2 = np.concatenate([camera, s.camera_poses])
        after = handeye.calibrate(r2, c2, setup=setup, refine=refine)
    assert np.allclose(after.sigma_rotation_deg, s.predicted_sigma_rotation_deg[-1], rtol=0.02)
    assert np.allclose(after.sigma_translation_mm, s.predicted_sigma_translation_mm[-1], rtol=0.02)


def test_the_visibility_filter_keeps_the_views_that_hold_the_board():
    cell, robot, camera = recorded(23, "eye_in_hand", 8)
    # Views around the board, and the same flange poses turned half a turn away from it.
    views = [cell.view() for _ in range(30)]
    good = np.array([cell.base_T_flange(v) for v in views])
    away = good.copy()
    turn = np.diag([1.0, -1.0, -1.0, 1.0])
    away = away @ turn
    candidates = np.concatenate([good, away])
    s = handeye.suggest_poses(robot, camera, candidates, setup="eye_in_hand", k=3, intrinsics=K, image_size=SIZE,
                              board=BOARD)
    assert s.visible is not None and not np.any(s.visible[30:])
    assert np.all(s.visible[s.indices])
    # Against a direct projection of the board's corners through the true views.
    corners = board_outline(BOARD)
    for j in range(30):
        c = cell.camera_T_target(good[j])
        p = (c[:3, :3] @ corners.T).T + c[:3, 3]
        px = (p @ K.T)[:, :2] / p[:, 2:3]
        inside = np.all((px >= 0) & (px <= SIZE))
        angle = math.degrees(math.acos(abs(c[:3, 2] @ (p.mean(axis=0) / np.linalg.norm(p.mean(axis=0))))))
        expected = inside and angle <= 60
        # The filter uses the estimated X and Y: borderline views may differ.
        margin = np.min(np.concatenate([px.ravel(), (np.array(SIZE) - px).ravel()]))
        if abs(margin) > 15 and abs(angle - 60) > 2:
            assert bool(s.visible[j]) == expected, (j, margin, angle)
    # A view whose board lies partly outside the image is refused.
    wide = np.eye(4)
    wide[:3, 3] = [0.3, 0.0, 0.5]
    assert not visible_views(wide[None], K, SIZE, BOARD)[0]
    centred = np.eye(4)
    centred[:3, 3] = [-0.1, -0.14, 0.6]
    assert visible_views(centred[None], K, SIZE, BOARD)[0]


def test_errors_name_what_is_wrong():
    cell, robot, camera = recorded(24, "eye_in_hand", 6)
    candidates = handeye.candidate_poses(robot[-1], count=5)
    with pytest.raises(handeye.InvalidInputError, match="k: expected a positive integer"):
        handeye.suggest_poses(robot, camera, candidates, setup="eye_in_hand", k=0)
    with pytest.raises(handeye.InvalidInputError, match="5 of the 5 candidates are usable, fewer than k = 6"):
        handeye.suggest_poses(robot, camera, candidates, setup="eye_in_hand", k=6)
    with pytest.raises(handeye.InvalidInputError, match="candidates"):
        handeye.suggest_poses(robot, camera, candidates[:, :3], setup="eye_in_hand")
    with pytest.raises(handeye.InvalidInputError, match="needs intrinsics=, image_size="):
        handeye.suggest_poses(robot, camera, candidates, setup="eye_in_hand", intrinsics=K)
    with pytest.raises(handeye.InvalidInputError, match="image size"):
        handeye.suggest_poses(robot, camera, candidates, setup="eye_in_hand", intrinsics=K, board=BOARD)
    with pytest.raises(handeye.InvalidInputError, match="robot_poses: is empty.*record one pose first"):
        handeye.suggest_poses(robot[:0], camera[:0], candidates, setup="eye_in_hand")
    bad = candidates.copy()
    bad[2, 0, 0] = np.nan
    with pytest.raises(handeye.InvalidInputError, match=r"candidates\[2\]: contains NaN"):
        handeye.suggest_poses(robot, camera, bad, setup="eye_in_hand")


def test_the_candidate_generators():
    start = handeye.sim.Cell(25).start()
    a = handeye.candidate_poses(start, rotation_deg=25, translation_mm=100, count=300, seed=4)
    assert np.array_equal(a, handeye.candidate_poses(start, rotation_deg=25, translation_mm=100, count=300, seed=4))
    angles = [handeye.transform_difference(start, p)[0] for p in a]
    assert max(angles) <= 25 + 1e-9 and np.median(angles) == pytest.approx(12.5, abs=2.5)  # uniform in angle
    assert np.max(np.abs(a[:, :3, 3] - start[:3, 3])) <= 0.1 + 1e-12
    pivot = [0.0, 0.0, 0.5]
    b = handeye.candidate_poses(start, count=20, translation_mm=0, pivot=pivot)
    p = start @ np.array([*pivot, 1.0])
    assert np.allclose(b @ np.array([*pivot, 1.0]), p)
    e = handeye.easy_handeye_poses(start)
    assert e.shape == (17, 4, 4)
    angles = sorted(round(handeye.transform_difference(start, q)[0], 6) for q in e)
    assert angles == [0.0] * 5 + [12.5] * 6 + [25.0] * 6
    shifts = sorted(round(float(np.linalg.norm(q[:3, 3] - start[:3, 3])) * 1000, 3) for q in e[12:])
    assert shifts == [33.333, 50.0, 50.0, 100.0, 100.0]
    x = np.eye(4)
    x[:3, 3] = [0, 0, 0.1]
    c = np.eye(4)
    c[:3, 3] = [0, 0, 0.4]
    assert np.allclose(target_pivot("eye_in_hand", x, c), [0, 0, 0.5])


def test_guided_poses_beat_random_ones():
    guided, random = [], []
    for t in range(8):
        cell = handeye.sim.Cell(300 + t, "eye_in_hand")
        pool = handeye.candidate_poses(cell.start(), count=150, seed=t)
        order = np.random.default_rng(t).permutation(len(pool))
        first = [cell.measure(pool[i]) for i in order[:4]]
        extra = [cell.measure(pool[i]) for i in order[4:7]]
        chosen = list(first)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", handeye.WeakDataWarning)
            while len(chosen) < 7:
                r = np.array([m[0] for m in chosen])
                c = np.array([m[1] for m in chosen])
                i = handeye.suggest_poses(r, c, pool, setup="eye_in_hand").indices[0]
                chosen.append(cell.measure(pool[i]))
            for picks, out in ((chosen, guided), (first + extra, random)):
                r = np.array([m[0] for m in picks])
                c = np.array([m[1] for m in picks])
                out.append(handeye.transform_difference(handeye.calibrate(r, c, setup="eye_in_hand").X, cell.X))
    guided, random = np.array(guided), np.array(random)
    assert np.median(guided[:, 0]) < np.median(random[:, 0])
    assert np.median(guided[:, 1]) < np.median(random[:, 1])


def half_angle_scatter(robot, setup):
    """The axis scatter sum v v^T over every pair of robot poses, v = sin(angle/2) * axis of the
    motion A = inv(M_i) M_j (M = base_T_flange eye-in-hand, its inverse eye-to-hand), computed here
    from rotation matrices, apart from the core's quaternions."""
    g = robot if setup == "eye_in_hand" else np.linalg.inv(robot)
    s = np.zeros((3, 3))
    for i in range(len(g)):
        for j in range(i + 1, len(g)):
            r = (np.linalg.inv(g[i]) @ g[j])[:3, :3]
            axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
            angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))
            v = axis / np.linalg.norm(axis) * math.sin(angle / 2) if np.linalg.norm(axis) > 1e-12 else np.zeros(3)
            s += np.outer(v, v)
    return s


def test_before_x_is_determined_the_rotation_axes_are_spread(setup):
    cell = handeye.sim.Cell(41, setup)
    start = cell.start()
    pool = handeye.candidate_poses(start, rotation_deg=45, count=120, seed=3)
    robot, camera = (np.array(v) for v in zip(cell.measure(start)))
    s = handeye.suggest_poses(robot, camera, pool, setup=setup, k=3)
    assert not s.x_determined and s.camera_poses is None and s.visible is None
    assert np.all(np.isinf(s.predicted_sigma_rotation_deg)) and np.all(np.isinf(s.sigma_translation_mm))
    assert np.all(s.gains == 0) and s.axis_spread.shape == (3, 3) and "rotation-axis spread" in s.criterion
    # From one pose (as the robot measured it): the largest rotation first; then, with the first
    # pick, the largest spread.
    angles = [handeye.transform_difference(robot[0], p)[0] for p in pool]
    assert s.indices[0] == int(np.argmax(angles))
    with_first = [np.linalg.eigvalsh(half_angle_scatter(np.array([robot[0], pool[s.indices[0]], p]), setup))
                  for p in pool]
    best = max(range(len(pool)), key=lambda j: (round(with_first[j][0], 9), round(with_first[j][1], 9))
               if j != s.indices[0] else (-1.0, -1.0))
    assert s.indices[1] == best
    assert np.allclose(s.axis_spread[1], with_first[best], atol=1e-12)
    # Recording the suggestions, one at a time, soon determines X, and the planner takes over.
    poses = [start]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        for _ in range(6):
            robot, camera = (np.array(v) for v in zip(*[cell.measure(p) for p in poses]))
            s = handeye.suggest_poses(robot, camera, pool, setup=setup)
            if s.x_determined:
                break
            poses.append(pool[s.indices[0]])
    assert s.x_determined and np.all(np.isfinite(s.predicted_sigma_rotation_deg)) and len(poses) <= 5


def test_before_x_is_determined_the_visibility_filter_is_said_to_be_off():
    cell = handeye.sim.Cell(42, "eye_in_hand")
    pool = handeye.candidate_poses(cell.start(), count=30, seed=1)
    robot, camera = (np.array(v) for v in zip(cell.measure(cell.start())))
    with pytest.warns(handeye.WeakDataWarning, match="visibility filter is not applied"):
        s = handeye.suggest_poses(robot, camera, pool, setup="eye_in_hand", intrinsics=K, image_size=SIZE,
                                  board=BOARD)
    assert not s.x_determined and s.visible is None
    stream = handeye.Calibrator(setup="eye_in_hand")
    with pytest.raises(handeye.InvalidInputError, match="no pose yet"):
        stream.suggest_poses(pool)
    stream.add(*cell.measure(cell.start()))
    live = stream.suggest_poses(pool, k=2)
    assert not live.x_determined and list(live.indices) == list(s.indices[:1]) + list(live.indices[1:])


def test_guidance_from_the_first_pose_beats_random_poses():
    guided, random = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        for t in range(10):
            cell = handeye.sim.Cell(400 + t, "eye_in_hand")
            pool = handeye.candidate_poses(cell.start(), rotation_deg=45, count=150, seed=t)
            order = np.random.default_rng(t).permutation(len(pool))
            measured = {}

            def measure(i, cell=cell, pool=pool, measured=measured):
                if i not in measured:
                    measured[i] = cell.measure(pool[i])
                return measured[i]

            chosen = [int(order[0])]
            while len(chosen) < 6:
                r, c = (np.array(v) for v in zip(*[measure(i) for i in chosen]))
                chosen.append(int(handeye.suggest_poses(r, c, pool, setup="eye_in_hand").indices[0]))
            for picks, out in ((chosen, guided), (list(order[:6]), random)):
                r, c = (np.array(v) for v in zip(*[measure(i) for i in picks]))
                out.append(handeye.transform_difference(handeye.calibrate(r, c, setup="eye_in_hand").X, cell.X))
    guided, random = np.array(guided), np.array(random)
    assert np.median(guided[:, 0]) < np.median(random[:, 0])
    assert np.median(guided[:, 1]) < np.median(random[:, 1])


def rms_error(poses, cell, setup, draws):
    """RMS over fresh measurements of the robot poses of calibrate's error of X: (deg, mm)."""
    errors = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        for _ in range(draws):
            pairs = [cell.measure(p) for p in poses]
            x = handeye.calibrate(np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]), setup=setup).X
            errors.append(handeye.transform_difference(x, cell.X))
    return np.sqrt(np.mean(np.square(errors), axis=0))


def test_the_prediction_is_calibrates_error_under_anisotropic_noise(setup):
    # Below 12 poses calibrate weighs every axis alike, while the cell's camera is 5x worse along
    # its optical axis: the planner predicts the error of that estimator (the sandwich with the
    # typical noise shape), which a Monte Carlo of calibrate on the same robot poses reproduces.
    cell, robot, camera = recorded(31, setup, 8)
    candidates = handeye.candidate_poses(robot[-1], count=60, seed=4)
    s = handeye.suggest_poses(robot, camera, candidates, setup=setup, k=1, planning_noise="typical")
    poses = np.concatenate([robot, s.poses])
    measured = rms_error(poses, cell, setup, 200)
    predicted = (np.linalg.norm(s.predicted_sigma_rotation_deg[0]), np.linalg.norm(s.predicted_sigma_translation_mm[0]))
    assert np.allclose(measured, predicted, rtol=0.25), (measured, predicted)


def test_a_bad_planning_noise_is_named():
    cell, robot, camera = recorded(32, "eye_in_hand", 5)
    candidates = handeye.candidate_poses(robot[-1], count=10, seed=1)
    with pytest.raises(handeye.InvalidInputError, match="planning_noise.*typical.*calibration"):
        handeye.suggest_poses(robot, camera, candidates, setup="eye_in_hand", planning_noise="isotropic")


def test_only_refusals_of_too_few_or_too_alike_motions_are_answered_by_the_spread():
    # What the core says when more rotation helps, and when it does not (read from real refusals).
    cell = handeye.sim.Cell(43, "eye_in_hand")
    start = cell.start()
    robot, camera = (np.array(v) for v in zip(*[cell.measure(start), cell.measure(start)]))
    with pytest.raises(handeye.DegenerateMotionError) as few:
        handeye.calibrate(robot, camera, setup="eye_in_hand")
    assert handeye.plan.too_few_or_too_alike(str(few.value))
    # Rotations about the flange origin only: the camera's scale is lost, which rotation cannot give.
    poses = []
    for w in ([0.4, 0, 0], [0, 0.4, 0], [0, 0, 0.4], [0.3, 0.3, 0], [0, 0.3, -0.3], [0.2, -0.3, 0.1], [0, 0, 0]):
        p = start.copy()
        p[:3, :3] = start[:3, :3] @ handeye.rotations.rotation_matrix(np.array(w))
        poses.append(p)
    robot, camera = (np.array(v) for v in zip(*[cell.measure(p) for p in poses]))
    with pytest.raises(handeye.DegenerateMotionError, match="length scale is undetermined") as lost:
        handeye.calibrate(robot, camera, setup="eye_in_hand", scale="estimate")
    assert not handeye.plan.too_few_or_too_alike(str(lost.value))
    assert not handeye.plan.too_few_or_too_alike("two groups of poses describe two different X: ...")


def test_a_refusal_more_rotation_does_not_cure_is_raised(monkeypatch):
    # The wiring of suggest_poses: the core's refusal of two groups of poses reaches the caller.
    cell = handeye.sim.Cell(44, "eye_in_hand")
    robot, camera = cell.record(3)
    pool = handeye.candidate_poses(cell.start(), count=20, seed=1)

    def rival(*args, **kwargs):
        raise handeye.DegenerateMotionError("degenerate motions: two groups of poses describe two different X: ...")

    monkeypatch.setattr(handeye.plan._core, "pose_model", rival)
    with pytest.raises(handeye.DegenerateMotionError, match="two groups of poses"):
        handeye.suggest_poses(robot, camera, pool, setup="eye_in_hand")
