"""From board images and robot poses to X: `calibrate_from_images`.

Images pair with robot poses in the given order (image i was taken at robot pose i). Each image
gives camera_T_target (poses.py); images rejected there are dropped together with their robot
poses, and the report says which and why. Without intrinsics they are first calibrated from the
same images (cv2.calibrateCamera) and the report carries the RMS reprojection error.

By default the answer comes from the pixels: the pose-based calibration (handeye.calibrate on
the PnP poses) is the start, then X and Y are refined by minimising the detected points'
reprojection error through robot pose, X and Y, with the robot poses as noisy measurements and
the pixel and robot noise estimated from the data (`Calibration.reprojection`; docs/methods.md,
"Calibration from the pixels"). `pixels=False` keeps the pose-based answer.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from .. import _core
from .._core import Calibration
from ..api import SETUPS, calibrate
from ..errors import InvalidInputError
from .board import Board
from .detect import Detection, detect_images
from .intrinsics import Intrinsics, as_intrinsics, calibrate_intrinsics
from .poses import (
    AMBIGUITY_MIN_ANGLE_DEG,
    AMBIGUITY_THRESHOLD,
    MAX_REPROJECTION_PX,
    MIN_POINTS,
    ImagePose,
    estimate_poses,
    resolve_ambiguities,
)

#: How `refine_intrinsics` is read: "auto" lets BIC decide (docs/methods.md).
INTRINSICS_MODES = {"auto": "auto", True: "refine", False: "fixed", "refine": "refine", "fixed": "fixed"}


@dataclass
class VisionReport:
    """What happened to every image on the way to X."""

    images: List[ImagePose]  #: one per image, in the order given
    board: Board
    intrinsics: Intrinsics  #: as given, or calibrated from the images (then `.rms_px` is set)
    setup: str
    used: List[int] = field(default_factory=list)  #: indices of the images (and robot poses) calibrated on
    robust_outliers: List[int] = field(default_factory=list)  #: image indices the robust solver set aside
    #: image indices whose robot pose the pixel refinement set aside (far beyond the noise)
    pixel_outliers: List[int] = field(default_factory=list)
    #: the camera the pixel refinement ended with (refined intrinsics), else the one given or calibrated
    final_intrinsics: Optional[Intrinsics] = None
    #: wall time of each stage in seconds: "detection", "intrinsics" (when calibrated here), "poses" (PnP),
    #: "calibration" (the pose-based start and the pixel refinement)
    seconds: Dict[str, float] = field(default_factory=dict)
    #: per image, the board points found (or the error that said why not), for the chain reprojection
    detections: List[Any] = field(default_factory=list, repr=False)

    @property
    def rejected(self) -> List[Tuple[int, str, str]]:
        """(index, image, reason) of every image dropped with its robot pose."""
        return [(p.index, p.image, p.rejected or "") for p in self.images if not p.usable]

    @property
    def ambiguous(self) -> List[ImagePose]:
        return [p for p in self.images if p.ambiguous]

    @property
    def camera_poses(self) -> np.ndarray:
        """(M, 4, 4) camera_T_target of the images used, in order."""
        return np.stack([self.images[i].camera_T_target for i in self.used]) if self.used else np.zeros((0, 4, 4))

    def to_dict(self) -> Dict[str, Any]:
        return {"board": str(self.board), "setup": self.setup, "intrinsics": self.intrinsics.to_dict(),
                "used": list(self.used),
                "rejected": [{"index": i, "image": im, "reason": r} for i, im, r in self.rejected],
                "robust_outliers": list(self.robust_outliers), "pixel_outliers": list(self.pixel_outliers),
                "final_intrinsics": None if self.final_intrinsics is None else self.final_intrinsics.to_dict(),
                "images": [p.to_dict() for p in self.images]}

    def summary(self) -> str:
        lines = [f"board: {self.board.describe()}", f"intrinsics: {self.intrinsics.summary()}",
                 f"images: {len(self.images)} given, {len(self.used)} used, {len(self.rejected)} rejected"]
        lines += ["  " + p.summary() for p in self.images]
        if self.robust_outliers:
            lines.append(f"robust solver set aside images {self.robust_outliers}")
        if self.pixel_outliers:
            lines.append(f"pixel refinement set aside the robot poses of images {self.pixel_outliers}")
        return "\n".join(lines)


def _robot_poses(robot_poses: Any, n_images: int) -> np.ndarray:
    try:
        robot = np.asarray(robot_poses, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError("robot_poses: expected an (N, 4, 4) array of base_T_flange in metres") from None
    if robot.ndim != 3 or robot.shape[1:] != (4, 4):
        raise InvalidInputError(f"robot_poses: shape {robot.shape}, expected (N, 4, 4) base_T_flange in metres")
    if len(robot) != n_images:
        raise InvalidInputError(f"robot_poses: {len(robot)} poses for {n_images} images; image i must be taken at "
                                "robot pose i (pass them in the same order)")
    return robot


def calibrate_from_images(image_paths: Sequence[Union[str, Path]], robot_poses: Any, board: Any,
                          intrinsics: Any = None, *, setup: str, refine_markers: bool = True,
                          min_points: int = MIN_POINTS, show_progress: bool = False, strict: bool = False,
                          **options: Any) -> Tuple[Calibration, VisionReport]:
    """Hand-eye calibration from board images: (Calibration, VisionReport).

    image_paths[i] pairs with robot_poses[i] (base_T_flange, (N, 4, 4), metres). `board` is a spec
    such as "charuco:5x7:0.036195:0.018256:DICT_6X6_250" (see board.py) or a Board. `intrinsics`
    is a YAML/JSON file (OpenCV or ROS camera_info), an Intrinsics, a dict or (K, dist); None
    calibrates them from the same images, with the lens model `camera_model` ("pinhole" or
    "fisheye"); "refine" calibrates them from the images and refines them with X and Y.
    `setup` is "eye_in_hand" or "eye_to_hand" (required). `show_progress` shows the detection's
    progress on stderr; `strict=True` raises on the first image that fails instead of dropping it.
    The board is detected in every image (detect.py), then `calibrate_from_detections` takes over
    with the other `options`."""
    _check_setup(setup)
    if isinstance(image_paths, (str, Path)):
        raise InvalidInputError("image_paths: expected a list of image files (one per robot pose), got one path")
    paths = [str(p) for p in image_paths]
    robot = _robot_poses(robot_poses, len(paths))
    board = Board.parse(board)
    clock = time.perf_counter()
    detections: List[Union[Detection, InvalidInputError]] = detect_images(
        paths, board, refine_markers=refine_markers, min_points=min_points, show_progress=show_progress)
    seconds = {"detection": time.perf_counter() - clock}
    return calibrate_from_detections(detections, robot, board, intrinsics, setup=setup, image_paths=paths,
                                     min_points=min_points, strict=strict, _seconds=seconds, **options)


def calibrate_from_detections(detections: Sequence[Union[Detection, InvalidInputError]], robot_poses: Any, board: Any,
                              intrinsics: Any = None, *, setup: str, pixels: Any = None,
                              refine_intrinsics: Union[str, bool] = "auto",
                              max_reprojection_px: float = MAX_REPROJECTION_PX, min_points: int = MIN_POINTS,
                              ambiguity_threshold: float = AMBIGUITY_THRESHOLD,
                              ambiguity_min_angle_deg: float = AMBIGUITY_MIN_ANGLE_DEG,
                              resolve_ambiguous: bool = True, reject_ambiguous: bool = False,
                              intrinsics_flags: int = 0, camera_model: str = "pinhole", strict: bool = False,
                              image_paths: Optional[Sequence[Union[str, Path]]] = None,
                              _seconds: Optional[Dict[str, float]] = None,
                              **calibrate_kwargs: Any) -> Tuple[Calibration, VisionReport]:
    """Hand-eye calibration from the board's points found in each image (a Detection per image, as
    `detect_images` gives them, or the error that says why an image has none): (Calibration,
    VisionReport). detections[i] pairs with robot_poses[i].

    `pixels`: None or True (the default) refines X and Y from the pixels (module docstring), a dict
    gives its settings (handeye.PIXEL_KEYS), False keeps the pose-based answer.
    `refine_intrinsics`: "auto" (refine them with X and Y only when the pixels call for it, by
    BIC), True or False. Images that fail (no board, too few points, reprojection RMS above
    `max_reprojection_px`, wrong size) are dropped with their robot poses; `strict=True` raises on
    the first instead. Ambiguous planar poses (see poses.py) are checked against the other images'
    robot poses when `resolve_ambiguous`; `reject_ambiguous` drops the ambiguous images this could
    not settle. Everything else (`method`, `robust`, `refine`, ...) goes to handeye.calibrate (the
    pose-based answer, and the pixel refinement's start)."""
    _check_setup(setup)
    detections = list(detections)
    robot = _robot_poses(robot_poses, len(detections))
    paths = ([str(p) for p in image_paths] if image_paths is not None
             else [d.image if isinstance(d, Detection) else f"image {i}" for i, d in enumerate(detections)])
    board = Board.parse(board)
    if isinstance(intrinsics, str) and intrinsics == "refine":
        intrinsics, refine_intrinsics = None, True
    settings = _pixel_settings(pixels, _intrinsics_mode(refine_intrinsics))
    intr = None if intrinsics is None else as_intrinsics(intrinsics)
    seconds: Dict[str, float] = dict(_seconds or {})
    clock = time.perf_counter()
    if strict:
        _raise_first(detections)
    if intr is None:
        intr = calibrate_intrinsics(paths, board, flags=intrinsics_flags, detections=detections, model=camera_model)
        seconds["intrinsics"], clock = time.perf_counter() - clock, time.perf_counter()
    poses = estimate_poses(paths, board, intr, max_reprojection_px=max_reprojection_px, min_points=min_points,
                           ambiguity_threshold=ambiguity_threshold, ambiguity_min_angle_deg=ambiguity_min_angle_deg,
                           detections=detections)
    if strict:
        for p in poses:
            if not p.usable:
                raise InvalidInputError(p.rejected)
    if resolve_ambiguous:
        resolve_ambiguities(poses, robot, setup, **{k: v for k, v in calibrate_kwargs.items()
                                                    if k in ("method", "inner_method", "pairs")})
    if reject_ambiguous:
        for p in poses:
            if p.usable and p.ambiguous and p.resolution not in ("switched", "confirmed"):
                p.rejected = (f"{p.image}: ambiguous pose (ratio {p.ambiguity_ratio:.2f}) that the robot poses did "
                              "not settle, and reject_ambiguous=True")
    seconds["poses"], clock = time.perf_counter() - clock, time.perf_counter()
    report = VisionReport(poses, board, intr, setup, detections=detections, seconds=seconds)
    report.used = [p.index for p in poses if p.usable]
    if len(report.used) < 3:
        reasons = "; ".join(r for _, _, r in report.rejected) or "none"
        raise InvalidInputError(f"calibrate_from_images: {len(report.used)} of {len(paths)} images gave a usable "
                                f"camera pose, at least 3 are needed. Rejected: {reasons}")
    report.final_intrinsics = intr
    if settings is None:
        cal = calibrate(robot[report.used], report.camera_poses, setup=setup, **calibrate_kwargs)
    else:
        points = [detections[i] for i in report.used]
        cal = _core.calibrate_pixels(robot[report.used], report.camera_poses, [d.object_points for d in points],
                                     [d.image_points.reshape(-1, 2) for d in points], intr.K, intr.dist,
                                     setup=setup, camera_model=intr.model, pixels=settings, **calibrate_kwargs)
        fit = cal.reprojection
        report.pixel_outliers = [report.used[k] for k, v in enumerate(fit["views"]) if not v["used"]]
        if fit["intrinsics_refined"]:
            report.final_intrinsics = Intrinsics(np.array(fit["camera_matrix"]), np.array(fit["distortion"]),
                                                 intr.image_size, f"{intr.source}, refined with X and Y",
                                                 model=intr.model)
    seconds["calibration"] = time.perf_counter() - clock
    if cal.robust is not None:  # the pose-based RANSAC's verdict (the start, when the pixels had the last word)
        report.robust_outliers = [report.used[k] for k, ok in enumerate(np.asarray(cal.robust.pose_inliers)) if not ok]
    return cal, report


def _check_setup(setup: Any) -> None:
    if setup not in SETUPS:
        raise InvalidInputError(f"setup: {setup!r} is not known; use \"eye_in_hand\" or \"eye_to_hand\"")


def _intrinsics_mode(refine_intrinsics: Any) -> str:
    try:
        return INTRINSICS_MODES[refine_intrinsics]
    except (KeyError, TypeError):
        raise InvalidInputError(f"refine_intrinsics: {refine_intrinsics!r} is not known; use \"auto\", True or "
                                "False") from None


def _pixel_settings(pixels: Any, mode: str) -> Optional[Dict[str, Any]]:
    """The pixel refinement's settings, or None for the pose-based answer."""
    if pixels is False:
        return None
    if pixels is None or pixels is True:
        return {"intrinsics": mode}
    if not isinstance(pixels, dict):
        raise InvalidInputError(f"pixels: {pixels!r} is not None, a bool or a dict of settings (handeye.PIXEL_KEYS)")
    return {"intrinsics": mode, **pixels}


def _raise_first(detections: Sequence[Union[Detection, InvalidInputError]]) -> None:
    for d in detections:
        if not isinstance(d, Detection):
            raise d


def camera_poses_from_images(image_paths: Sequence[Union[str, Path]], board: Any, intrinsics: Any = None, *,
                             robot_poses: Optional[Any] = None, setup: Optional[str] = None,
                             **options: Any) -> Tuple[List[ImagePose], Intrinsics]:
    """camera_T_target per image without calibrating X: (ImagePoses, the intrinsics used). With
    `robot_poses` (and then `setup`, required), ambiguous poses are checked against them as in
    calibrate_from_images."""
    paths = [str(p) for p in image_paths]
    board = Board.parse(board)
    keys = ("max_reprojection_px", "min_points", "ambiguity_threshold", "ambiguity_min_angle_deg")
    unknown = set(options) - set(keys) - {"refine_markers", "intrinsics_flags", "camera_model"}
    if unknown:
        raise InvalidInputError(f"camera_poses_from_images: unknown options {sorted(unknown)}")
    detections = detect_images(paths, board, refine_markers=options.get("refine_markers", True),
                               min_points=options.get("min_points", MIN_POINTS))
    intr = calibrate_intrinsics(paths, board, flags=options.get("intrinsics_flags", 0), detections=detections,
                                model=options.get("camera_model", "pinhole")) \
        if intrinsics is None else as_intrinsics(intrinsics)
    poses = estimate_poses(paths, board, intr, detections=detections, **{k: options[k] for k in keys if k in options})
    if robot_poses is not None:
        if setup is None:
            raise InvalidInputError("camera_poses_from_images: robot_poses were given without setup; pass "
                                    "setup=\"eye_in_hand\" (camera on the flange) or \"eye_to_hand\" (camera fixed)")
        resolve_ambiguities(poses, _robot_poses(robot_poses, len(paths)), setup)
    return poses, intr
