"""handeye against OpenCV's cv2.calibrateHandEye.

OpenCV returns cam2gripper = flange_T_camera when given R/t_gripper2base = base_T_flange and
R/t_target2cam = camera_T_target (eye-in-hand). For eye-to-hand it is given the inverse robot
poses (base2gripper) as the gripper2base arguments and returns cam2base = base_T_camera.

cv2 is imported at module level on purpose: without OpenCV these tests fail, they do not skip.
"""

from __future__ import annotations

import cv2
import handeye
import numpy as np
import pytest
from rigs import SETUPS, Rig, frobenius, inverse, make_rig, opencv_rot2quat, transform, two_cluster_rig

OTHER_METHODS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
}


def opencv_calibrate(robot_poses, camera_poses, setup, method=cv2.CALIB_HAND_EYE_DANIILIDIS) -> np.ndarray:
    robot_poses = np.asarray(robot_poses, dtype=float)
    camera_poses = np.asarray(camera_poses, dtype=float)
    gripper2base = robot_poses if setup == "eye_in_hand" else np.array([inverse(p) for p in robot_poses])
    r, t = cv2.calibrateHandEye(
        [g[:3, :3] for g in gripper2base], [g[:3, 3].reshape(3, 1) for g in gripper2base],
        [c[:3, :3] for c in camera_poses], [c[:3, 3].reshape(3, 1) for c in camera_poses],
        method=method,
    )
    return transform(r, np.asarray(t).ravel())


def handeye_daniilidis(rig: Rig) -> np.ndarray:
    return handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup, method="daniilidis").X


def test_opencv_wrapper_convention():
    """The wrapper itself recovers the truth on exact data (so a mismatch below is handeye's)."""
    for setup in SETUPS:
        rig = make_rig(0, 8, setup, max_angle_deg=50)
        assert frobenius(opencv_calibrate(rig.robot_poses, rig.camera_poses, setup), rig.X) < 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", [3, 5, 10, 20])
@pytest.mark.parametrize("setup", SETUPS)
def test_daniilidis_equals_opencv_on_exact_data(setup, n, seed):
    rig = make_rig(100 + seed, n, setup)
    ours = handeye_daniilidis(rig)
    theirs = opencv_calibrate(rig.robot_poses, rig.camera_poses, setup)
    assert frobenius(ours, theirs) < 1e-9
    assert frobenius(ours, rig.X) < 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("n", [3, 5, 10, 20])
@pytest.mark.parametrize("setup", SETUPS)
def test_daniilidis_equals_opencv_on_noisy_data_below_120_deg(setup, n, seed):
    """Same algorithm, same answer on noisy data as long as no motion rotates by 120 deg or
    more (where OpenCV's quaternion signs stop being trivially consistent)."""
    rig = make_rig(200 + seed, n, setup, noisy=True, max_angle_deg=55)
    assert rig.max_relative_rotation_deg() < 120.0
    ours = handeye_daniilidis(rig)
    theirs = opencv_calibrate(rig.robot_poses, rig.camera_poses, setup)
    assert frobenius(ours, theirs) < 1e-9
    if n >= 10:  # (three or five noisy poses with small rotations determine X only loosely)
        rot, trans = handeye.transform_difference(ours, rig.X)
        assert rot < 1.0 and trans < 10.0


def test_daniilidis_equals_opencv_on_moveit_data(moveit_samples):
    robot, camera = moveit_samples.robot_poses, moveit_samples.camera_poses
    ours = handeye.calibrate(robot, camera, setup="eye_to_hand", method="daniilidis").X
    theirs = opencv_calibrate(robot, camera, "eye_to_hand")
    assert frobenius(ours, theirs) < 1e-9


@pytest.mark.parametrize("name", sorted(OTHER_METHODS))
def test_other_opencv_methods_agree_on_moveit_data(moveit_samples, name):
    robot, camera = moveit_samples.robot_poses, moveit_samples.camera_poses
    ours = handeye.calibrate(robot, camera, setup="eye_to_hand", method="daniilidis").X
    theirs = opencv_calibrate(robot, camera, "eye_to_hand", OTHER_METHODS[name])
    rot, trans = handeye.transform_difference(ours, theirs)
    assert rot < 0.1
    assert trans < 2.0


@pytest.mark.parametrize("method", handeye.METHODS)
def test_every_handeye_method_agrees_with_opencv_park_on_moveit_data(moveit_samples, method):
    robot, camera = moveit_samples.robot_poses, moveit_samples.camera_poses
    ours = handeye.calibrate(robot, camera, setup="eye_to_hand", method=method).X
    theirs = opencv_calibrate(robot, camera, "eye_to_hand", cv2.CALIB_HAND_EYE_PARK)
    rot, trans = handeye.transform_difference(ours, theirs)
    assert rot < 0.1 and trans < 2.0


# --- relative rotations above 120 degrees ------------------------------------------------------
#
# OpenCV's rot2quat (transcribed in rigs.opencv_rot2quat) takes one of four branches; for a
# rotation of 120 deg or more (trace <= 0) it makes the largest-diagonal component positive, so the
# quaternions it computes for A and B can disagree in sign although A X = X B. Daniilidis'
# equations hold for one relative sign only. Measured with the installed OpenCV (5.1):
#
# - 125..170 deg: the raw rot2quat signs disagree for 2..29 of the 45 motions per data set, yet
#   OpenCV's Daniilidis equals handeye's to ~1e-15 -- because OpenCV (since PR #24897, 4.10/5.x)
#   flips every dual quaternion to a non-negative scalar part, the same rule handeye starts with.
# - 179..180 deg (scalar parts near zero, so noise decides their sign): OpenCV's answer is off
#   by more than handeye's (+0.3 deg or +5 mm) in 4/20 (eye-in-hand) and 8/20 (eye-to-hand)
#   seeds, by up to 3.8 deg / 31 mm; handeye stays within 0.08 deg / 1.5 mm on all of them.
# (docs/conventions.md says "OpenCV has no sign rule"; that describes OpenCV before 4.10.)

def _raw_opencv_sign_disagreements(rig: Rig) -> int:
    g = rig.robot_poses if rig.setup == "eye_in_hand" else np.array([inverse(p) for p in rig.robot_poses])
    count = 0
    for i in range(rig.n):
        for j in range(i + 1, rig.n):
            a = opencv_rot2quat((inverse(g[j]) @ g[i])[:3, :3])  # OpenCV's Hgij
            b = opencv_rot2quat((rig.camera_poses[j] @ inverse(rig.camera_poses[i]))[:3, :3])  # its Hcij
            count += int(a[0] * b[0] < 0)
    return count


def test_opencv_rot2quat_transcription():
    """The transcription is a correct rotation->quaternion map (up to sign) in every branch."""
    from scipy.spatial.transform import Rotation

    for k, r in enumerate(Rotation.random(200, random_state=1)):
        q = opencv_rot2quat(r.as_matrix())
        x, y, z, w = r.as_quat()
        assert min(np.linalg.norm(q - [w, x, y, z]), np.linalg.norm(q + [w, x, y, z])) < 1e-9, k


@pytest.mark.parametrize("setup", SETUPS)
def test_rotations_of_125_to_170_deg(setup):
    disagreements = 0
    for seed in range(10):
        rig = two_cluster_rig(seed, 10, setup, lo_deg=125.0, hi_deg=170.0, jitter_rad=0.05)
        assert rig.max_relative_rotation_deg() > 120.0
        disagreements += _raw_opencv_sign_disagreements(rig)
        ours = handeye_daniilidis(rig)
        rot, trans = handeye.transform_difference(ours, rig.X)
        assert rot < 1.0 and trans < 5.0, (seed, rot, trans)
        for method in ("zhang", "zhang_closed_form"):
            other = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method).X
            rot, trans = handeye.transform_difference(other, rig.X)
            assert rot < 1.0 and trans < 5.0, (seed, method, rot, trans)
        theirs = opencv_calibrate(rig.robot_poses, rig.camera_poses, setup)
        # Observed: OpenCV is NOT worse here; it equals handeye, thanks to its qw >= 0 rule
        # (an OpenCV without that rule would use the inconsistent raw signs counted above).
        assert frobenius(ours, theirs) < 1e-9, seed
    # The data does exercise the >120 deg case: raw rot2quat signs disagree for many motions.
    assert disagreements >= 50


@pytest.mark.parametrize("setup", SETUPS)
def test_rotations_near_a_half_turn(setup):
    ours_err, theirs_err, opencv_worse = [], [], []
    for seed in range(20):
        rig = two_cluster_rig(seed, 10, setup, lo_deg=179.0, hi_deg=180.0, jitter_rad=0.02)
        ours = handeye_daniilidis(rig)
        theirs = opencv_calibrate(rig.robot_poses, rig.camera_poses, setup)
        o = handeye.transform_difference(ours, rig.X)
        t = handeye.transform_difference(theirs, rig.X)
        ours_err.append(o)
        theirs_err.append(t)
        if t[0] > o[0] + 0.3 or t[1] > o[1] + 5.0:
            opencv_worse.append(seed)
    ours_err, theirs_err = np.array(ours_err), np.array(theirs_err)
    # handeye is close to the truth on every seed (measured: <= 0.08 deg, <= 1.5 mm).
    assert ours_err[:, 0].max() < 1.0
    assert ours_err[:, 1].max() < 5.0
    # Observed: OpenCV's Daniilidis is worse on a fair share of the seeds (4/20 eye-in-hand,
    # 8/20 eye-to-hand at the time of writing, worst 3.1 / 3.8 deg): near 180 deg the scalar
    # parts are ~0 and noise flips OpenCV's qw >= 0 sign choice for A and B independently;
    # handeye signs such pairs by other means (docs/conventions.md, "Sign of motion quaternions").
    assert len(opencv_worse) >= 2, opencv_worse
    assert theirs_err[:, 0].max() > 1.0
    # And never better by a meaningful margin.
    assert np.all(theirs_err[:, 0] > ours_err[:, 0] - 0.05)
