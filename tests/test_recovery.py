"""Recovery of a known X from synthetic rigs, exact and noisy."""

from __future__ import annotations

import handeye
import numpy as np
import pytest
from rigs import SETUPS, frobenius, make_rig, residual_rms_deg, two_cluster_rig


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("pairs", ["all", "consecutive"])
@pytest.mark.parametrize("method", handeye.METHODS)
@pytest.mark.parametrize("setup", SETUPS)
def test_exact_recovery(setup, method, pairs, seed):
    rig = make_rig(seed, 3 + 4 * seed, setup)  # N = 3, 7, 11
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method, pairs=pairs)
    assert frobenius(cal.X, rig.X) < 1e-9
    assert cal.residuals.rotation_deg_max < 1e-6
    assert cal.residuals.translation_mm_max < 1e-6


@pytest.mark.parametrize("method", handeye.METHODS)
@pytest.mark.parametrize("setup", SETUPS)
def test_exact_recovery_with_small_rotations(setup, method):
    """Rotations of at most 30 deg per pose (relative rotations below 60 deg)."""
    rig = make_rig(21, 8, setup, max_angle_deg=30)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
    assert frobenius(cal.X, rig.X) < 1e-9


@pytest.mark.parametrize("method", handeye.METHODS)
def test_the_setup_matters(method):
    """Eye-to-hand data solved as eye-in-hand must not give the eye-to-hand X."""
    rig = make_rig(4, 8, "eye_to_hand")
    right = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_to_hand", method=method)
    assert frobenius(right.X, rig.X) < 1e-9
    with pytest.raises(handeye.InvalidInputError, match='pass setup="eye_to_hand"'):
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", method=method)
    # Unchecked (check=False), the answer is wrong and the residuals say so ("robust" without its
    # refinement, whose error bar would refuse the wrong-setup answer outright).
    plain = {"refine": False} if method == "robust" else {}
    if method == "andreff_scale":
        # Its free scale comes out negative under the wrong chain: refused, not answered.
        with pytest.raises(handeye.DegenerateMotionError, match="scale came out negative"):
            handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", method=method, check=False)
        return
    wrong = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", method=method, check=False,
                              **plain)
    assert frobenius(wrong.X, rig.X) > 1e-3
    assert wrong.residuals.rotation_deg_rms > 1.0  # and the residuals say so


@pytest.mark.parametrize("noisy", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("setup", SETUPS)
def test_warm_start_is_not_slower(setup, seed, noisy):
    rig = make_rig(seed, 10, setup, noisy=noisy)
    cold = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method="zhang")
    warm = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method="zhang", x0=rig.X)
    assert isinstance(cold.iterations, int) and isinstance(warm.iterations, int)
    assert warm.iterations <= cold.iterations
    assert frobenius(warm.X, cold.X) < 1e-8
    if not noisy:
        assert frobenius(warm.X, rig.X) < 1e-9


def test_warm_start_from_a_previous_calibration(noisy_rig):
    """Re-calibration: x0 = the previous result converges at once."""
    rig = noisy_rig
    first = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup, method="zhang")
    again = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup, method="zhang", x0=first.X)
    assert again.iterations <= 2
    assert frobenius(again.X, first.X) < 1e-8


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("setup", SETUPS)
def test_zhang_iteration_matches_its_closed_form_on_noisy_data(setup, seed):
    rig = make_rig(seed, 12, setup, noisy=True)
    iterative = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method="zhang")
    closed = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method="zhang_closed_form")
    assert frobenius(iterative.X, closed.X) < 1e-8


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("method", handeye.METHODS)
@pytest.mark.parametrize("setup", SETUPS)
def test_noisy_recovery_is_close(setup, method, seed):
    rig = make_rig(seed, 15, setup, noisy=True)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
    rot, trans = handeye.transform_difference(cal.X, rig.X)
    assert rot < 0.5
    assert trans < 5.0


def test_noiseless_and_noisy_residuals_differ(setup):
    exact = make_rig(8, 10, setup)
    noisy = make_rig(8, 10, setup, noisy=True)
    r_exact = handeye.calibrate(exact.robot_poses, exact.camera_poses, setup=setup).residuals
    r_noisy = handeye.calibrate(noisy.robot_poses, noisy.camera_poses, setup=setup).residuals
    assert r_exact.rotation_deg_rms < 1e-6 < r_noisy.rotation_deg_rms
    assert r_exact.translation_mm_rms < 1e-6 < r_noisy.translation_mm_rms


@pytest.mark.parametrize("method", handeye.METHODS)
@pytest.mark.parametrize("setup", SETUPS)
def test_noisy_half_turns_do_not_give_a_confident_wrong_x(setup, method):
    """Two clusters of orientations half a turn apart (179.8..180 deg) with 0.002 rad / 2 mm
    noise: the camera rotation axes span three or more directions, so X is well determined
    (the true X fits with residuals of about 0.2 deg / 4 mm) and must be recovered.

    Regression test: before commit 675cdb6 ("Sign handling near 180 deg") the sign of each
    near-half-turn motion pair was left to noise and the re-alignment with a first estimate did
    not recover, so e.g. two_cluster_rig(4, 6, "eye_in_hand", lo_deg=179.8, hi_deg=180,
    jitter_rad=0.001) gave an X 176.7 deg off with "zhang"/"zhang_closed_form", and
    two_cluster_rig(9, 6, "eye_to_hand", ...) 139 deg off with "daniilidis", with no error.
    """
    wrong = []
    for n in (6, 10):
        for seed in range(10):
            rig = two_cluster_rig(seed, n, setup, lo_deg=179.8, hi_deg=180.0, jitter_rad=0.001)
            cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
            rot, trans = handeye.transform_difference(cal.X, rig.X)
            if rot > 1.0 or trans > 5.0:
                truth_rms = residual_rms_deg(rig, rig.X, cal.motion_pairs)
                wrong.append((n, seed, round(rot, 1), round(trans, 1), round(cal.residuals.rotation_deg_rms, 2),
                              round(truth_rms, 2)))
    assert not wrong, f"(N, seed, deg off, mm off, residual rms deg of X, of the truth): {wrong}"


@pytest.mark.parametrize("method", handeye.METHODS)
@pytest.mark.parametrize("setup", SETUPS)
def test_noisy_near_half_turns_with_spread_clusters(setup, method):
    """The same geometry with clusters spread by ~0.05 rad (so that some motions rotate by a few
    degrees with an unambiguous sign): every seed is recovered."""
    for seed in range(10):
        rig = two_cluster_rig(seed, 10, setup, lo_deg=178.0, hi_deg=180.0, jitter_rad=0.05)
        cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
        rot, trans = handeye.transform_difference(cal.X, rig.X)
        assert rot < 1.0 and trans < 5.0, (seed, rot, trans)


@pytest.mark.parametrize("method", handeye.METHODS)
@pytest.mark.parametrize("setup", SETUPS)
def test_exact_half_turns(setup, method):
    for seed in range(5):
        rig = two_cluster_rig(seed, 8, setup, lo_deg=179.8, hi_deg=180.0, jitter_rad=0.001, noisy=False)
        cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
        assert frobenius(cal.X, rig.X) < 1e-7, seed


def test_many_poses_is_fast_enough(rig_factory):
    rig = rig_factory(9, 60, "eye_in_hand", noisy=True)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand")
    assert cal.n_motions == 60 * 59 // 2
    assert handeye.transform_difference(cal.X, rig.X)[0] < 0.2
    assert np.isfinite(cal.residuals.rotation_deg).all()
