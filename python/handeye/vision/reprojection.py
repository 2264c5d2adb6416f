"""The board reprojected through the whole chain: for each image used, the robot pose and X (with
the fixed transform Y) predict camera_T_target, and the board's points are projected with that
predicted pose. Against the detected points this is the error a user of X will see in the image;
against the PnP error of the same image it separates the camera's own error (PnP) from the
robot's and X's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, List, Optional, Tuple

import numpy as np

from ..chain import fixed_transform, predicted_camera_poses
from ._cv import cv2_module
from .detect import Detection


@dataclass
class ChainReprojection:
    """One image: detected points and those the chain predicts."""

    index: int  #: the image's index among all images given
    image: str
    image_size: Tuple[int, int]  #: (width, height)
    detected_px: np.ndarray  #: (N, 2) detected board points
    predicted_px: np.ndarray  #: (N, 2) the same points projected with the chain's camera pose
    pnp_rms_px: Optional[float]  #: RMS of the image's own PnP pose, for comparison
    outlier: bool  #: its robot pose was set aside (by the pixel refinement, or the pose-based RANSAC without it)
    #: the chain's RMS with the starting (pose-based) X and Y, when the answer came from the pixels
    rms_before_px: Optional[float] = None

    @property
    def errors_px(self) -> np.ndarray:
        return np.linalg.norm(self.predicted_px - self.detected_px, axis=1)

    @property
    def rms_px(self) -> float:
        return float(np.sqrt(np.mean(self.errors_px ** 2)))

    @property
    def max_px(self) -> float:
        return float(np.max(self.errors_px))


def chain_reprojection(cal: Any, report: Any, robot_poses: Any) -> List[ChainReprojection]:
    """One ChainReprojection per image in `report.used` (a VisionReport from calibrate_from_images);
    `robot_poses` are the base_T_flange of those images, in the same order (robot[report.used])."""
    cv2 = cv2_module("the chain reprojection")
    robot = np.asarray(robot_poses, dtype=float)
    camera = report.camera_poses
    fixed = fixed_transform(cal, robot, camera)
    predicted = predicted_camera_poses(cal, robot, fixed)
    fit = getattr(cal, "reprojection", None)
    # The final word on a robot pose is the pixel refinement's, when it ran.
    outliers = set(report.pixel_outliers if fit is not None else report.robust_outliers)
    # The camera X and Y were fitted with (refined with them, when the pixel refinement did so).
    intr = report.final_intrinsics or report.intrinsics
    out = []
    for k, index in enumerate(report.used):
        det = report.detections[index] if index < len(report.detections) else None
        if not isinstance(det, Detection):
            continue
        T = predicted[k]
        rvec = cv2.Rodrigues(T[:3, :3])[0]
        proj = intr.project(det.object_points, rvec, T[:3, 3])
        before = fit["views"][k]["rms_start_px"] if fit is not None else None
        out.append(ChainReprojection(index, det.image, det.image_size, det.image_points,
                                     proj, report.images[index].rms_px, index in outliers, before))
    return out
