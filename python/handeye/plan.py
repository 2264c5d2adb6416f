"""The next best pose (docs/next_pose.md): which robot poses to record next so that X is determined
fastest, chosen by the information they would add (Yang, Rebello, Waslander 2023,
arXiv 2303.06766).

>>> s = handeye.suggest_poses(robot, camera, candidates, setup="eye_in_hand", k=3)   # doctest: +SKIP
>>> candidates[s.indices[0]]         # the robot pose to go to next                  # doctest: +SKIP
>>> s.predicted_sigma_rotation_deg   # (3, 3): X's sigma predicted after each pose    # doctest: +SKIP

The planning is the Rust core's (crates/handeye/src/plan/: D-optimal on X's covariance, greedy;
before the poses determine X, the spread of the robot's rotation axes, spread.rs); this module adds
the visibility filter (the predicted view must hold the whole board at a usable angle), the
candidate generators and the result's dataclass.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Optional, Tuple

import numpy as np

from . import _core
from .errors import DegenerateMotionError, InvalidInputError, WeakDataWarning
from .rotations import rotation_matrix

CRITERION = ("D-optimal on X: each pose chosen greedily to shrink log det of X's 6x6 covariance most "
             "(units-free; Y is a nuisance)")
SPREAD_CRITERION = ("rotation-axis spread: the poses so far do not determine X ({reason}), so each pose is chosen "
                    "greedily to widen the spread of the robot's rotation axes (the eigenvalues, smallest first, of "
                    "the scatter of sin(angle/2) * axis over every pair of poses); no sigma is predicted until X is "
                    "determined")


@dataclass(frozen=True)
class Suggestion:
    """The poses `suggest_poses` picks, best first, and what it predicts."""

    indices: np.ndarray  #: (k,) int: indices into the candidates
    poses: np.ndarray  #: (k, 4, 4) base_T_flange of the suggested candidates
    predicted_sigma_rotation_deg: np.ndarray  #: (k, 3) X's 1 sigma per axis predicted after each pose, in order
    predicted_sigma_translation_mm: np.ndarray  #: (k, 3)
    sigma_rotation_deg: np.ndarray  #: (3,) X's 1 sigma now (the calibration's)
    sigma_translation_mm: np.ndarray  #: (3,)
    gains: np.ndarray  #: (k,) reduction of log det of X's covariance by each pose (nats)
    #: (k, 4, 4) camera_T_target predicted for each suggested pose; None while X is not determined
    camera_poses: Optional[np.ndarray]
    visible: Optional[np.ndarray] = None  #: (M,) bool: candidates that passed the visibility filter
    #: (3,) X's 1 sigma now as the planner predicts it (the start of predicted_sigma_*)
    planned_sigma_rotation_deg: Optional[np.ndarray] = None
    planned_sigma_translation_mm: Optional[np.ndarray] = None  #: (3,)
    criterion: str = CRITERION
    #: False while the poses so far do not determine X: the poses are then chosen to spread the robot's
    #: rotation axes (SPREAD_CRITERION), every sigma is inf and every gain 0
    x_determined: bool = True
    #: (k, 3) while X is not determined: the eigenvalues (ascending) of the robot motions' axis scatter
    #: sum v v^T, v = sin(angle / 2) * axis, after each suggested pose
    axis_spread: Optional[np.ndarray] = None


def candidate_poses(start: Any, *, rotation_deg: float = 25.0, translation_mm: float = 100.0, count: int = 500,
                    seed: int = 0, pivot: Any = None) -> np.ndarray:
    """(count, 4, 4) seeded robot poses around `start` (base_T_flange, (4, 4)): each rotated about
    a random axis of the flange frame by an angle uniform from 0 to `rotation_deg` and shifted in
    the base frame by up to `translation_mm` along each axis: the region easy_handeye's fixed
    pattern samples (+-25 deg, +-10 cm), for `suggest_poses` to choose from. With `pivot` (a point
    in the flange frame, metres; e.g. `target_pivot(...)`), the rotations turn the flange about it,
    so that a target there stays in view."""
    if pivot is not None:
        try:
            pivot = [float(v) for v in np.asarray(pivot, dtype=float).reshape(3)]
        except (TypeError, ValueError):
            raise InvalidInputError(f"pivot: expected a point (x, y, z) in the flange frame, got {pivot!r}") from None
    return _core.candidate_poses(start, rotation_deg=float(rotation_deg), translation_mm=float(translation_mm),
                                 count=int(count), seed=int(seed), pivot=pivot)


def target_pivot(setup: str, X: Any, camera_T_target: Any) -> np.ndarray:
    """(3,) the target's origin in the flange frame, as a pivot for `candidate_poses`: seen in the
    view camera_T_target with X (eye-in-hand, X = flange_T_camera: X @ camera_T_target's origin),
    or carried by the flange (eye-to-hand: pass Y = flange_T_target as camera_T_target and None
    as X)."""
    c = np.asarray(camera_T_target, dtype=float)
    if setup == "eye_to_hand":
        return c[:3, 3].copy()
    return (np.asarray(X, dtype=float) @ c)[:3, 3].copy()


def easy_handeye_poses(start: Any, *, rotation_deg: float = 25.0, translation_m: float = 0.1) -> np.ndarray:
    """(17, 4, 4) easy_handeye's fixed calibration pattern around `start` (base_T_flange), as its
    calibration_movements computes it: rotations of +-rotation_deg and +-rotation_deg/2 about each
    axis of the flange frame (12 poses), then shifts of the start pose in the base frame by
    +-translation/2 along x, +-translation along y and +translation/3 along z (5 poses)."""
    start = np.asarray(start, dtype=float)
    if start.shape != (4, 4) or not np.all(np.isfinite(start)):
        raise InvalidInputError(f"start: expected a finite (4, 4) pose, got shape {start.shape}")
    out = []
    for angle in (math.radians(rotation_deg), math.radians(rotation_deg) / 2):
        for axis in np.eye(3):
            for sign in (1.0, -1.0):
                pose = start.copy()
                pose[:3, :3] = start[:3, :3] @ rotation_matrix(axis * sign * angle)
                out.append(pose)
    d = float(translation_m)
    for shift in ([d / 2, 0, 0], [-d / 2, 0, 0], [0, d, 0], [0, -d, 0], [0, 0, d / 3]):
        pose = start.copy()
        pose[:3, 3] += shift
        out.append(pose)
    return np.array(out)


def board_outline(board: Any) -> np.ndarray:
    """(P, 3) target-frame points that must all be in view: the corners of a board's pattern (a
    handeye.vision.Board or its spec string), or the points given."""
    if isinstance(board, np.ndarray) or isinstance(board, (list, tuple)):
        pts = np.asarray(board, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.all(np.isfinite(pts)):
            raise InvalidInputError(f"board: expected (P, 3) finite target-frame points in metres, got shape "
                                    f"{pts.shape}")
        return pts
    from .vision.board import Board

    b = board if isinstance(board, Board) else Board.parse(board)
    pts = b.object_points()
    (x0, y0), (x1, y1) = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    return np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])


def _camera(intrinsics: Any, image_size: Optional[Tuple[int, int]]):
    """(K, dist or None, model, (w, h)) from the arguments."""
    from .vision.intrinsics import Intrinsics, as_intrinsics

    arr = None if isinstance(intrinsics, (Intrinsics, str, dict, tuple, list)) else np.asarray(intrinsics, float)
    if arr is not None and arr.shape == (3, 3):
        intr = Intrinsics(arr, np.zeros(5), source="given K")
    else:
        intr = as_intrinsics(intrinsics)
    size = image_size if image_size is not None else intr.image_size
    if size is None:
        raise InvalidInputError("suggest_poses: the visibility filter needs the image size: pass image_size=(width, "
                                "height) in pixels (or intrinsics that state it)")
    try:
        w, h = (float(v) for v in size)
    except (TypeError, ValueError):
        raise InvalidInputError(f"image_size: expected (width, height) in pixels, got {size!r}") from None
    if not (w > 0 and h > 0):
        raise InvalidInputError(f"image_size: expected positive (width, height), got {size!r}")
    return intr, (w, h)


def visible_views(camera_T_target: np.ndarray, intrinsics: Any, image_size: Optional[Tuple[int, int]], board: Any,
                  *, max_view_angle_deg: float = 60.0, facing: float = 0.0) -> np.ndarray:
    """(M,) bool: which predicted views camera_T_target (M, 4, 4) hold every board point in front of
    the camera and inside the image, with the board's normal within `max_view_angle_deg` of the line
    of sight. facing: +1 or -1 requires the board's z axis to point away from (+1) or towards (-1)
    the camera, as in the views recorded (0: either side)."""
    intr, (w, h) = _camera(intrinsics, image_size)
    pts = board_outline(board)
    poses = np.asarray(camera_T_target, dtype=float)
    r, t = poses[:, :3, :3], poses[:, :3, 3]
    cam = np.einsum("mij,pj->mpi", r, pts) + t[:, None, :]  # (M, P, 3)
    in_front = np.all(cam[:, :, 2] > 1e-3, axis=1)
    ok = in_front.copy()
    distorted = intr.model != "pinhole" or np.any(intr.dist != 0)
    for m in np.flatnonzero(in_front):
        if distorted:
            from .vision._cv import cv2_module

            rvec, _ = cv2_module("projecting the board through distorted intrinsics").Rodrigues(r[m])
            px = intr.project(pts, rvec, t[m])
        else:
            uvw = cam[m] @ intr.K.T
            px = uvw[:, :2] / uvw[:, 2:3]
        ok[m] = bool(np.all((px[:, 0] >= 0) & (px[:, 0] <= w) & (px[:, 1] >= 0) & (px[:, 1] <= h)))
    centre = cam.mean(axis=1)
    sight = centre / np.linalg.norm(centre, axis=1, keepdims=True)
    cos = np.einsum("mi,mi->m", r[:, :, 2], sight)
    ok &= np.abs(cos) >= math.cos(math.radians(max_view_angle_deg))
    if facing:
        ok &= np.sign(cos) == np.sign(facing)
    return ok


def facing_of(camera_T_target: np.ndarray) -> float:
    """+1 when the recorded views see the board with its z axis pointing away from the camera
    (OpenCV's boards), -1 when towards it, 0 when there are none."""
    poses = np.asarray(camera_T_target, dtype=float).reshape(-1, 4, 4)
    if len(poses) == 0:
        return 0.0
    t = poses[:, :3, 3]
    cos = np.einsum("mi,mi->m", poses[:, :3, 2], t / np.linalg.norm(t, axis=1, keepdims=True))
    return float(np.sign(np.median(cos)))


def plan_from_model(model: Any, recorded_robot_poses: Any, candidates: Any, *, k: int = 1,
                    intrinsics: Any = None, image_size: Optional[Tuple[int, int]] = None, board: Any = None,
                    max_view_angle_deg: float = 60.0, recorded_camera_poses: Any = None,
                    planning_noise: str = "calibration") -> Suggestion:
    """`suggest_poses` from a model (handeye._core.PoseModel: a Calibrator's, or
    handeye._core.pose_model's) and the robot poses (N, 4, 4) it was estimated from."""
    cands = _candidates(candidates)
    _check_k(k)
    predicted = model.predicted_camera_poses(cands)
    visible = None
    if visibility_asked(intrinsics, image_size, board):
        if intrinsics is None or board is None:
            raise InvalidInputError("suggest_poses: the visibility filter needs intrinsics=, image_size= (unless the "
                                    "intrinsics state it) and board= (a board spec such as 'charuco:5x7:0.036:0.018:"
                                    "DICT_6X6_250', or its (P, 3) corner points in the target frame)")
        facing = facing_of(recorded_camera_poses) if recorded_camera_poses is not None else 0.0
        visible = visible_views(predicted, intrinsics, image_size, board, max_view_angle_deg=max_view_angle_deg,
                                facing=facing)
    allowed = None if visible is None else [bool(v) for v in visible]
    d = model.suggest(recorded_robot_poses, cands, int(k), allowed, planning_noise)
    idx = np.array(d["indices"], dtype=np.int64)
    return Suggestion(
        indices=idx,
        poses=cands[idx],
        predicted_sigma_rotation_deg=np.asarray(d["predicted_sigma_rotation_deg"]),
        predicted_sigma_translation_mm=np.asarray(d["predicted_sigma_translation_mm"]),
        sigma_rotation_deg=np.asarray(d["sigma_rotation_deg"]),
        sigma_translation_mm=np.asarray(d["sigma_translation_mm"]),
        gains=np.asarray(d["gains"]),
        camera_poses=predicted[idx],
        visible=visible,
        planned_sigma_rotation_deg=np.asarray(d["planned_sigma_rotation_deg"]),
        planned_sigma_translation_mm=np.asarray(d["planned_sigma_translation_mm"]),
    )


def visibility_asked(intrinsics: Any = None, image_size: Any = None, board: Any = None, **_: Any) -> bool:
    """Whether the visibility filter's arguments were given (any of them)."""
    return intrinsics is not None or image_size is not None or board is not None


def _candidates(candidates: Any) -> np.ndarray:
    try:
        cands = np.asarray(candidates, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError("candidates: expected an (M, 4, 4) array of base_T_flange poses") from None
    return cands[None] if cands.ndim == 2 and cands.shape == (4, 4) else cands


def _check_k(k: Any) -> None:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise InvalidInputError(f"k: expected a positive integer, got {k!r}")


#: What the core's refusals say when the motions are too few or rotate too alike to determine X:
#: fewer than three poses or two rotating motions, parallel axes, or an error bar past its limit.
GEOMETRIC_REFUSALS = ("need at least", "all rotation axes are parallel", "rotate the camera by more than",
                      "the data cannot determine X")
#: Refusals that spreading the rotation axes does not cure, even when they quote one of the above.
OTHER_REFUSALS = ("length scale is undetermined", "two groups of poses")


def too_few_or_too_alike(message: str) -> bool:
    """Whether a DegenerateMotionError's message says the motions are too few or too alike to
    determine X, which the rotation-axis spread answers (and not that the data disagree)."""
    return any(m in message for m in GEOMETRIC_REFUSALS) and not any(m in message for m in OTHER_REFUSALS)


def spread_suggestion(recorded_robot_poses: Any, candidates: Any, *, setup: str, k: int = 1, reason: str = "",
                      visibility_asked: bool = False) -> Suggestion:
    """The k candidates that best spread the robot's rotation axes over the recorded robot poses (at
    least one): the first poses, before they determine X (crates/handeye/src/plan/spread.rs).
    `suggest_poses` and `Calibrator.suggest_poses` answer with it while X is not determined."""
    cands = _candidates(candidates)
    _check_k(k)
    if visibility_asked:
        warnings.warn("suggest_poses: the poses so far do not determine X, so the views of the candidates cannot be "
                      "predicted and the visibility filter is not applied; check that the target is in view at each "
                      "suggested pose (candidates turning about the target, candidate_poses(pivot=...), keep it there)",
                      WeakDataWarning, stacklevel=3)
    d = _core.spread_poses(recorded_robot_poses, cands, setup=setup, k=int(k))
    idx = np.array(d["indices"], dtype=np.int64)
    inf = np.full((len(idx), 3), np.inf)
    return Suggestion(
        indices=idx,
        poses=cands[idx],
        predicted_sigma_rotation_deg=inf.copy(),
        predicted_sigma_translation_mm=inf.copy(),
        sigma_rotation_deg=np.full(3, np.inf),
        sigma_translation_mm=np.full(3, np.inf),
        gains=np.zeros(len(idx)),
        camera_poses=None,
        criterion=SPREAD_CRITERION.format(reason=reason.rstrip(".") or "too few poses"),
        x_determined=False,
        axis_spread=np.asarray(d["spread"]),
    )


def suggest_poses(robot_poses: Any, camera_poses: Any, candidates: Any, *, setup: str, k: int = 1,
                  intrinsics: Any = None, image_size: Optional[Tuple[int, int]] = None, board: Any = None,
                  max_view_angle_deg: float = 60.0, planning_noise: str = "calibration", **options: Any) -> Suggestion:
    """The k candidate robot poses (base_T_flange, (M, 4, 4)) to record next, best first.

    The poses so far (robot_poses, camera_poses: (N, 4, 4) as for `calibrate`, with its **options)
    are calibrated; for each candidate, X and Y predict the camera pose it would see, and the
    refinement's Jacobian there with the noise model's weight gives the information it would add.
    The poses are picked greedily by D-optimality on X (see Suggestion.criterion), each with the
    information of those before it; `predicted_sigma_*` is X's sigma predicted after each.
    planning_noise: "calibration" (default) takes the calibration's noise model as the poses'
    noise (the covariance is the inverse information); "typical" predicts the covariance of
    calibrate's estimator (its weights) under the typical anisotropic noise of real poses
    (crates/handeye/src/plan/mod.rs, typical_noise) at the measured level while the calibration's noise
    is one rotation and one translation variance (below 12 poses): a sandwich, whose sigmas match
    calibrate's errors below 12 poses better, but whose choice is not better (docs/next_pose.md).

    With intrinsics (a 3x3 K, an Intrinsics, a file, or what handeye.vision.as_intrinsics takes),
    image_size (width, height) and board (a board spec or its (P, 3) corners in the target frame),
    only candidates whose predicted view holds the whole board inside the image, in front of the
    camera, on the side recorded so far and within max_view_angle_deg of face-on are considered.

    While the poses so far do not determine X (one or two poses, rotations about one axis, or an
    error bar past calibrate's limit), the suggestion spreads the robot's rotation axes instead
    (`spread_suggestion`, x_determined False, sigmas inf): guidance can start from the first pose.
    The visibility filter needs X's prediction of the views and is not applied then
    (WeakDataWarning).

    Raises InvalidInputError for bad poses or options, no recorded pose, or fewer usable candidates
    than k; DegenerateMotionError for refusals more rotation would not cure (two groups of poses
    describing two X, a camera scale the motions cannot give).
    """
    try:
        model = _core.pose_model(robot_poses, camera_poses, setup=setup, **options)
    except DegenerateMotionError as exc:
        if not too_few_or_too_alike(str(exc)):
            raise  # bad data (two groups of poses, a lost camera scale): more rotation does not help
        return spread_suggestion(robot_poses, candidates, setup=setup, k=k, reason=str(exc).split(";")[0],
                                 visibility_asked=visibility_asked(intrinsics, image_size, board))
    return plan_from_model(model, robot_poses, candidates, k=k, intrinsics=intrinsics, image_size=image_size,
                           board=board,
                           max_view_angle_deg=max_view_angle_deg, recorded_camera_poses=camera_poses,
                           planning_noise=planning_noise)


__all__ = ["Suggestion", "suggest_poses", "plan_from_model", "spread_suggestion", "too_few_or_too_alike",
           "candidate_poses", "easy_handeye_poses", "target_pivot", "visible_views", "board_outline", "facing_of",
           "CRITERION", "SPREAD_CRITERION"]
