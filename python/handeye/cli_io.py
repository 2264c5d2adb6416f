"""Inputs and outputs of the command line beyond pose files: time-stamped streams (TUM-style
files or ROS bags) paired by time, and exports of the answer. No maths here."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

from .errors import InvalidInputError
from .io import EXPORT_FORMATS
from .io.export import export_text, format_for, write_atomic
from .io.rosbag import read_bag_poses
from .io.timesync import StampedPoses, estimate_time_offset, pair_by_time, read_stamped_poses


class UsageError(Exception):
    """A wrong combination of arguments: printed as an error, exit status 2."""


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
    g.add_argument("--intrinsics", metavar="FILE", help="camera intrinsics (OpenCV YAML/JSON or ROS camera_info; "
                   "its distortion_model picks pinhole or fisheye); without, they are calibrated from the same "
                   "images")
    g.add_argument("--camera-model", choices=("pinhole", "fisheye"), default="pinhole",
                   help="lens model to calibrate when --intrinsics is not given (default pinhole)")
    k = g.add_mutually_exclusive_group()
    k.add_argument("--refine-intrinsics", dest="refine_intrinsics", action="store_const", const=True,
                   default="auto", help="refine the intrinsics with X and Y (default: only when BIC says the pixels "
                   "call for it)")
    k.add_argument("--fix-intrinsics", dest="refine_intrinsics", action="store_const", const=False,
                   help="keep the intrinsics as given or calibrated")
    g.add_argument("--no-pixels", action="store_true",
                   help="answer from the PnP poses alone (the pose-based calibration), not from the pixels")
    g.add_argument("--pixels", metavar="KEY=VALUE", action="append",
                   help="a setting of the pixel refinement, repeatable (handeye.PIXEL_KEYS), e.g. "
                   "robot_noise_deg_mm=[0.01,0.1]")


def poses_from_images(args: argparse.Namespace, setup: str, calibrate_kwargs: dict, pixels: Any = None):
    """(Calibration, VisionReport, robot poses of the images used) from --images/--robot-poses/--board/
    --intrinsics."""
    from .vision import calibrate_from_images
    from .vision.pairing import image_pose_pairs

    if not (args.robot_poses and args.board):
        raise InvalidInputError("--images needs --robot-poses FILE and --board SPEC")
    paths, robot = image_pose_pairs(args.robot_poses, args.images)
    if args.intrinsics and args.camera_model != "pinhole":
        raise InvalidInputError("--camera-model is for calibrating the intrinsics from the images; with --intrinsics "
                                "the file's distortion_model says the lens model")
    if args.no_pixels and pixels:
        raise InvalidInputError("--no-pixels and --pixels contradict each other; give one")
    cal, report = calibrate_from_images(paths, robot, args.board, args.intrinsics, setup=setup, show_progress=True,
                                        camera_model=args.camera_model, refine_intrinsics=args.refine_intrinsics,
                                        pixels=False if args.no_pixels else pixels, **calibrate_kwargs)
    return cal, report, robot[report.used]


def chain_views(cal, image_report, used_robot: np.ndarray) -> list:
    """The board reprojected through the chain for each image used."""
    from .vision import chain_reprojection

    return chain_reprojection(cal, image_report, used_robot)


def table(header: Sequence[str], rows: Sequence[Sequence[str]], indent: str = "  ") -> List[str]:
    """Columns padded to their widest cell; text left, numbers right."""
    cells = [list(header)] + [list(r) for r in rows]
    widths = [max(len(r[k]) for r in cells) for k in range(len(header))]
    def numeric(v: str) -> bool:
        return v.replace(".", "", 1).replace("-", "", 1).isdigit()
    def line(r):
        return indent + "  ".join(v.rjust(w) if numeric(v) else v.ljust(w) for v, w in zip(r, widths)).rstrip()
    return [line(cells[0]), indent + "  ".join("-" * w for w in widths)] + [line(r) for r in cells[1:]]


def image_lines(report, views: Sequence = ()) -> List[str]:
    """The images as a table: points, PnP and chain reprojection errors (before and after the pixel
    refinement, when it ran), what became of each."""
    chain = {v.index: v for v in views}
    pixels = any(v.rms_before_px is not None for v in views)
    outliers = set(report.pixel_outliers if pixels else report.robust_outliers)
    ransac = set(report.robust_outliers)
    rows = []
    for p in report.images:
        v = chain.get(p.index)
        if not p.usable:
            status = "rejected"
        elif p.index in outliers:
            status = "robot pose set aside" if pixels else "set aside by RANSAC"
        else:
            status = "used" + (f" (ambiguous, {p.resolution})" if p.ambiguous else "")
            if pixels and p.index in ransac:
                status += " (RANSAC had set it aside)"
        before = [f"{v.rms_before_px:.3f}" if v and v.rms_before_px is not None else ""] if pixels else []
        rows.append([str(p.index), Path(p.image).name, str(p.points or ""),
                     f"{p.rms_px:.3f}" if p.rms_px is not None else ""] + before
                    + [f"{v.rms_px:.3f}" if v else "", f"{v.max_px:.2f}" if v else "", status])
    what = ("; chain before: with the pose-based X and Y the pixel refinement started from" if pixels else "")
    lines = [f"images: {len(report.used)} of {len(report.images)} used; reprojection in px, PnP: the image's own "
             f"pose, chain: the pose robot, X and Y predict{what}"]
    header = ["image", "file", "points", "PnP rms"] + (["chain before"] if pixels else []) + ["chain rms",
                                                                                             "chain max", ""]
    lines += table(header, rows)
    for index, _, reason in report.rejected:
        lines.append(f"  rejected {index}: {reason}")
    for p in report.ambiguous:
        lines.append(f"  ambiguous pose {p.index} ({Path(p.image).name}): {p.note or 'kept the better of the two'}")
    if getattr(report.intrinsics, "rms_px", None) is not None:
        lines.append(f"  intrinsics calibrated from the images, RMS {report.intrinsics.rms_px:.3f} px")
    final = getattr(report, "final_intrinsics", None)
    if final is not None and final is not report.intrinsics:
        lines.append(f"  intrinsics refined with X and Y: {final.summary()}")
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
            stream = read_bag_poses(bag, parent=parts[1], child=parts[2], invert=invert)
        else:
            stream = read_bag_poses(bag, topic=what, invert=invert)
    else:
        if units is None:
            raise InvalidInputError(f"stream {spec}: pass --stream-units m or mm (files do not say)")
        stream = read_stamped_poses(spec, units=units, invert=invert)
    if stream.note:
        print(f"handeye: note: {spec}: {stream.note}", file=sys.stderr)
    return stream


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


def report_text(run) -> str:
    from .report import html_report

    notes = []
    if run.image_report is not None:
        notes = [f"{len(run.image_report.used)} of {len(run.image_report.images)} images used"]
        notes += [f"image {i} rejected: {reason}" for i, _, reason in run.image_report.rejected]
    return html_report(run.cal, run.data.robot_poses, run.data.camera_poses, source=run.source,
                       images=run.views, notes=notes)


def write_report_file(path: str, run) -> None:
    write_atomic(path, report_text(run))
    print(f"handeye: wrote {path}", file=sys.stderr)


def write_outputs(args: argparse.Namespace, run) -> None:
    """--export and --report. Every text is made, and every folder checked, before the first file
    is written; each file is written atomically. So a bad export spec writes nothing."""
    outputs = []
    for item in args.export or []:
        path, fmt = item, None
        head, sep, tail = item.rpartition(":")
        if sep and tail in EXPORT_FORMATS:
            path, fmt = head, tail
        text = export_text(run.cal, format_for(path, fmt), args.parent_frame, args.child_frame)
        outputs.append((path, text))
    if args.report:
        outputs.append((args.report, report_text(run)))
    for path, _ in outputs:
        folder = Path(path).parent
        if not folder.is_dir():
            raise InvalidInputError(f"{path}: the folder {folder} does not exist; create it or choose another path "
                                    "(nothing was written)")
    for path, text in outputs:
        write_atomic(path, text)
        print(f"handeye: wrote {path}", file=sys.stderr)
