"""The robust pipeline (method="robust", seed 001) through the Python API and the CLI."""

from __future__ import annotations

import json

import handeye
import numpy as np
import pytest
from handeye.cli import main
from hypothesis import given, settings
from hypothesis import strategies as st


@pytest.fixture(scope="module")
def bad_sequence():
    return handeye.sim.continuous_sequence(21, frames=80, outlier_fraction=0.25)


def test_robust_is_the_default_and_finds_the_bad_poses(bad_sequence):
    s = bad_sequence
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup)
    assert cal.method == "robust" == handeye.DEFAULT_METHOD
    assert np.array_equal(~cal.pose_inliers, s.outliers)
    assert np.array_equal(cal.robust.outlier_poses, np.flatnonzero(s.outliers))
    rot, trans = handeye.transform_difference(cal.X, s.X)
    plain = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, method="daniilidis")
    plain_rot, plain_trans = handeye.transform_difference(plain.X, s.X)
    assert rot < 0.1 and trans < 2.0
    assert rot < plain_rot / 3 and trans < plain_trans


def test_report_fields_are_consistent(bad_sequence):
    s = bad_sequence
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup)
    r = cal.robust
    n = len(s.robot_poses)
    assert r.inner_method == "daniilidis" and r.ransac and r.refit == "consensus"
    assert r.formed == cal.n_motions == n * (n - 1) // 2
    assert 0 < r.candidates <= r.formed
    # 80 poses: more candidates than every pair of exhaustive_frames (45) gives, so they are
    # thinned by axis direction before the exact search.
    assert not r.exhaustive
    assert r.selected_pairs.shape == (len(r.pair_ratings), 2)
    assert np.all(np.diff(r.pair_ratings) >= 0), "best rated first"
    assert set(r.selected_pairs.ravel()) == set(r.selected_motions)
    assert r.rating == pytest.approx(r.pair_ratings.sum())
    assert r.condition_after <= r.condition_before
    assert r.motion_inliers.shape == (cal.n_motions,) and r.pose_inliers.shape == (n,)
    good = n - len(r.outlier_poses)
    assert r.used == good * (good - 1) // 2
    assert r.samples >= 1 and r.rotation_threshold_deg > 0 and r.translation_threshold_mm > 0
    # Motions judged bad are those of bad poses (and maybe a few noise-tail ones).
    pairs = cal.motion_pairs
    of_bad_pose = s.outliers[pairs[:, 0]] | s.outliers[pairs[:, 1]]
    assert np.mean(r.motion_inliers[~of_bad_pose]) > 0.98
    assert np.mean(r.motion_inliers[of_bad_pose]) < 0.02
    assert "RobustReport(" in repr(r)


def test_clean_data_gives_the_plain_answer():
    s = handeye.sim.continuous_sequence(4, frames=50)
    robust = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, refine=False)
    plain = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, method="daniilidis")
    assert robust.pose_inliers.all()
    assert np.allclose(robust.X, plain.X, atol=1e-12)


def test_round_trip_keeps_the_report(bad_sequence):
    s = bad_sequence
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup)
    back = handeye.Calibration.from_json(cal.to_json())
    assert back.method == "robust"
    assert back.to_dict() == cal.to_dict()
    assert np.array_equal(back.pose_inliers, cal.pose_inliers)
    assert np.array_equal(back.robust.selected_pairs, cal.robust.selected_pairs)
    assert back.robust.condition_before == cal.robust.condition_before
    # A plain result has no report, before and after the round trip.
    plain = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, method="daniilidis")
    assert plain.robust is None and plain.pose_inliers is None
    assert handeye.Calibration.from_json(plain.to_json()).robust is None
    # A robust dict without its report is refused.
    d = cal.to_dict()
    d["robust"] = None
    with pytest.raises(handeye.InvalidInputError, match="robust"):
        handeye.Calibration.from_dict(d)


@pytest.mark.parametrize("inner", handeye.INNER_METHODS)
def test_every_inner_solver(inner, bad_sequence):
    s = bad_sequence
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, inner_method=inner)
    assert cal.robust.inner_method == inner
    assert np.array_equal(~cal.pose_inliers, s.outliers)
    rot, trans = handeye.transform_difference(cal.X, s.X)
    assert rot < 0.25 and trans < 3.0, (inner, rot, trans)


@pytest.mark.parametrize("inner", ["shah", "li", "andreff_scale"])
def test_inner_solvers_it_cannot_use(inner, bad_sequence):
    s = bad_sequence
    with pytest.raises(handeye.InvalidInputError, match="inner"):
        handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, inner_method=inner)


def test_settings_are_used(bad_sequence):
    s = bad_sequence
    args = (s.robot_poses, s.camera_poses)
    no_ransac = handeye.calibrate(*args, setup=s.setup, robust={"ransac": False})
    assert not no_ransac.robust.ransac and no_ransac.robust.samples is None
    assert no_ransac.pose_inliers.all() and no_ransac.robust.refit == "selected"
    counted = handeye.calibrate(*args, setup=s.setup, robust={"pairs": 25, "max_pairs": 0})
    assert len(counted.robust.selected_pairs) == 25
    numpy_count = handeye.calibrate(*args, setup=s.setup, robust={"pairs": np.int64(25), "max_pairs": 0})
    assert len(numpy_count.robust.selected_pairs) == 25
    narrow = handeye.calibrate(*args, setup=s.setup, robust={"min_angle_deg": 20, "max_angle_deg": 40})
    assert narrow.robust.angle_range_deg == pytest.approx((20, 40))
    assert narrow.robust.candidates < counted.robust.candidates
    fixed = handeye.calibrate(*args, setup=s.setup,
                              robust={"rotation_threshold_deg": 0.5, "translation_threshold_mm": 5})
    assert fixed.robust.rotation_threshold_deg == pytest.approx(0.5)
    assert fixed.robust.translation_threshold_mm == pytest.approx(5)
    paper = handeye.calibrate(*args, setup=s.setup, robust={"refit": "selected"})
    assert paper.robust.refit == "selected" and paper.robust.used < counted.robust.formed
    scalable = handeye.calibrate(*args, setup=s.setup, robust={"exhaustive_frames": 10})
    assert not scalable.robust.exhaustive
    exhaustive = handeye.calibrate(*args, setup=s.setup, robust={"exhaustive_frames": 100})
    assert exhaustive.robust.exhaustive
    a = handeye.calibrate(*args, setup=s.setup, robust={"seed": 7})
    b = handeye.calibrate(*args, setup=s.setup, robust={"seed": 7})
    assert np.array_equal(a.X, b.X) and a.to_dict() == b.to_dict()


@pytest.mark.parametrize(
    "settings_, match",
    [
        ({"bogus": 1}, "unknown key"),
        ({"min_angle_deg": "ten"}, "min_angle_deg"),
        ({"min_angle_deg": 50, "max_angle_deg": 20}, "pre-selection range"),
        ({"max_angle_deg": 200}, "pre-selection range"),
        ({"pairs": 0}, "pairs"),
        ({"pairs": 1.5}, "pairs"),
        ({"pairs": True}, "pairs"),
        ({"max_pairs": -1}, "max_pairs"),
        ({"ransac": "yes"}, "ransac"),
        ({"probability": 1.0}, "probability"),
        ({"outlier_rate": 1.0}, "outlier_rate"),
        ({"max_samples": 0}, "max_samples"),
        ({"max_samples": 10**7}, "max_samples"),
        ({"exhaustive_frames": 1000}, "exhaustive_frames"),
        ({"rotation_threshold_deg": -1}, "rotation_threshold_deg"),
        ({"translation_threshold_mm": float("nan")}, "translation_threshold_mm"),
        ({"seed": -3}, "seed"),
        ({"refit": "all"}, "refit"),
        ([("seed", 1)], "dict"),
    ],
)
def test_bad_settings_name_what_is_wrong(settings_, match, bad_sequence):
    s = bad_sequence
    with pytest.raises(handeye.InvalidInputError, match=match):
        handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, robust=settings_)


def test_settings_with_another_method_are_refused(bad_sequence):
    s = bad_sequence
    with pytest.raises(handeye.InvalidInputError, match="robust"):
        handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, method="daniilidis", robust={"seed": 1})


@settings(max_examples=60, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from([k for k in handeye.ROBUST_KEYS] + ["other"]),
        st.one_of(st.none(), st.booleans(), st.integers(-5, 10**6), st.floats(allow_nan=True), st.text(max_size=5)),
        max_size=4,
    )
)
def test_any_settings_give_an_answer_or_a_clear_error(settings_):
    s = handeye.sim.continuous_sequence(2, frames=15, outlier_fraction=0.2)
    try:
        cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, robust=settings_)
    except (handeye.InvalidInputError, handeye.DegenerateMotionError) as exc:
        # A refusal of the settings or of the data; an InternalError (a bug) or any other error
        # fails the test.
        assert str(exc)
        return
    assert np.all(np.isfinite(cal.X))


def test_solve_axxb_robust_rejects_bad_motions():
    s = handeye.sim.continuous_sequence(8, frames=30)
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, method="daniilidis")
    pairs = cal.motion_pairs
    a = np.array([np.linalg.inv(s.robot_poses[i]) @ s.robot_poses[j] for i, j in pairs])
    b = np.array([s.camera_poses[i] @ np.linalg.inv(s.camera_poses[j]) for i, j in pairs])
    spoiled = np.arange(len(a)) % 7 == 0
    a[spoiled, 0, 3] += 0.05
    out = handeye.solve_axxb(a, b)
    assert out.method == "robust"
    assert not np.any(out.motion_inliers[spoiled])
    assert np.array_equal(out.pose_inliers, out.motion_inliers)
    assert handeye.transform_difference(out.X, s.X)[0] < 0.2


def test_cli_robust_text_and_json(tmp_path, capsys, bad_sequence):
    s = bad_sequence
    path = tmp_path / "poses.json"
    path.write_text(json.dumps({"setup": s.setup, "units": "m", "robot_poses": s.robot_poses.tolist(),
                                "camera_poses": s.camera_poses.tolist()}))
    assert main(["calibrate", str(path)]) == 0
    text = capsys.readouterr().out
    assert "robust (seed 001)" in text and f"outlier poses: {int(s.outliers.sum())} of {len(s.outliers)}" in text
    assert main(["calibrate", str(path), "--format", "json", "--robust", "seed=3", "--robust", "refit=selected",
                 "--inner-method", "zhang"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "robust" and out["robust"]["refit"] == "selected"
    assert out["robust"]["inner_method"] == "zhang"
    assert sorted(k for k, ok in enumerate(out["robust"]["pose_inliers"]) if not ok) == list(np.flatnonzero(s.outliers))
    with pytest.raises(SystemExit, match="KEY=VALUE"):
        main(["calibrate", str(path), "--robust", "nonsense"])
    assert main(["calibrate", str(path), "--robust", "bogus=1"]) == 1
    assert "unknown key" in capsys.readouterr().err


def test_fallback_reports_what_was_done():
    # Mostly half turns, beyond the default angle range: RANSAC on the few movements left cannot
    # judge the poses, so the plain solve on every movement is returned, and the report says so
    # and agrees with it.
    import rigs

    rig = rigs.two_cluster_rig(5, 10, "eye_to_hand", lo_deg=179.8, hi_deg=180.0, jitter_rad=0.001)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_to_hand", refine=False)
    r = cal.robust
    assert r.note and "solved on every movement" in r.note
    assert r.used == r.formed and r.refit == "consensus"
    assert r.pose_inliers.all() and r.motion_inliers.all()
    plain = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_to_hand", method="daniilidis")
    assert np.allclose(cal.X, plain.X, atol=1e-12)


def test_methods_lists_robust_first():
    assert handeye.METHODS[0] == "robust"
    assert "robust" in handeye.method_descriptions()
    assert set(handeye.INNER_METHODS) <= set(handeye.SOLVERS)
