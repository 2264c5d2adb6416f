"""camera_T_target per image: PnP on the detected board, its quality, and the planar-pose ambiguity.

For every image: the board is detected (detect.py); cv2.solvePnPGeneric with SOLVEPNP_IPPE gives
the two poses a planar target admits; both are refined with cv2.solvePnPRefineLM (reprojection
error, Levenberg-Marquardt) and the one with the lower RMS reprojection error is kept. The
ambiguity ratio is kept RMS / other RMS: near 0 the view is unambiguous, near 1 both poses explain
the image about equally well (a small or distant board seen nearly face-on); if refining the
other pose leads back to the kept one there is a single minimum, and the ratio is taken against
the other pose as IPPE gave it. An image is flagged
ambiguous when the ratio exceeds `ambiguity_threshold` (default 0.8) and the two poses differ by
more than `ambiguity_min_angle_deg` (default 0.1 deg; closer poses are the same for hand-eye use).

With robot poses, `resolve_ambiguities` checks each ambiguous image against the others: a
calibration on the unambiguous images predicts the camera pose of the ambiguous one, and the IPPE
solution nearer that prediction is kept (ImagePose.note says what was done and with what margin).

Rejections (`ImagePose.rejected`, a sentence naming the image): the image is missing or
unreadable, the board is not found, fewer than `min_points` points (or only collinear ones), the
image size differs from the intrinsics', or the RMS reprojection error exceeds
`max_reprojection_px` (default 2 px).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from ..api import calibrate
from ..errors import HandEyeError, InvalidInputError
from ._cv import cv2_module
from .detect import MIN_POINTS, Detection, detect_images
from .intrinsics import Intrinsics, as_intrinsics

MAX_REPROJECTION_PX = 2.0
AMBIGUITY_THRESHOLD = 0.8
AMBIGUITY_MIN_ANGLE_DEG = 0.1


@dataclass
class PoseEstimate:
    """The PnP result for one set of correspondences."""

    camera_T_target: np.ndarray  #: 4x4, metres
    rms_px: float  #: RMS reprojection error of the kept pose
    max_px: float  #: largest reprojection error of the kept pose
    points: int
    alternative: Optional[np.ndarray]  #: the other IPPE pose (refined), if there was one
    alternative_rms_px: Optional[float]
    alternative_max_px: Optional[float]
    ambiguity_ratio: Optional[float]  #: rms_px / alternative_rms_px (0: unambiguous .. 1: equally good)
    solution_angle_deg: Optional[float]  #: rotation between the two poses
    ambiguous: bool
    single_minimum: bool = False  #: the other IPPE pose converged to this one when refined (then
    #: `alternative` is that pose as IPPE gave it, unrefined)


@dataclass
class ImagePose:
    """One image's camera_T_target and its quality, or why it was rejected."""

    index: int  #: position in the list of images (and of robot poses)
    image: str
    camera_T_target: Optional[np.ndarray] = None  #: 4x4 metres; None if rejected
    rms_px: Optional[float] = None  #: RMS reprojection error, pixels
    max_px: Optional[float] = None  #: largest reprojection error, pixels
    points: int = 0  #: board points used
    markers: Optional[int] = None  #: ChArUco / ArUco markers found
    ambiguity_ratio: Optional[float] = None  #: see the module docstring
    ambiguous: bool = False
    solution_angle_deg: Optional[float] = None  #: rotation between the two IPPE poses
    alternative: Optional[np.ndarray] = field(default=None, repr=False)  #: the other IPPE pose
    alternative_rms_px: Optional[float] = None
    alternative_max_px: Optional[float] = None
    resolution: Optional[str] = None  #: ambiguous images: "switched", "confirmed", "undecided", "unresolved"
    rejected: Optional[str] = None  #: the reason, or None if the pose is usable
    note: str = ""  #: detection and ambiguity notes (what was done)

    @property
    def usable(self) -> bool:
        return self.rejected is None and self.camera_T_target is not None

    def to_dict(self) -> Dict[str, Any]:
        def mat(m):
            return None if m is None else np.asarray(m).tolist()
        return {"index": self.index, "image": self.image, "camera_T_target": mat(self.camera_T_target),
                "rms_px": self.rms_px, "max_px": self.max_px, "points": self.points, "markers": self.markers,
                "ambiguity_ratio": self.ambiguity_ratio, "ambiguous": self.ambiguous,
                "solution_angle_deg": self.solution_angle_deg, "alternative": mat(self.alternative),
                "alternative_rms_px": self.alternative_rms_px, "alternative_max_px": self.alternative_max_px,
                "resolution": self.resolution, "rejected": self.rejected, "note": self.note}

    def summary(self) -> str:
        if not self.usable:
            return f"[{self.index}] {self.image}: rejected: {self.rejected}"
        text = (f"[{self.index}] {self.image}: {self.points} points, RMS {self.rms_px:.3f} px (max {self.max_px:.2f})")
        if self.ambiguity_ratio is not None:
            text += f", ambiguity ratio {self.ambiguity_ratio:.3f}"
        if self.ambiguous:
            text += f" AMBIGUOUS ({self.resolution or 'unresolved'})"
        return text + (f"; {self.note}" if self.note else "")


# -- maths -------------------------------------------------------------------------------------------

def _transform(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    cv2 = cv2_module("pose estimation")
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3, 1))[0]
    T[:3, 3] = np.asarray(tvec, np.float64).reshape(3)
    return T


def rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra[:3, :3].T @ Rb[:3, :3]) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _errors(obj, img, rvec, tvec, intr: Intrinsics) -> np.ndarray:
    return np.linalg.norm(intr.project(obj, rvec, tvec) - img.reshape(-1, 2), axis=1)


def estimate_pose(object_points: Any, image_points: Any, intrinsics: Any, *,
                  ambiguity_threshold: float = AMBIGUITY_THRESHOLD,
                  ambiguity_min_angle_deg: float = AMBIGUITY_MIN_ANGLE_DEG) -> PoseEstimate:
    """camera_T_target from planar 3D points (z = 0, metres) and their pixels: IPPE's two
    solutions, each refined by Levenberg-Marquardt, the better kept (see the module docstring)."""
    cv2 = cv2_module("pose estimation")
    intr = as_intrinsics(intrinsics)
    obj = np.ascontiguousarray(np.asarray(object_points, np.float64).reshape(-1, 3))
    img = np.ascontiguousarray(np.asarray(image_points, np.float64).reshape(-1, 2))
    if len(obj) != len(img):
        raise InvalidInputError(f"estimate_pose: {len(obj)} object points but {len(img)} image points")
    if len(obj) < 4:
        raise InvalidInputError(f"estimate_pose: {len(obj)} points, PnP on a planar board needs at least 4")
    if np.ptp(obj[:, 2]) > 1e-9 * max(1.0, float(np.abs(obj).max())):
        raise InvalidInputError("estimate_pose: the object points are not planar (z must be constant); "
                                "IPPE is for planar boards")
    K, dist, pnp_img = intr.K, intr.dist, img
    if intr.model == "fisheye":
        # OpenCV's PnP knows only the pinhole model: solve on undistorted normalized coordinates
        # (an ideal camera, K = I); the errors below are still pixels of the fisheye model.
        K, dist, pnp_img = np.eye(3), np.zeros(5), np.ascontiguousarray(intr.normalized(img))
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, pnp_img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not n:
        raise InvalidInputError("estimate_pose: cv2.solvePnPGeneric (IPPE) found no pose")
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-10)
    solutions = []  # (rms, max, refined pose, rms, max and pose as IPPE gave it)
    for rvec, tvec in zip(rvecs[:n], tvecs[:n]):
        rvec = np.asarray(rvec, np.float64).reshape(3, 1).copy()
        tvec = np.asarray(tvec, np.float64).reshape(3, 1).copy()
        raw_err = _errors(obj, img, rvec, tvec, intr)
        raw = (float(np.sqrt(np.mean(raw_err ** 2))), float(raw_err.max()), _transform(rvec, tvec))
        rvec, tvec = cv2.solvePnPRefineLM(obj, pnp_img, K, dist, rvec, tvec, criteria=criteria)
        err = _errors(obj, img, rvec, tvec, intr)
        T = _transform(rvec, tvec)
        if T[2, 3] <= 0:  # behind the camera: not a physical solution
            continue
        solutions.append((float(np.sqrt(np.mean(err ** 2))), float(err.max()), T, raw))
    if not solutions:
        raise InvalidInputError("estimate_pose: every PnP solution puts the board behind the camera")
    solutions.sort(key=lambda s: s[0])
    rms, worst, T, _ = solutions[0]
    alt = alt_rms = alt_max = ratio = angle = None
    ambiguous = merged = False
    if len(solutions) > 1:
        alt_rms, alt_max, alt, raw = solutions[1]
        angle = rotation_angle_deg(T, alt)
        if angle <= ambiguity_min_angle_deg:
            # Refined, the other IPPE pose runs into this one: there is a single minimum, and the
            # ratio is taken against the other pose as IPPE gave it.
            merged = True
            alt_rms, alt_max, alt = max(raw, solutions[0][3], key=lambda s: s[0])
            angle = rotation_angle_deg(T, alt)
        ratio = rms / alt_rms if alt_rms > 0 else 1.0
        ambiguous = not merged and ratio > ambiguity_threshold and angle > ambiguity_min_angle_deg
    return PoseEstimate(T, rms, worst, len(obj), alt, alt_rms, alt_max, ratio, angle, ambiguous, merged)


def pose_from_detection(detection: Detection, intrinsics: Any, *, index: int = 0,
                        max_reprojection_px: float = MAX_REPROJECTION_PX,
                        ambiguity_threshold: float = AMBIGUITY_THRESHOLD,
                        ambiguity_min_angle_deg: float = AMBIGUITY_MIN_ANGLE_DEG) -> ImagePose:
    intr = as_intrinsics(intrinsics)
    out = ImagePose(index, detection.image, points=detection.points, markers=detection.markers,
                    note=detection.note)
    if intr.image_size is not None and tuple(intr.image_size) != tuple(detection.image_size):
        out.rejected = (f"{detection.image}: image is {detection.image_size[0]}x{detection.image_size[1]} px but the "
                        f"intrinsics are for {intr.image_size[0]}x{intr.image_size[1]} px")
        return out
    try:
        est = estimate_pose(detection.object_points, detection.image_points, intr,
                            ambiguity_threshold=ambiguity_threshold, ambiguity_min_angle_deg=ambiguity_min_angle_deg)
    except InvalidInputError as exc:
        out.rejected = f"{detection.image}: {str(exc).replace('estimate_pose: ', '')}"
        return out
    out.camera_T_target, out.rms_px, out.max_px = est.camera_T_target, est.rms_px, est.max_px
    out.alternative, out.alternative_rms_px, out.alternative_max_px = (est.alternative, est.alternative_rms_px,
                                                                       est.alternative_max_px)
    out.ambiguity_ratio, out.solution_angle_deg = est.ambiguity_ratio, est.solution_angle_deg
    out.ambiguous = est.ambiguous
    if est.ambiguous:
        out.note = _join(out.note, f"ambiguous: the other IPPE pose ({est.solution_angle_deg:.2f} deg away) has RMS "
                                   f"{est.alternative_rms_px:.3f} px against {est.rms_px:.3f} px; kept the lower")
    if est.rms_px > max_reprojection_px:
        out.rejected = (f"{detection.image}: RMS reprojection error {est.rms_px:.2f} px exceeds "
                        f"{max_reprojection_px:g} px (wrong intrinsics or board spec, blur, or a bad detection)")
    return out


def _join(a: str, b: str) -> str:
    return f"{a}; {b}" if a else b


def estimate_poses(image_paths: Sequence[Union[str, Path]], board: Any, intrinsics: Any, *,
                   max_reprojection_px: float = MAX_REPROJECTION_PX, min_points: int = MIN_POINTS,
                   ambiguity_threshold: float = AMBIGUITY_THRESHOLD,
                   ambiguity_min_angle_deg: float = AMBIGUITY_MIN_ANGLE_DEG, refine_markers: bool = True,
                   detections: Optional[Sequence[Union[Detection, Exception]]] = None) -> List[ImagePose]:
    """An ImagePose per image (in order); rejected images carry the reason instead of a pose."""
    intr = as_intrinsics(intrinsics)
    paths = [str(p) for p in image_paths]
    if detections is None:
        detections = detect_images(paths, board, refine_markers=refine_markers, min_points=min_points)
    out = []
    for i, (path, det) in enumerate(zip(paths, detections)):
        if not isinstance(det, Detection):
            out.append(ImagePose(i, path, rejected=str(det)))
        else:
            out.append(pose_from_detection(det, intr, index=i, max_reprojection_px=max_reprojection_px,
                                           ambiguity_threshold=ambiguity_threshold,
                                           ambiguity_min_angle_deg=ambiguity_min_angle_deg))
    return out


# -- ambiguity against the robot ---------------------------------------------------------------------

def _inverse(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _mean_transform(Ts: Sequence[np.ndarray]) -> np.ndarray:
    u, _, vt = np.linalg.svd(sum(T[:3, :3] for T in Ts))
    R = u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt
    out = np.eye(4)
    out[:3, :3] = R
    out[:3, 3] = np.mean([T[:3, 3] for T in Ts], axis=0)
    return out


def resolve_ambiguities(poses: List[ImagePose], robot_poses: Any, setup: str, *, min_reference: int = 3,
                        decisive: float = 1.5, **calibrate_kwargs: Any) -> List[ImagePose]:
    """Chooses, for each ambiguous usable image, the IPPE pose that agrees with the others.

    A calibration (handeye.calibrate with `calibrate_kwargs`) on the usable unambiguous images gives X
    and the constant of the closure (base_T_target eye-in-hand, flange_T_target eye-to-hand); from
    them and the image's robot pose follows a predicted camera_T_target. The IPPE pose whose
    rotation is nearer the prediction is kept if it is nearer by the factor `decisive`; otherwise
    the lower reprojection error stays. ImagePose.note records the distances and the choice. Changes
    `poses` in place and returns it."""
    robot = np.asarray(robot_poses, dtype=np.float64)
    if robot.ndim != 3 or robot.shape[1:] != (4, 4) or len(robot) != len(poses):
        raise InvalidInputError(f"resolve_ambiguities: robot_poses must be ({len(poses)}, 4, 4), got {robot.shape}")
    ambiguous = [p for p in poses if p.usable and p.ambiguous and p.alternative is not None]
    if not ambiguous:
        return poses
    reference = [p for p in poses if p.usable and not p.ambiguous]
    if len(reference) < min_reference:
        for p in ambiguous:
            p.resolution = "unresolved"
            p.note = _join(p.note, f"not resolved: only {len(reference)} unambiguous images to compare with "
                                   f"(need {min_reference})")
        return poses
    idx = [p.index for p in reference]
    cams = np.stack([p.camera_T_target for p in reference])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            X = np.asarray(calibrate(robot[idx], cams, setup=setup, **calibrate_kwargs).X)
    except HandEyeError as exc:
        for p in ambiguous:
            p.resolution = "unresolved"
            p.note = _join(p.note, f"not resolved: the calibration on the {len(reference)} unambiguous images "
                                   f"failed ({exc})")
        return poses
    if setup == "eye_in_hand":
        W = _mean_transform([robot[i] @ X @ c for i, c in zip(idx, cams)])
    else:
        W = _mean_transform([_inverse(robot[i]) @ X @ c for i, c in zip(idx, cams)])
    for p in ambiguous:
        if setup == "eye_in_hand":
            predicted = _inverse(X) @ _inverse(robot[p.index]) @ W
        else:
            predicted = _inverse(X) @ robot[p.index] @ W
        d_kept = rotation_angle_deg(p.camera_T_target, predicted)
        d_alt = rotation_angle_deg(p.alternative, predicted)
        where = f"robot consistency with {len(reference)} unambiguous images"
        if d_alt * decisive < d_kept:
            p.camera_T_target, p.alternative = p.alternative, p.camera_T_target
            p.rms_px, p.alternative_rms_px = p.alternative_rms_px, p.rms_px
            p.max_px, p.alternative_max_px = p.alternative_max_px, p.max_px
            p.resolution = "switched"
            p.note = _join(p.note, f"resolved by {where}: switched to the other IPPE pose ({d_alt:.2f} deg from the "
                                   f"predicted pose, against {d_kept:.2f} deg; its RMS is {p.rms_px:.3f} px)")
        elif d_kept * decisive < d_alt:
            p.resolution = "confirmed"
            p.note = _join(p.note, f"resolved by {where}: confirmed the kept pose ({d_kept:.2f} deg from the predicted "
                                   f"pose, against {d_alt:.2f} deg)")
        else:
            p.resolution = "undecided"
            p.note = _join(p.note, f"not resolved by {where}: both poses are about as far from the prediction "
                                   f"({d_kept:.2f} and {d_alt:.2f} deg); kept the lower reprojection error")
    return poses


def reprojection_errors(pose: ImagePose, detection: Detection, intrinsics: Intrinsics) -> np.ndarray:
    """Per-point reprojection errors (pixels) of an ImagePose against its detection."""
    cv2 = cv2_module("pose estimation")
    T = pose.camera_T_target
    rvec = cv2.Rodrigues(T[:3, :3])[0]
    return _errors(detection.object_points, detection.image_points, rvec, T[:3, 3], intrinsics)

