"""ROS bags (python/handeye/io/rosbag.py): a ROS 2 and a ROS 1 bag written here with rosbags (tf
for the robot, PoseStamped for the camera, different rates and a clock offset), read back, paired
by time and calibrated; and clear errors for missing bags, topics and frames."""

from __future__ import annotations

import handeye
import numpy as np
import pytest
from handeye.io import estimate_time_offset, pair_by_time
from handeye.io.rosbag import read_bag_poses
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation
from test_timesync import streams

OFFSET = 0.021


def msgs(store):
    T = store.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]

    ros1 = "seq" in Header.__dataclass_fields__  # ROS 1 headers carry a sequence number

    def header(t, frame):
        stamp = Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))
        return Header(seq=0, stamp=stamp, frame_id=frame) if ros1 else Header(stamp=stamp, frame_id=frame)

    def vec(v):
        return T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(r, kind="geometry_msgs/msg/Quaternion"):
        x, y, z, w = Rotation.from_matrix(r).as_quat()
        return T[kind](x=x, y=y, z=z, w=w)

    def tf(t, m):
        ts = T["geometry_msgs/msg/TransformStamped"](
            header=header(t, "base_link"), child_frame_id="tool0",
            transform=T["geometry_msgs/msg/Transform"](translation=vec(m[:3, 3]), rotation=quat(m[:3, :3])))
        other = T["geometry_msgs/msg/TransformStamped"](
            header=header(t, "world"), child_frame_id="base_link",
            transform=T["geometry_msgs/msg/Transform"](translation=vec([0, 0, 0]), rotation=quat(np.eye(3))))
        return T["tf2_msgs/msg/TFMessage"](transforms=[ts, other])

    def pose(t, m):
        p = T["geometry_msgs/msg/Point"](x=float(m[0, 3]), y=float(m[1, 3]), z=float(m[2, 3]))
        body = T["geometry_msgs/msg/Pose"](position=p, orientation=quat(m[:3, :3]))
        return T["geometry_msgs/msg/PoseStamped"](header=header(t, "camera"), pose=body)
    return tf, pose


def write_bag(path, ros1: bool):
    robot, camera, x = streams(OFFSET, seed=3)
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:  # rosbags' Noetic store lacks tf2_msgs; ROS 1 bags carry the definition themselves
        store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    tf, pose = msgs(store)
    writer = Writer1(path) if ros1 else Writer2(path, version=9)
    with writer:
        c_tf = writer.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=store)
        c_cam = writer.add_connection("/camera/target_pose", "geometry_msgs/msg/PoseStamped", typestore=store)
        serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
        events = [(t, c_tf, tf(t, m), "tf2_msgs/msg/TFMessage") for t, m in zip(robot.times, robot.poses)]
        events += [(t, c_cam, pose(t, m), "geometry_msgs/msg/PoseStamped") for t, m in zip(camera.times, camera.poses)]
        for t, conn, msg, typ in sorted(events, key=lambda e: e[0]):
            writer.write(conn, int((t + 100.0) * 1e9), serialize(msg, typ))
    return robot, camera, x


@pytest.mark.parametrize("ros1", [False, True], ids=["ros2", "ros1"])
def test_a_bag_written_here_reads_back_and_calibrates(tmp_path, ros1):
    path = tmp_path / ("run.bag" if ros1 else "run")
    robot, camera, x = write_bag(path, ros1)
    r = read_bag_poses(path, parent="base_link", child="tool0")
    c = read_bag_poses(path, topic="/camera/target_pose")
    assert np.allclose(r.times, robot.times, atol=1e-8) and np.allclose(r.poses, robot.poses, atol=1e-9)
    assert np.allclose(c.poses, camera.poses, atol=1e-9)
    offset = estimate_time_offset(r, c, setup="eye_in_hand")
    assert abs(offset - OFFSET) < 0.003
    rp, cp, _ = pair_by_time(r, c, offset)
    cal = handeye.calibrate(rp[::5], cp[::5], setup="eye_in_hand", method="daniilidis")
    assert handeye.transform_difference(cal.X, x)[0] < 0.05


def test_bag_errors_name_what_is_missing(tmp_path):
    path = tmp_path / "run"
    write_bag(path, ros1=False)
    with pytest.raises(handeye.PoseFileError, match="does not exist"):
        read_bag_poses(tmp_path / "nope", topic="/x")
    with pytest.raises(handeye.PoseFileError, match=r"not in the bag.*topics: /camera/target_pose"):
        read_bag_poses(path, topic="/camera/pose")
    with pytest.raises(handeye.PoseFileError, match=r"base_link -> tool0"):
        read_bag_poses(path, parent="base_link", child="flange")
    with pytest.raises(handeye.PoseFileError, match="PoseStamped or TransformStamped"):
        read_bag_poses(path, topic="/tf")
    with pytest.raises(handeye.InvalidInputError, match="either topic"):
        read_bag_poses(path, topic="/tf", parent="a", child="b")
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag")
    with pytest.raises(handeye.PoseFileError, match="cannot be read"):
        read_bag_poses(junk, topic="/x")


def _write_poses(path, stamped, ros1=False):
    """A bag with one PoseStamped topic: (header stamp, pose) in the order given."""
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    _, pose = msgs(store)
    writer = Writer1(path) if ros1 else Writer2(path, version=9)
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    with writer:
        conn = writer.add_connection("/camera/target_pose", "geometry_msgs/msg/PoseStamped", typestore=store)
        for k, (t, m) in enumerate(stamped):
            writer.write(conn, int((10.0 + 0.01 * k) * 1e9), serialize(pose(t, m), "geometry_msgs/msg/PoseStamped"))


@pytest.mark.parametrize("ros1", [False, True], ids=["ros2", "ros1"])
def test_repeated_bag_stamps_are_merged_as_in_files(tmp_path, ros1):
    """Bags get the stream files' handling: exact repeats collapse, different poses at one stamp
    are averaged, and the result says so; a stamp going backwards names the sample."""
    a = np.eye(4)
    b = np.eye(4)
    b[:3, :3] = Rotation.from_rotvec([0, 0, 0.2]).as_matrix()
    b[:3, 3] = [0.1, 0, 0]
    c = b.copy()
    c[:3, 3] = [0.3, 0, 0]
    path = tmp_path / ("r.bag" if ros1 else "r")
    _write_poses(path, [(1.0, a), (2.0, b), (2.0, b), (2.0, c), (3.0, a)], ros1)
    s = read_bag_poses(path, topic="/camera/target_pose")
    np.testing.assert_allclose(s.times, [1.0, 2.0, 3.0])
    assert (s.collapsed, s.averaged) == (1, 1) and "averaged" in s.note
    np.testing.assert_allclose(s.poses[1][:3, 3], [0.2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(s.poses[1][:3, :3], b[:3, :3], atol=1e-12)
    back = tmp_path / ("back.bag" if ros1 else "back")
    _write_poses(back, [(1.0, a), (2.0, b), (1.5, c)], ros1)
    with pytest.raises(handeye.PoseFileError, match=r"topic /camera/target_pose, sample 2 .*: time 1.5 goes backwards"):
        read_bag_poses(back, topic="/camera/target_pose")


def test_a_bag_with_a_bad_quaternion_names_the_sample(tmp_path):
    path = tmp_path / "q"
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    stamp = T["builtin_interfaces/msg/Time"]
    with Writer2(path, version=9) as writer:
        conn = writer.add_connection("/p", "geometry_msgs/msg/PoseStamped", typestore=store)
        for k, w in enumerate([1.0, 1.0, 0.0]):
            msg = T["geometry_msgs/msg/PoseStamped"](
                header=T["std_msgs/msg/Header"](stamp=stamp(sec=k, nanosec=0), frame_id="camera"),
                pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                                 orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                                               w=w)))
            writer.write(conn, k + 1, store.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))
    with pytest.raises(handeye.PoseFileError, match=r"topic /p, sample 2 .*quaternion norm is 0.0000, not 1"):
        read_bag_poses(path, topic="/p")
