"""Simulated board views with a known truth, realistic noise included: a real arm's kinematics
(KinHEC's DH models, e.g. a UR5e) with an uncalibrated model (DH parameter errors: smooth,
pose-dependent robot errors, not independent draws), the board's points projected through the
true camera with pixel noise, and PnP poses from those pixels (so the camera pose errors have
PnP's real shape: depth worse than lateral, tilt traded against shift).

    views = simulate.board_views(seed=1, setup="eye_in_hand", n_views=15)
    views.robot_poses        # (N, 4, 4) base_T_flange as the robot reports them
    views.detections()       # one Detection per view, for handeye.vision.calibrate_from_detections
    views.X, views.Y          # the truth

Needs `kinhec` (the test and bench extras) for the arm and OpenCV for PnP.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np

from ..api import SETUPS
from ..errors import InvalidInputError
from ._cv import cv2_module
from .board import Board
from .detect import Detection
from .intrinsics import Intrinsics
from .poses import estimate_pose

#: A 1280 x 960 camera with a mild lens (pinhole, OpenCV's 5 coefficients).
DEFAULT_CAMERA = Intrinsics(np.array([[1000.0, 0.0, 641.5], [0.0, 1002.0, 478.2], [0.0, 0.0, 1.0]]),
                            np.array([-0.12, 0.09, 0.0004, -0.0003, -0.02]), (1280, 960), "simulated")


@dataclass
class BoardViews:
    """A simulated recording of board views with its truth."""

    setup: str
    board: Board
    intrinsics: Intrinsics  #: the true camera
    X: np.ndarray  #: (4, 4) true flange_T_camera (eye-in-hand) or base_T_camera (eye-to-hand)
    Y: np.ndarray  #: (4, 4) true base_T_target (eye-in-hand) or flange_T_target (eye-to-hand)
    robot_poses: np.ndarray  #: (N, 4, 4) base_T_flange as the robot reports them (nominal model)
    true_robot_poses: np.ndarray  #: (N, 4, 4) base_T_flange as it is
    true_camera_poses: np.ndarray  #: (N, 4, 4) camera_T_target as it is
    object_points: List[np.ndarray]  #: per view, (n, 3) board points seen (target frame, metres)
    image_points: List[np.ndarray]  #: per view, (n, 2) their noisy pixels
    joints: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 6)))  #: (N, dof) true joints

    def detections(self) -> List[Detection]:
        w, h = self.intrinsics.image_size
        return [Detection(f"view{i:02d}", self.image_points[i], self.object_points[i], None, (w, h))
                for i in range(len(self.object_points))]

    def camera_poses(self, intrinsics: Optional[Intrinsics] = None) -> np.ndarray:
        """(N, 4, 4) camera_T_target by PnP on each view's pixels (IPPE, then refined), with the true
        camera unless `intrinsics` is given."""
        intr = intrinsics or self.intrinsics
        return np.array([estimate_pose(o, u, intr).camera_T_target
                         for o, u in zip(self.object_points, self.image_points)])


def _look_at(eye: np.ndarray, target: np.ndarray, roll: float) -> np.ndarray:
    """A camera pose (world_T_camera) at `eye` whose optical axis (z) points at `target`."""
    z = target - eye
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll), np.sin(roll)
    R = np.column_stack([x, y, z]) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = eye
    return T


def _rotation(rng: np.random.Generator, angle: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _transform(R: np.ndarray, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def board_views(seed: int, setup: str = "eye_in_hand", n_views: int = 15, *,
                board: str = "chessboard:9x6:0.03", intrinsics: Optional[Intrinsics] = None,
                robot: str = "ur5e", dh_error: Tuple[float, float] = (2e-4, 2e-4),
                joint_noise_deg: float = 0.0, pixel_noise_px: float = 0.3,
                distance: Tuple[float, float] = (0.35, 0.7), tilt_deg: float = 35.0,
                min_points: int = 12) -> BoardViews:
    """A seeded recording of `n_views` board views.

    `dh_error` = (length std m, angle std rad) of the arm's DH parameters (an uncalibrated arm:
    its reported poses are off by smooth, pose-dependent errors; (0, 0) for an exact arm);
    `joint_noise_deg` adds independent encoder noise per view; `pixel_noise_px` is the detection
    noise (one sigma per coordinate). Eye-in-hand: the board lies on the table and the camera looks
    at it from `distance` metres, tilted up to `tilt_deg`; eye-to-hand: the camera stands in front
    of the arm and the board, on the flange, faces it from `distance`."""
    try:
        from kinhec import kinematics, robots
    except ImportError:  # pragma: no cover - kinhec is in the test and bench extras
        raise InvalidInputError("handeye.vision.simulate needs kinhec (pip install kinhec)") from None
    if setup not in SETUPS:
        raise InvalidInputError(f"setup: {setup!r} is not known; use \"eye_in_hand\" or \"eye_to_hand\"")
    rng = np.random.default_rng(seed)
    nominal = robots.get_robot(robot)
    true_arm = kinematics.perturbed_model(nominal, rng, dh_error[0], dh_error[1]) if any(dh_error) else nominal
    brd = Board.parse(board)
    intr = intrinsics or DEFAULT_CAMERA
    w, h = intr.image_size
    pts = brd.object_points()
    centre = pts.mean(axis=0)
    # The camera on the flange a little off its axis (eye-in-hand), or the board on the flange.
    offset = _transform(_rotation(rng, np.radians(10)), rng.uniform(-0.06, 0.06, 3) + np.array([0, 0, 0.08]))
    if setup == "eye_in_hand":
        X = offset  # flange_T_camera
        # The board on the table in front of the arm, face up (target z into the board: down).
        Y = _transform(np.diag([1.0, -1.0, -1.0]) @ _rotation(rng, np.radians(5)),
                       np.array([0.45, -0.1, 0.02]) - np.diag([1.0, -1.0, -1.0]) @ centre)
    else:
        Y = offset  # flange_T_target
        # The camera 1.1 m in front of the arm, looking back at its workspace.
        X = _look_at(np.array([1.1, 0.1, 0.55]), np.array([0.35, 0.0, 0.35]), rng.uniform(-0.3, 0.3))
    board_centre_world = (Y @ np.append(centre, 1.0))[:3] if setup == "eye_in_hand" else None
    robot_poses, true_poses, cameras, joints, objs, pixels = [], [], [], [], [], []
    q_seed = np.asarray(nominal.home_q, dtype=float)
    attempts = 0
    while len(robot_poses) < n_views:
        attempts += 1
        if attempts > 200 * n_views:
            raise InvalidInputError(f"board_views: could not place {n_views} views of the board; loosen the "
                                    "distance or tilt")
        d = rng.uniform(*distance)
        if setup == "eye_in_hand":
            tilt = np.radians(rng.uniform(0.0, tilt_deg))
            az = rng.uniform(0.0, 2 * np.pi)
            direction = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)])
            eye = board_centre_world + d * direction
            aim = board_centre_world + rng.normal(0.0, 0.02, 3)
            base_T_camera = _look_at(eye, aim, rng.uniform(-np.pi, np.pi))
            flange = base_T_camera @ np.linalg.inv(X)
        else:
            # A board pose in front of the camera: its centre on the optical axis at distance d,
            # turned towards the camera by up to tilt_deg.
            cam_T_centre = _transform(_rotation(rng, np.radians(rng.uniform(0, tilt_deg))) @ np.diag([1.0, -1.0, -1.0]),
                                      np.array([rng.normal(0, 0.05), rng.normal(0, 0.05), d]))
            cam_T_target = cam_T_centre @ _transform(np.eye(3), -centre)
            flange = X @ cam_T_target @ np.linalg.inv(Y)
        q = kinematics.inverse_kinematics_restarts(true_arm, flange, rng, q_seed=q_seed, n_restarts=4)
        if q is None:
            continue
        true_flange = kinematics.forward_kinematics(true_arm, q)
        cam = (np.linalg.inv(X) @ np.linalg.inv(true_flange) @ Y if setup == "eye_in_hand"
               else np.linalg.inv(X) @ true_flange @ Y)
        p_cam = pts @ cam[:3, :3].T + cam[:3, 3]
        if np.any(p_cam[:, 2] <= 0.05):
            continue
        rvec = cv2_module("simulated views").Rodrigues(cam[:3, :3])[0]
        u = intr.project(pts, rvec, cam[:3, 3])
        u = u + rng.normal(0.0, pixel_noise_px, u.shape)
        inside = (u[:, 0] >= 0) & (u[:, 0] <= w - 1) & (u[:, 1] >= 0) & (u[:, 1] <= h - 1)
        if inside.sum() < min_points:
            continue
        reported_q = q + np.radians(joint_noise_deg) * rng.normal(size=q.shape)
        robot_poses.append(kinematics.forward_kinematics(nominal, reported_q))
        true_poses.append(true_flange)
        cameras.append(cam)
        joints.append(q)
        objs.append(pts[inside].copy())
        pixels.append(u[inside].copy())
        q_seed = q
    return BoardViews(setup, brd, intr, X, Y, np.array(robot_poses), np.array(true_poses), np.array(cameras),
                      objs, pixels, np.array(joints))
