"""The closed chain of a calibration, pose by pose: each robot pose and X predict the camera's pose
of the target through the fixed transform Y (base_T_target eye-in-hand, flange_T_target
eye-to-hand). numpy only; the report and the image checks build on it.

Chain (docs/conventions.md): M_i X C_i = Y, with M_i = base_T_flange eye-in-hand and its inverse
eye-to-hand, C_i = camera_T_target. So the predicted camera pose is C_i = (M_i X)^-1 Y.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np


def chordal_mean(transforms: np.ndarray) -> np.ndarray:
    """The chordal mean of rigid transforms: the nearest rotation to the summed rotation blocks, and
    the mean translation."""
    u, _, vt = np.linalg.svd(np.sum(transforms[:, :3, :3], axis=0))
    out = np.eye(4)
    out[:3, :3] = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    out[:3, 3] = transforms[:, :3, 3].mean(axis=0)
    return out


def robot_side(setup: Optional[str], robot_poses: Any) -> np.ndarray:
    """M_i of the chain: base_T_flange eye-in-hand, flange_T_base eye-to-hand."""
    robot = np.asarray(robot_poses, dtype=float)
    return np.linalg.inv(robot) if setup == "eye_to_hand" else robot


def metric_camera_poses(cal: Any, camera_poses: Any) -> np.ndarray:
    """(N, 4, 4) the camera poses in the robot's unit: their translations times cal.scale where the
    calibration estimated the camera's scale (scale="estimate", andreff_scale: metric = scale x
    given), else as given."""
    c = np.array(camera_poses, dtype=float)
    scale = getattr(cal, "scale", None)
    if scale is not None:
        c[..., :3, 3] *= scale
    return c


def chain_transforms(cal: Any, robot_poses: Any, camera_poses: Any) -> np.ndarray:
    """(N, 4, 4) M_i X C_i: each pose's estimate of the fixed transform Y."""
    return robot_side(cal.setup, robot_poses) @ cal.X @ metric_camera_poses(cal, camera_poses)


def fixed_transform(cal: Any, robot_poses: Any, camera_poses: Any) -> np.ndarray:
    """Y: the calibration's own where it has one, else the chordal mean of M_i X C_i over the poses
    the robust pipeline kept."""
    if getattr(cal, "Y", None) is not None:
        return np.asarray(cal.Y, dtype=float)
    chain = chain_transforms(cal, robot_poses, camera_poses)
    inliers = getattr(cal, "pose_inliers", None)
    good = np.asarray(inliers, dtype=bool) if inliers is not None else np.ones(len(chain), dtype=bool)
    return chordal_mean(chain[good])


def predicted_camera_poses(cal: Any, robot_poses: Any, fixed: np.ndarray) -> np.ndarray:
    """(N, 4, 4) camera_T_target predicted from each robot pose: (M_i X)^-1 Y."""
    return np.linalg.inv(robot_side(cal.setup, robot_poses) @ cal.X) @ fixed
