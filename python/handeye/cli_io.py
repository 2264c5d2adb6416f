"""Inputs and outputs of the command line beyond pose files: time-stamped streams (TUM-style
files or ROS bags) paired by time, and exports of the answer. No maths here."""

from __future__ import annotations

import argparse
import sys
from typing import Optional, Tuple

import numpy as np

from .errors import InvalidInputError
from .io import EXPORT_FORMATS
from .io import export as export_file
from .io.rosbag import read_bag_poses
from .io.timesync import StampedPoses, estimate_time_offset, pair_by_time, read_stamped_poses

STREAM_HELP = ("a time-stamped pose stream: FILE with rows 't x y z qx qy qz qw' (TUM, CSV), or BAG#TOPIC "
               "(PoseStamped/TransformStamped), or BAG#tf:PARENT:CHILD (the parent_T_child transform on /tf)")


def add_stream_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("unsynchronised streams (instead of a pose file)")
    g.add_argument("--robot-stream", metavar="SPEC", help="base_T_flange over time: " + STREAM_HELP)
    g.add_argument("--camera-stream", metavar="SPEC", help="camera_T_target over time, same forms")
    g.add_argument("--invert-robot", action="store_true", help="the robot stream holds flange_T_base")
    g.add_argument("--invert-camera", action="store_true", help="the camera stream holds target_T_camera")
    g.add_argument("--stream-units", choices=("m", "mm"), default=None,
                   help="length unit of stream files (bags are metres)")
    g.add_argument("--time-offset", default="auto", metavar="SECONDS|auto",
                   help="camera stamp + offset = robot time; 'auto' (default) estimates it")
    g.add_argument("--every", type=int, default=1, metavar="K", help="use every K-th paired camera sample")


def add_image_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("board images (instead of camera poses; needs handeye[vision])")
    g.add_argument("--images", metavar="DIR", help="folder of board images, one per robot pose")
    g.add_argument("--robot-poses", metavar="FILE",
                   help="robot poses for the images: ROS-Industrial cal_data.yaml, or JSON {units, robot_poses, "
                   "images?}; without image names, sorted file names pair with the poses in order")
    g.add_argument("--board", metavar="SPEC", help="e.g. chessboard:9x6:0.025, "
                   "charuco:5x7:0.036195:0.018256:DICT_6X6_250, circles:4x11:0.02:asymmetric, "
                   "aruco:5x7:0.04:0.01:DICT_4X4_50 (metres)")
    g.add_argument("--intrinsics", metavar="FILE", help="camera intrinsics (OpenCV YAML/JSON or ROS camera_info); "
                   "without, they are calibrated from the same images")


def poses_from_images(args: argparse.Namespace, setup: str, calibrate_kwargs: dict):
    """(Calibration, VisionReport, robot poses of the images used) from --images/--robot-poses/--board/
    --intrinsics."""
    from .vision import calibrate_from_images
    from .vision.pairing import image_pose_pairs

    if not (args.robot_poses and args.board):
        raise InvalidInputError("--images needs --robot-poses FILE and --board SPEC")
    paths, robot = image_pose_pairs(args.robot_poses, args.images)
    cal, report = calibrate_from_images(paths, robot, args.board, args.intrinsics, setup=setup, **calibrate_kwargs)
    return cal, report, robot[report.used]


def image_lines(report) -> list:
    lines = [f"images: {len(report.used)} of {len(report.images)} used"]
    for index, image, reason in report.rejected:
        lines.append(f"  rejected {index} ({image}): {reason}")
    for p in report.ambiguous:
        lines.append(f"  ambiguous pose {p.index} ({p.image}): {p.note or 'kept the better of the two'}")
    if getattr(report.intrinsics, "rms_px", None) is not None:
        lines.append(f"  intrinsics calibrated from the images, RMS {report.intrinsics.rms_px:.3f} px")
    return lines


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("outputs")
    g.add_argument("--export", action="append", metavar="PATH[:FORMAT]",
                   help="write X to PATH (repeatable); FORMAT one of " + ", ".join(EXPORT_FORMATS)
                   + ", else from the suffix (.json .yaml .urdf .launch.py .sh)")
    g.add_argument("--parent-frame", help="frame name of X's parent (default tool0 / base_link by setup)")
    g.add_argument("--child-frame", help="frame name of X's child (default camera)")
    g.add_argument("--report", metavar="FILE", help="write a self-contained HTML report")


def read_stream(spec: str, units: Optional[str], invert: bool) -> StampedPoses:
    if "#" in spec:
        bag, _, what = spec.partition("#")
        if what.startswith("tf:"):
            parts = what.split(":")
            if len(parts) != 3 or not all(parts[1:]):
                raise InvalidInputError(f"stream {spec!r}: write BAG#tf:PARENT:CHILD, e.g. run.bag#tf:base_link:tool0")
            return read_bag_poses(bag, parent=parts[1], child=parts[2], invert=invert)
        return read_bag_poses(bag, topic=what, invert=invert)
    if units is None:
        raise InvalidInputError(f"stream {spec}: pass --stream-units m or mm (files do not say)")
    return read_stamped_poses(spec, units=units, invert=invert)


def paired_streams(args: argparse.Namespace, setup: str) -> Tuple[np.ndarray, np.ndarray, float]:
    """Robot and camera poses paired by time from --robot-stream and --camera-stream."""
    if not (args.robot_stream and args.camera_stream):
        raise InvalidInputError("give both --robot-stream and --camera-stream")
    if args.every < 1:
        raise InvalidInputError(f"--every must be at least 1, got {args.every}")
    robot = read_stream(args.robot_stream, args.stream_units, args.invert_robot)
    camera = read_stream(args.camera_stream, args.stream_units, args.invert_camera)
    if args.time_offset == "auto":
        offset = estimate_time_offset(robot, camera, setup=setup)
    else:
        try:
            offset = float(args.time_offset)
        except ValueError:
            raise InvalidInputError(f"--time-offset must be seconds or 'auto', got {args.time_offset!r}") from None
    r, c, _ = pair_by_time(robot, camera, offset)
    if len(r) < 3:
        raise InvalidInputError(f"only {len(r)} camera samples fall within the robot stream at offset {offset:+.4f} s; "
                                "check the time stamps or pass --time-offset")
    return r[:: args.every], c[:: args.every], offset


def write_outputs(args: argparse.Namespace, cal, robot: np.ndarray, camera: np.ndarray, source: str) -> None:
    """--export and --report; each file is written atomically."""
    for item in args.export or []:
        path, fmt = item, None
        head, sep, tail = item.rpartition(":")
        if sep and tail in EXPORT_FORMATS:
            path, fmt = head, tail
        export_file(cal, path, fmt, parent=args.parent_frame, child=args.child_frame)
        print(f"handeye: wrote {path}", file=sys.stderr)
    if args.report:
        from .report import write_report

        write_report(args.report, cal, robot, camera, source=source)
        print(f"handeye: wrote {args.report}", file=sys.stderr)
