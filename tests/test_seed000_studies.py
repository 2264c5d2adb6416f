"""The core functions of benchmarks/seed000_recalibration.py and benchmarks/seed000_repeatability.py on
tiny inputs: the warm start must save iterations, exact data must repeat exactly, the projection
must reproduce exact camera poses (angles near +-pi included) and OpenCV must get the conventions."""

from __future__ import annotations

import sys
from pathlib import Path

import handeye
import numpy as np
import pytest
from rigs import SETUPS, make_rig
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))  # not a package
import seed000_recalibration as recal  # noqa: E402
import seed000_repeatability as rep  # noqa: E402

KEYS = ("zhang_warm", "zhang_default", "sqp_matrix_warm", "sqp_matrix_identity")


def test_moved_changes_x_by_the_stated_amount():
    x = recal.moved(np.random.default_rng(0), recal.X_TRUE, 2.0, 0.5)
    deg, mm = handeye.transform_difference(x, recal.X_TRUE)
    assert deg == pytest.approx(0.5, abs=1e-9)
    assert mm == pytest.approx(2.0, abs=1e-9)


def test_noise_free_recalibration_finds_the_moved_x_from_any_start():
    out = recal.trial(np.random.default_rng(1), noise=0.0, reps=1, keys=KEYS)
    for key in KEYS:
        assert out[key] is not None, key
        assert out[key]["err"] < 1e-6, (key, out[key]["err"])


def test_warm_start_needs_fewer_iterations_than_cold_on_a_2mm_shift():
    rec = recal.simulate(8, 0, "test", reps=1, keys=KEYS, shift_mm=2.0, shift_deg=0.5)
    med = {k: np.median(rec[k]["settled"]) for k in KEYS}
    assert med["zhang_warm"] < med["zhang_default"], med
    assert med["sqp_matrix_warm"] < med["sqp_matrix_identity"], med
    assert np.median(rec["sqp_matrix_warm"]["own"]) < np.median(rec["sqp_matrix_identity"]["own"])
    # The start changes the path, not the answer.
    assert np.nanmax(rec["zhang_default"]["vs_warm"]) < 1e-6
    assert np.all(np.isfinite(rec["zhang_warm"]["err"]))


def test_subsets_are_disjoint_and_as_many_as_fit():
    sets = rep.subsets(50, seed=3)
    assert len(sets) == 8 and all(len(s) == 5 for s in sets)
    assert len(np.unique(np.concatenate(sets))) == 40
    assert len(rep.subsets(15, seed=3)) == 3
    assert rep.subsets(4, seed=3) == []


@pytest.mark.parametrize("setup", SETUPS)
def test_opencv_gets_the_conventions_right(setup):
    rig = make_rig(5, 8, setup)
    for name in ("TSAI", "PARK", "DANIILIDIS"):
        x = rep.opencv_x(rig.robot_poses, rig.camera_poses, setup, getattr(rep.cv2, f"CALIB_HAND_EYE_{name}"))
        deg, mm = handeye.transform_difference(x, rig.X)
        assert deg < 1e-6 and mm < 1e-6, (name, deg, mm)


@pytest.mark.parametrize("setup", SETUPS)
def test_repeatability_of_exact_data_is_zero_and_of_noisy_data_is_not(setup):
    methods = [m for m in rep.METHODS if m[0] != "sqp"]  # SQP from the identity may stop in a local minimum
    exact = make_rig(11, 20, setup)
    sets = rep.subsets(exact.n, seed=0)
    assert len(sets) == 4
    out = rep.repeatability(exact.robot_poses, exact.camera_poses, setup, sets, methods)
    for key, _, _ in methods:
        s = out[key]["spread"]
        # eq. (8) is a sum of norms, not smooth at zero residual: SLSQP stops within ~1e-4 mm of it
        tol = 1e-3 if key.startswith("sqp") else 1e-6
        assert not out[key]["refused"], (key, out[key]["refused"])
        assert s["deg"] < tol and s["mm"] < tol, (key, s)
        assert handeye.transform_difference(s["mean"], exact.X)[1] < tol
    noisy = make_rig(11, 20, setup, noisy=True)
    out = rep.repeatability(noisy.robot_poses, noisy.camera_poses, setup, sets, methods[1:2])
    assert out["daniilidis"]["spread"]["deg"] > 1e-3


@pytest.mark.parametrize("setup", SETUPS)
def test_projection_reproduces_exact_camera_poses_and_sees_a_wrong_x(setup):
    rig = make_rig(13, 12, setup)
    stats = rep.projection(rig.robot_poses, rig.camera_poses, setup, rig.X)
    for name, (rms, mean, sd, r) in stats.items():
        assert rms < 1e-9 and abs(mean) < 1e-9 and sd < 1e-9, name
        assert r > 1 - 1e-9, name
    wrong = rig.X.copy()
    wrong[:3, :3] = Rotation.from_rotvec([0.0, 0.0, np.radians(2.0)]).as_matrix() @ wrong[:3, :3]
    bad = rep.projection(rig.robot_poses, rig.camera_poses, setup, wrong)
    assert max(bad[c][0] for c in ("roll", "pitch", "yaw")) > 1e-3


def test_angles_near_pi_are_unwrapped():
    rng = np.random.default_rng(2)
    roll = np.pi + rng.normal(0, 0.01, 30)  # crosses +-pi
    measured = np.tile(np.eye(4), (30, 1, 1))
    measured[:, :3, :3] = Rotation.from_euler("ZYX", np.column_stack([rng.normal(0, 0.3, 30), rng.normal(0, 0.3, 30),
                                                                      roll])).as_matrix()
    measured[:, :3, 3] = rng.normal(0, 0.1, (30, 3))
    predicted = measured.copy()
    predicted[:, :3, :3] = measured[:, :3, :3] @ Rotation.from_rotvec([1e-3, 0.0, 0.0]).as_matrix()
    stats = rep.compare(measured, predicted)
    assert stats["roll"][0] == pytest.approx(1e-3, rel=0.05)
    assert stats["roll"][3] > 0.99
    assert stats["x"][0] < 1e-12
