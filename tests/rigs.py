"""Seeded synthetic hand-eye rigs built with numpy/scipy only (independent of handeye's own maths).

Conventions (the project's): robot_poses = base_T_flange, camera_poses = camera_T_target, metres.

- eye_in_hand: X = flange_T_camera, the target is fixed in the base frame (W = base_T_target) and
  base_T_flange[i] @ X @ camera_T_target[i] == W for every i.
- eye_to_hand: X = base_T_camera, the target is fixed on the flange (W = flange_T_target) and
  inv(base_T_flange[i]) @ X @ camera_T_target[i] == W for every i.

Camera poses are computed exactly from that closure; the noisy variant perturbs them afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
from handeye import SETUPS  # noqa: F401 -- the one definition (api.py), re-exported for the tests
from scipy.spatial.transform import Rotation

#: The bundled MoveIt calibration sample and its reference answer.
MOVEIT_DIR = Path(__file__).resolve().parent.parent / "python" / "handeye" / "data" / "moveit_calibration"

#: Noise of the noisy variant: rotation (rad) and translation (m) magnitudes per camera pose.
ROT_NOISE = 0.002
TRANS_NOISE = 0.002


def transform(rotation: np.ndarray, translation) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def inverse(m: np.ndarray) -> np.ndarray:
    r = m[:3, :3]
    return transform(r.T, -r.T @ m[:3, 3])


def frobenius(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)))


def rotation_angle_deg(r: np.ndarray) -> float:
    return float(np.degrees(Rotation.from_matrix(r).magnitude()))


def rotation_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    return rotation_angle_deg(a[:3, :3].T @ b[:3, :3])


def translation_error_mm(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3]) * 1000.0)


@dataclass
class Rig:
    """One synthetic data set with its ground truth."""

    setup: str
    X: np.ndarray  #: the true X (flange_T_camera or base_T_camera)
    W: np.ndarray  #: the fixed target pose (base_T_target or flange_T_target)
    robot_poses: np.ndarray  #: (N, 4, 4) base_T_flange
    camera_poses: np.ndarray  #: (N, 4, 4) camera_T_target
    seed: int
    noisy: bool

    @property
    def n(self) -> int:
        return int(self.robot_poses.shape[0])

    def robot_motion(self, i: int, j: int) -> np.ndarray:
        """A_ij with A X = X B: inv(g_i) g_j with g = base_T_flange (eye-in-hand) or its inverse."""
        g = self.robot_poses if self.setup == "eye_in_hand" else np.array([inverse(p) for p in self.robot_poses])
        return inverse(g[i]) @ g[j]

    def camera_motion(self, i: int, j: int) -> np.ndarray:
        """B_ij = camera_T_target[i] inv(camera_T_target[j])."""
        return self.camera_poses[i] @ inverse(self.camera_poses[j])

    def max_relative_rotation_deg(self) -> float:
        """Largest rotation angle among all robot motions i < j."""
        return max(
            rotation_angle_deg(self.robot_motion(i, j)[:3, :3]) for i in range(self.n) for j in range(i + 1, self.n)
        )


def residual_rms_deg(rig: "Rig", X: np.ndarray, pairs) -> float:
    """RMS over motions (i, j) of the angle between A_ij X and X B_ij, degrees."""
    angles = [rotation_error_deg(rig.robot_motion(i, j) @ X, X @ rig.camera_motion(i, j)) for i, j in pairs]
    return float(np.sqrt(np.mean(np.square(angles))))


def cameras_from_closure(setup: str, X: np.ndarray, W: np.ndarray, robot_poses: np.ndarray) -> np.ndarray:
    """camera_T_target[i] exactly from the closure of `setup` (see the module docs)."""
    x_inv = inverse(X)
    if setup == "eye_in_hand":
        return np.array([x_inv @ inverse(b) @ W for b in robot_poses])
    if setup == "eye_to_hand":
        return np.array([x_inv @ b @ W for b in robot_poses])
    raise ValueError(setup)


def perturb(camera_poses: np.ndarray, rng: np.random.Generator, rot_noise: float = ROT_NOISE,
            trans_noise: float = TRANS_NOISE) -> np.ndarray:
    """Each pose rotated by a random small rotation (|angle| ~ rot_noise rad) and shifted by a
    random translation (|t| ~ trans_noise m)."""
    out = camera_poses.copy()
    for k in range(out.shape[0]):
        dr = Rotation.from_rotvec(rng.normal(size=3) * rot_noise / np.sqrt(3.0)).as_matrix()
        out[k, :3, :3] = dr @ out[k, :3, :3]
        out[k, :3, 3] += rng.normal(size=3) * trans_noise / np.sqrt(3.0)
    return out


def random_robot_poses(rng: np.random.Generator, n: int, max_angle_deg: Optional[float] = None) -> np.ndarray:
    """N robot poses with varied rotations: uniformly random, or rotations by at most
    `max_angle_deg` about random axes (relative rotations then stay below 2 * max_angle_deg)."""
    poses = []
    for _ in range(n):
        if max_angle_deg is None:
            rot = Rotation.random(random_state=rng).as_matrix()
        else:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            rot = Rotation.from_rotvec(axis * np.radians(rng.uniform(0.3, 1.0) * max_angle_deg)).as_matrix()
        poses.append(transform(rot, rng.uniform(-0.5, 0.5, 3)))
    return np.array(poses)


def make_rig(seed: int, n: int, setup: str, *, noisy: bool = False, max_angle_deg: Optional[float] = None,
             robot_poses: Optional[np.ndarray] = None, rot_noise: float = ROT_NOISE,
             trans_noise: float = TRANS_NOISE) -> Rig:
    """A seeded rig: random X (translation up to 20 cm), random fixed target, `n` random robot
    poses (or the given ones), camera poses from the closure, optionally perturbed."""
    rng = np.random.default_rng(seed)
    X = transform(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-0.2, 0.2, 3))
    W = transform(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-0.5, 0.5, 3))
    robot = random_robot_poses(rng, n, max_angle_deg) if robot_poses is None else np.asarray(robot_poses, float)
    cameras = cameras_from_closure(setup, X, W, robot)
    if noisy:
        cameras = perturb(cameras, rng, rot_noise, trans_noise)
    return Rig(setup, X, W, robot, cameras, seed, noisy)


def two_cluster_rig(seed: int, n: int, setup: str, *, lo_deg: float, hi_deg: float, jitter_rad: float,
                    noisy: bool = True) -> Rig:
    """Robot orientations in two clusters: even poses near a base orientation, odd poses near the
    base turned by lo..hi degrees about a random axis (its own axis per pose). Every motion
    between the clusters rotates by about lo..hi degrees; `jitter_rad` spreads each cluster."""
    rng = np.random.default_rng(10_000 + seed)
    base = Rotation.random(random_state=rng)
    poses = []
    for i in range(n):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = np.radians(rng.uniform(lo_deg, hi_deg))
        small = Rotation.from_rotvec(rng.normal(size=3) * jitter_rad)
        rot = base * small if i % 2 == 0 else base * Rotation.from_rotvec(axis * angle) * small
        poses.append(transform(rot.as_matrix(), rng.uniform(-0.5, 0.5, 3)))
    return make_rig(seed, n, setup, noisy=noisy, robot_poses=np.array(poses))


def quat_wxyz(r: np.ndarray) -> np.ndarray:
    x, y, z, w = Rotation.from_matrix(r).as_quat()
    return np.array([w, x, y, z])


def opencv_rot2quat(m: np.ndarray) -> np.ndarray:
    """OpenCV's `rot2quat` (calibration_handeye.cpp), wxyz, transcribed: its sign depends on which
    branch runs (for trace <= 0, i.e. angles >= 120 deg, the largest diagonal's component is made
    positive), so it has no rule that makes the quaternions of A and B agree in sign."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        return np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s])
    if m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        return np.array([(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s])
    if m[1, 1] > m[2, 2]:
        s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        return np.array([(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s])
    s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
    return np.array([(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s])


def as_version_1(d: dict) -> dict:
    """A calibration dict as format version 1 wrote it (covariance_x flat, none of the later keys),
    for the migration tests."""
    import json

    old = json.loads(json.dumps(d))
    old["format"] = "handeye.calibration/1"
    del old["reprojection"]
    if old["refinement"] is not None:
        old["refinement"]["covariance_x"] = [v for row in old["refinement"]["covariance_x"] for v in row]
        del old["refinement"]["converged"]
        del old["refinement"]["covariance"]
        del old["refinement"]["misfit"]
    return old
