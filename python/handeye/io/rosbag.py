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
from .quaternions import norm_error, norms, rotation_matrices
from .timesync import QUATERNION_TOLERANCE, StampedPoses, invert_poses, merge_repeated_stamps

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


def _values(translation, rotation) -> List[float]:
    """t x y z qx qy qz qw of one message, as floats."""
    return [float(v) for v in (translation.x, translation.y, translation.z, rotation.x, rotation.y, rotation.z,
                               rotation.w)]


def read_bag_poses(path: Union[str, Path], *, topic: Optional[str] = None, parent: Optional[str] = None,
                   child: Optional[str] = None, invert: bool = False) -> StampedPoses:
    """Time-stamped poses from a bag (a ROS 1 `.bag` file or a ROS 2 bag folder).

    Either `topic` names a PoseStamped / TransformStamped topic, or `parent` and `child` name the
    frames of a transform on /tf and /tf_static (`parent_T_child`), e.g. parent="base_link",
    child="tool0" for base_T_flange. `invert=True` inverts every pose. Samples keep the bag's
    order; as for stream files (handeye.io.timesync), repeated header stamps are merged and
    counted in the result's `note`, and a stamp that goes backwards is refused, naming the sample.
    """
    AnyReader, Stores, get_typestore = _rosbags()
    p = Path(path)
    if not p.exists():
        raise PoseFileError(str(p), "", "does not exist", "give a ROS 1 .bag file or a ROS 2 bag folder")
    if (topic is None) == (parent is None or child is None):
        raise InvalidInputError(f"{p}: give either topic=... or both parent=... and child=... (tf frames)")
    samples: List[Tuple[float, List[float]]] = []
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
                    samples.append((_stamp(msg.header), _values(msg.pose.position, msg.pose.orientation)))
                elif conn.msgtype == "geometry_msgs/msg/TransformStamped":
                    samples.append((_stamp(msg.header), _values(msg.transform.translation, msg.transform.rotation)))
                else:
                    for t in msg.transforms:
                        pair = (t.header.frame_id.lstrip("/"), t.child_frame_id.lstrip("/"))
                        seen_frames.add(pair)
                        if pair == (parent.lstrip("/"), child.lstrip("/")):
                            samples.append((_stamp(t.header), _values(t.transform.translation, t.transform.rotation)))
    except (PoseFileError, InvalidInputError):
        raise
    except Exception as exc:  # noqa: BLE001 -- rosbags raises many types for unreadable bags
        raise PoseFileError(str(p), "", f"cannot be read as a ROS bag ({type(exc).__name__}: {exc})") from None
    if topic is None and not samples:
        pairs = ", ".join(f"{a} -> {b}" for a, b in sorted(seen_frames)) or "none"
        raise PoseFileError(str(p), f"tf {parent} -> {child}", "is not in the bag",
                            f"transforms present (parent -> child): {pairs}")
    what = f"topic {topic}" if topic is not None else f"tf {parent} -> {child}"
    if len(samples) < 2:
        raise PoseFileError(str(p), what, f"has {len(samples)} samples; need 2")
    times = np.array([t for t, _ in samples])
    values = np.array([v for _, v in samples])

    def place(k: int) -> str:
        return f"{what}, sample {k} (counted from 0 in the bag's order)"

    bad = np.flatnonzero(~np.isfinite(values).all(axis=1) | ~np.isfinite(times))
    if bad.size:
        raise PoseFileError(str(p), place(int(bad[0])), "has a NaN or infinite stamp, translation or quaternion")
    off = np.flatnonzero(norm_error(values[:, 3:]) > QUATERNION_TOLERANCE)
    if off.size:
        k = int(off[0])
        raise PoseFileError(str(p), place(k), f"quaternion norm is {float(norms(values[k, 3:])):.4f}, not 1",
                            "the recording is corrupt, or its publisher does not normalise its quaternions")
    poses = np.tile(np.eye(4), (len(values), 1, 1))
    poses[:, :3, :3] = rotation_matrices(values[:, 3:], "xyzw")
    poses[:, :3, 3] = values[:, :3]
    stream = merge_repeated_stamps(str(p), times, poses, place)
    if len(stream.times) < 2:
        raise PoseFileError(str(p), what, f"has {len(stream.times)} distinct time stamps; need 2")
    return invert_poses(stream) if invert else stream
