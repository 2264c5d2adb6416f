"""Issue 13, item 3, on a few rigs of benchmarks/classical_parity.py's family: every classical solver's
median error of X (and Y) is within 10% of OpenCV's same method (chou_kamel: HORAUD), in rotation and
in translation, with no more failures (a row where OpenCV failed every trial compares nothing and
fails); handeye solves every noise-free rig of the family and OpenCV every one but those where it is
known to refuse; and for park_martin, horaud_dornaika and daniilidis the motion direction is the only
difference from OpenCV. Seeded Monte-Carlo (the benchmark's own generator and harness), no timing."""

from __future__ import annotations

import sys
from pathlib import Path

import handeye
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))  # not a package
import classical_parity as cp  # noqa: E402

TRIALS = 100
SEED = 13
#: The base rig of issue 13 in both setups, and the rigs where the earlier andreff (fixed rescaling
#: by the mean translations: 9x OpenCV's rotation error at +-0.05 m) and chou_kamel (no scalar
#: equation: 1.2x HORAUD's) lost most.
CASES = [("eye_in_hand", "base"), ("eye_to_hand", "base"), ("eye_in_hand", "translation 0.05 m"),
         ("eye_to_hand", "rotation 10 deg, translation 1 m")]


def rig_named(setup: str, name: str) -> cp.Rig:
    (rig,) = [r for r in cp.RIGS if r.setup == setup and r.name == name]
    return rig


@pytest.mark.parametrize("setup, name", CASES)
def test_every_classical_solver_is_within_ten_percent_of_opencv(setup, name):
    rig = rig_named(setup, name)
    per = {}
    for trial in range(TRIALS):
        robot, camera, X, Y = cp.generate(rig, cp.rig_seed(SEED, rig, trial))
        for key, errs in cp.run_trial(rig, robot, camera, X, Y).items():
            per.setdefault(key, np.empty((TRIALS, 2, 2)))[trial] = errs
    rows = cp.collect({rig: per})
    assert len(rows) == len(cp.PAIRS) + 2  # every pair, and Y of shah and li
    # OpenCV failing every trial leaves no ratio: median_ok passes such a row, but it compares nothing.
    bad = [f"{r.name} {r.which}: ratios {np.round(r.ratios, 3)}, failures {r.ours[0]} / {r.theirs[0]}"
           for r in rows if r.opencv_failed or not r.median_ok]
    assert not bad, f"{setup} {name}: " + "; ".join(bad)


#: OpenCV's refusals on noise-free rigs, as observed: its TSAI returns its initial identity (it keeps
#: fewer than two motions) on the rigs that rotate by 10 deg. Any other refusal, or these going away,
#: changes what the comparison measures, so the test says so.
KNOWN_OPENCV_REFUSALS = {f"{r.setup} {r.name}: OpenCV TSAI" for r in cp.RIGS if r.rotation_deg <= 10}


def test_both_libraries_solve_every_noise_free_rig():
    try:
        refused = cp.check_exact(SEED)
    except SystemExit as exc:  # the benchmark aborts with the list of methods that missed
        pytest.fail(str(exc))
    assert len(KNOWN_OPENCV_REFUSALS) == 4, KNOWN_OPENCV_REFUSALS
    assert set(refused) == KNOWN_OPENCV_REFUSALS, set(refused) ^ KNOWN_OPENCV_REFUSALS


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_reversed_poses_give_opencvs_answer(setup):
    """Reversed, handeye's motions inv(T_i) T_j are OpenCV's inv(T_j) T_i: the direction is all that
    differs, so the comparison on the same poses is fair (docs/methods.md)."""
    rig = rig_named(setup, "base")
    for trial in range(5):
        robot, camera, X, Y = cp.generate(rig, cp.rig_seed(SEED, rig, trial))
        estimates = {}
        cp.run_trial(rig, robot, camera, X, Y, estimates)
        assert cp.direction_probe(rig, robot, camera, estimates) == {n: True for n, _ in cp.DIRECTION_ONLY}


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
@pytest.mark.parametrize("camera_unit", [0.5, 3.0])
def test_andreff_tolerates_a_camera_in_other_units_as_opencvs_does(setup, camera_unit):
    """Andreff's joint system absorbs a camera scale into its rotation block, so OpenCV's ANDREFF gives a
    metric X from camera translations in another unit (OpenCV's refuses millimetres against metres: its
    block's determinant falls below its threshold); andreff refits the translation with a unit scale only
    where the data do not reject it (docs/methods.md)."""
    rig = rig_named(setup, "base")
    robot, camera, X, _ = cp.generate(rig, cp.rig_seed(SEED, rig, 0), noise=False)
    camera = camera.copy()
    camera[:, :3, 3] *= camera_unit
    cv_in = cp.opencv_inputs(setup, robot, camera)
    # The unit check refuses such cameras by default (naming andreff_scale); the solver itself copes.
    with pytest.raises(cp.handeye.InvalidInputError, match="andreff_scale"):
        cp.run_handeye("andreff", False, rig, robot, camera)
    unchecked = cp.run_handeye("andreff", False, rig, robot, camera, check=False)[0]
    for X_est in (unchecked, cp.run_opencv("ANDREFF", False, cv_in)[0]):
        rot, trans = cp.handeye.transform_difference(X_est, X)
        assert rot < 1e-6 and trans < 1e-6, (rot, trans)


def test_noisy_translations_along_the_axes_are_not_taken_for_a_wrong_target_size():
    """Trial 41 of the benchmark's seed on the rig of 90 deg rotations and +-0.05 m translations: its
    few usable translations along the screw axes read 1.21 +- 3.2% camera over robot, but the linear
    fit of the scale over every motion reads 1.07; the poses are metric, so every method answers (the
    refusal, a failure of every solver on that rig, had missed the target of issue 13 item 3)."""
    rig = rig_named("eye_in_hand", "rotation 90 deg, translation 0.05 m")
    robot, camera, X, _ = cp.generate(rig, cp.rig_seed(2024, rig, 41))
    for method in ("daniilidis", "tsai_lenz", "robust"):
        cal = handeye.calibrate(robot, camera, setup="eye_in_hand", method=method)
        assert np.all(np.isfinite(cal.X)), method
    # A real wrong target size (camera translations 1.3 times too long) is still refused.
    longer = camera.copy()
    longer[:, :3, 3] *= 1.3
    with pytest.raises(handeye.InvalidInputError, match="times the robot's"):
        handeye.calibrate(robot, longer, setup="eye_in_hand", method="daniilidis")
