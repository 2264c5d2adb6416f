"""Unsynchronised streams (python/handeye/io/timesync.py): reading stamped poses, pairing by time
with slerp, and the clock-offset estimate on synthetic streams and on real recordings."""

from __future__ import annotations

from pathlib import Path

import handeye
import numpy as np
import pytest
from handeye.io.timesync import StampedPoses, estimate_time_offset, interpolate, pair_by_time, read_stamped_poses
from rigs import transform
from scipy.spatial.transform import Rotation

REAL = Path(__file__).resolve().parent / "data" / "robot_arm_real"  # copied with its licence


def robot_path(t: np.ndarray) -> np.ndarray:
    """A smooth base_T_flange trajectory: rotation about moving axes, translation on a loop."""
    out = []
    for s in t:
        rv = np.array([0.6 * np.sin(0.9 * s), 0.5 * np.sin(0.6 * s + 1.0), 0.4 * np.sin(1.3 * s + 2.0)])
        out.append(transform(Rotation.from_rotvec(rv).as_matrix(), [0.5 + 0.1 * np.sin(s), 0.1 * np.cos(0.7 * s), 0.4]))
    return np.array(out)


def streams(offset: float, seed: int = 0):
    """Robot at 50 Hz; camera at 30 Hz, a sample stamped t seeing the robot at t + offset."""
    rng = np.random.default_rng(seed)
    x = transform(Rotation.random(random_state=seed).as_matrix(), [0.05, -0.02, 0.08])
    target = transform(np.eye(3), [0.8, 0.0, 0.0])
    t_robot = np.arange(0.0, 20.0, 0.02)
    t_camera = np.arange(0.3, 19.5, 1 / 30) + rng.normal(0, 1e-4, len(np.arange(0.3, 19.5, 1 / 30)))
    robot = StampedPoses(t_robot, robot_path(t_robot))
    true_robot = robot_path(t_camera + offset)
    camera = np.array([np.linalg.inv(x) @ np.linalg.inv(m) @ target for m in true_robot])
    return robot, StampedPoses(t_camera, camera), x


def test_interpolation_is_exact_at_samples_and_geodesic_between():
    t = np.array([0.0, 1.0])
    a = transform(np.eye(3), [0, 0, 0])
    b = transform(Rotation.from_rotvec([0, 0, 1.0]).as_matrix(), [2, 0, 0])
    s = StampedPoses(t, np.array([a, b]))
    poses, valid = interpolate(s, np.array([0.0, 0.25, 1.5]))
    assert list(valid) == [True, True, False]
    assert np.allclose(poses[0], a)
    assert np.allclose(poses[1][:3, :3], Rotation.from_rotvec([0, 0, 0.25]).as_matrix())
    assert np.allclose(poses[1][:3, 3], [0.5, 0, 0])


@pytest.mark.parametrize("offset", [-0.061, 0.0, 0.043])
def test_offset_is_recovered_and_pairing_then_calibrates(offset):
    robot, camera, x = streams(offset)
    found = estimate_time_offset(robot, camera, setup="eye_in_hand")
    assert abs(found - offset) < 0.003, found
    r, c, used = pair_by_time(robot, camera, found)
    assert len(used) > 0.9 * len(camera.times)
    cal = handeye.calibrate(r[::5], c[::5], setup="eye_in_hand", method="daniilidis")
    assert handeye.transform_difference(cal.X, x)[0] < 0.05


def test_real_recording_offset_agrees_with_its_documented_one():
    # tests/data/robot_arm_real/README.md: the shared copy was paired with -15 ms (grid search).
    robot = read_stamped_poses(REAL / "robot_arm_complete_bag_color_and_ir_base_link_sr300_hinge.csv", units="m")
    camera = read_stamped_poses(REAL / "robot_arm_complete_bag_color_and_ir_target_ir.csv", units="m", invert=True)
    found = estimate_time_offset(robot, camera, setup="eye_in_hand")
    assert abs(found - (-0.015)) < 0.01, found


def test_bad_files_name_the_line(tmp_path):
    cases = {
        "1 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n": "line 2: time 0.5 goes backwards",
        "1 0 0 0 0 0 0 1\n2 0 0 x 0 0 0 1\n": "line 2",
        "1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0\n": "8 finite numbers",
        "1 0 0 0 0 0 0 2\n2 0 0 0 0 0 0 1\n": "quaternion norm",
        "# only a comment\n1 0 0 0 0 0 0 1\n": "at least 2",
    }
    for text, needle in cases.items():
        p = tmp_path / "s.txt"
        p.write_text(text)
        with pytest.raises(handeye.PoseFileError, match=needle):
            read_stamped_poses(p, units="m")
    with pytest.raises(handeye.PoseFileError, match="cannot be read"):
        read_stamped_poses(tmp_path / "missing.txt", units="m")
    with pytest.raises(handeye.PoseFileError, match="units"):
        read_stamped_poses(p, units="cm")
    ok = tmp_path / "ok.txt"
    ok.write_text("# t x y z qw qx qy qz\n1, 1000, 0, 0, 1, 0, 0, 0\n2, 0, 0, 0, 1, 0, 0, 0\n")
    s = read_stamped_poses(ok, units="mm", quaternion_order="wxyz")
    assert np.allclose(s.poses[0][:3, 3], [1, 0, 0]) and np.allclose(s.poses[0][:3, :3], np.eye(3))


# --- streams as recorded: repeated stamps (issue 14, item 6) ------------------------------------------

def _row(t, translation, rotvec) -> str:
    x, y, z, w = Rotation.from_rotvec(rotvec).as_quat()
    return " ".join(repr(float(v)) for v in (t, *translation, x, y, z, w))


def test_identical_rows_at_one_stamp_collapse_to_one(tmp_path):
    repeated = _row(0.01, [0.1, 0, 0], [0, 0, 0.1])
    rows = [_row(0.00, [0, 0, 0], [0, 0, 0]), repeated, repeated, repeated, _row(0.02, [0.2, 0, 0], [0, 0, 0.2])]
    path = tmp_path / "mocap.csv"
    path.write_text("\n".join(rows) + "\n")
    s = read_stamped_poses(path, units="m")
    np.testing.assert_array_equal(s.times, [0.0, 0.01, 0.02])
    np.testing.assert_allclose(s.poses[1][:3, 3], [0.1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(s.poses[1][:3, :3], Rotation.from_rotvec([0, 0, 0.1]).as_matrix(), atol=1e-12)
    assert (s.collapsed, s.averaged) == (2, 0)
    assert s.note == "2 rows repeating the time stamp and pose of another dropped"


def test_different_poses_at_one_stamp_are_averaged(tmp_path):
    # Two rotations 0.2 rad either side of a mean about the same axis, translations 2 mm apart:
    # the chordal mean is the middle rotation, the mean translation the midpoint.
    mid = Rotation.from_rotvec([0.3, -0.2, 0.5])
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    plus, minus = mid * Rotation.from_rotvec(0.2 * axis), mid * Rotation.from_rotvec(-0.2 * axis)
    rows = [_row(1.0, [0, 0, 0], [0, 0, 0]), _row(2.0, [0.5, 0, 0.001], plus.as_rotvec()),
            _row(2.0, [0.5, 0, -0.001], minus.as_rotvec()), _row(2.0, [0.5, 0, -0.001], minus.as_rotvec()),
            _row(3.0, [0, 0, 0], [0, 0, 0])]
    path = tmp_path / "tf.txt"
    path.write_text("\n".join(rows) + "\n")
    s = read_stamped_poses(path, units="m", invert=True)
    assert (s.collapsed, s.averaged) == (1, 1)
    assert "1 row repeating" in s.note and "1 time stamp carrying different poses averaged" in s.note
    expected = np.eye(4)
    expected[:3, :3] = mid.as_matrix()
    expected[:3, 3] = [0.5, 0, 0]
    np.testing.assert_allclose(s.poses[1], np.linalg.inv(expected), atol=1e-12)  # averaged, then inverted
    np.testing.assert_array_equal(s.times, [1.0, 2.0, 3.0])


def test_only_a_stamp_going_backwards_is_refused(tmp_path):
    rows = [_row(t, [0, 0, 0], [0, 0, 0.01 * k]) for k, t in enumerate([0.0, 0.01, 0.01, 0.02, 0.015, 0.03])]
    path = tmp_path / "s.txt"
    path.write_text("# t x y z qx qy qz qw\n" + "\n".join(rows) + "\n")
    with pytest.raises(handeye.PoseFileError, match=r"s.txt: line 6: time 0.015 goes backwards \(the sample before, "
                       r"line 5, is at 0.02\); sort the samples by time"):
        read_stamped_poses(path, units="m")


def test_a_real_stream_with_repeated_stamps_calibrates_as_the_original(tmp_path):
    """The real 50 Hz robot stream with every 7th row written twice and every 11th row repeated
    with a slightly different pose, as a 100 Hz logger would: it reads, says what it merged, and
    calibrates as the original."""
    source = REAL / "robot_arm_complete_bag_color_and_ir_base_link_sr300_hinge.csv"
    lines = source.read_text().splitlines()
    out = []
    for k, line in enumerate(lines):
        out.append(line)
        if k % 7 == 3:
            out.append(line)
        if k % 11 == 5:
            fields = line.split(",")
            fields[1] = repr(float(fields[1]) + 1e-4)
            out.append(",".join(fields))
    path = tmp_path / "repeated.csv"
    path.write_text("\n".join(out) + "\n")
    original = read_stamped_poses(source, units="m")
    repeated = read_stamped_poses(path, units="m")
    doubled = len([k for k in range(len(lines)) if k % 7 == 3])
    differing = len([k for k in range(len(lines)) if k % 11 == 5])
    both = len([k for k in range(len(lines)) if k % 7 == 3 and k % 11 == 5])
    assert repeated.collapsed == doubled and repeated.averaged == differing
    assert len(repeated.times) == len(original.times)
    np.testing.assert_array_equal(repeated.times, original.times)
    moved = np.abs(repeated.poses[:, 0, 3] - original.poses[:, 0, 3])
    assert np.count_nonzero(moved > 1e-9) == differing and np.max(moved) == pytest.approx(5e-5, rel=1e-6)
    assert both > 0  # a stamp both doubled exactly and repeated with a different pose
    # Paired at the recording's documented offset, the two streams calibrate alike (within the
    # 0.05 mm the averaged rows moved).
    camera = read_stamped_poses(REAL / "robot_arm_complete_bag_color_and_ir_target_ir.csv", units="m", invert=True)
    xs = []
    for robot in (original, repeated):
        r, c, _ = pair_by_time(robot, camera, -0.015)
        xs.append(handeye.calibrate(r[::10], c[::10], setup="eye_in_hand", method="daniilidis", refine=False).X)
    rot, trans = handeye.transform_difference(xs[0], xs[1])
    assert rot < 0.01 and trans < 0.1
