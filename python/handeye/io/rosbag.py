"""Poses from ROS 1 and ROS 2 bags through the `rosbags` library (no ROS installation needed):
tf / tf_static transforms between two named frames, and PoseStamped or TransformStamped topics.

ROS conventions apply: metres, Hamilton quaternions (x, y, z, w), and a transform on /tf with
`header.frame_id = parent` and `child_frame_id = child` is `parent_T_child`. Time stamps are the
messages' header stamps (seconds), which the pairing of unsynchronised streams reads
(handeye.io.timesync).
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Set, Tuple, Union

import numpy as np

from ..errors import InvalidInputError, PoseFileError
from .timesync import StampedPoses, quat_xyzw_to_matrix

TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TransformStamped")


def _rosbags():
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise InvalidInputError("reading ROS bags needs the rosbags package: pip install 'handeye[ros]' "
                                "(or pip install rosbags)") from None
    return AnyReader, Stores, get_typestore


def _stamp(header) -> float:
    s = header.stamp
    return float(s.sec) + 1e-9 * float(s.nanosec)


def _matrix(translation, rotation) -> np.ndarray:
    m = np.eye(4)
    q = np.array([rotation.x, rotation.y, rotation.z, rotation.w], dtype=float)
    m[:3, :3] = quat_xyzw_to_matrix(q)
    m[:3, 3] = [translation.x, translation.y, translation.z]
    return m


def read_bag_poses(path: Union[str, Path], *, topic: Optional[str] = None, parent: Optional[str] = None,
                   child: Optional[str] = None, invert: bool = False) -> StampedPoses:
    """Time-stamped poses from a bag (a ROS 1 `.bag` file or a ROS 2 bag folder).

    Either `topic` names a PoseStamped / TransformStamped topic, or `parent` and `child` name the
    frames of a transform on /tf and /tf_static (`parent_T_child`), e.g. parent="base_link",
    child="tool0" for base_T_flange. `invert=True` inverts every pose. Samples are sorted by
    stamp; repeated stamps keep the first.
    """
    AnyReader, Stores, get_typestore = _rosbags()
    p = Path(path)
    if not p.exists():
        raise PoseFileError(str(p), "", "does not exist", "give a ROS 1 .bag file or a ROS 2 bag folder")
    if (topic is None) == (parent is None or child is None):
        raise InvalidInputError(f"{p}: give either topic=... or both parent=... and child=... (tf frames)")
    samples: List[Tuple[float, np.ndarray]] = []
    seen_frames: Set[Tuple[str, str]] = set()
    try:
        with AnyReader([p], default_typestore=get_typestore(Stores.LATEST)) as reader:
            if topic is not None:
                conns = [c for c in reader.connections if c.topic == topic]
                if not conns:
                    topics = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
                    raise PoseFileError(str(p), f"topic {topic}", "is not in the bag", "topics: " + ", ".join(topics))
                bad = [c.msgtype for c in conns if c.msgtype not in POSE_TYPES]
                if bad:
                    raise PoseFileError(str(p), f"topic {topic}", f"has type {bad[0]}",
                                        "use a PoseStamped or TransformStamped topic, or tf frames")
            else:
                conns = [c for c in reader.connections if c.msgtype in TF_TYPES]
                if not conns:
                    raise PoseFileError(str(p), "", "has no /tf or /tf_static topic",
                                        "name a PoseStamped or TransformStamped topic instead")
            for conn, _, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.msgtype == "geometry_msgs/msg/PoseStamped":
                    samples.append((_stamp(msg.header), _matrix(msg.pose.position, msg.pose.orientation)))
                elif conn.msgtype == "geometry_msgs/msg/TransformStamped":
                    samples.append((_stamp(msg.header), _matrix(msg.transform.translation, msg.transform.rotation)))
                else:
                    for t in msg.transforms:
                        pair = (t.header.frame_id.lstrip("/"), t.child_frame_id.lstrip("/"))
                        seen_frames.add(pair)
                        if pair == (parent.lstrip("/"), child.lstrip("/")):
                            samples.append((_stamp(t.header), _matrix(t.transform.translation, t.transform.rotation)))
    except (PoseFileError, InvalidInputError):
        raise
    except Exception as exc:  # noqa: BLE001 -- rosbags raises many types for unreadable bags
        raise PoseFileError(str(p), "", f"cannot be read as a ROS bag ({type(exc).__name__}: {exc})") from None
    if topic is None and not samples:
        pairs = ", ".join(f"{a} -> {b}" for a, b in sorted(seen_frames)) or "none"
        raise PoseFileError(str(p), f"tf {parent} -> {child}", "is not in the bag",
                            f"transforms present (parent -> child): {pairs}")
    if len(samples) < 2:
        raise PoseFileError(str(p), topic or f"tf {parent} -> {child}", f"has {len(samples)} samples; need 2")
    samples.sort(key=lambda s: s[0])
    times, poses = [], []
    for t, m in samples:
        if times and t <= times[-1]:
            continue
        times.append(t)
        poses.append(np.linalg.inv(m) if invert else m)
    return StampedPoses(np.array(times), np.array(poses))
