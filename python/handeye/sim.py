"""Seeded synthetic data: the Rust core's sequence generator (a seed gives the same data
everywhere), and `Cell`, a robot cell whose camera sees a board as a real one would, with
realistic pose noise (anisotropic camera noise, robot noise), for the streaming calibrator and the
next-pose planner (docs/streaming.md, docs/next_pose.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from . import _core
from .api import SETUPS
from .errors import InvalidInputError
from .rotations import rotation_matrix


@dataclass(frozen=True)
class Sequence:
    """A simulated recording."""

    robot_poses: np.ndarray  #: (N, 4, 4) base_T_flange as measured (noise, outliers)
    camera_poses: np.ndarray  #: (N, 4, 4) camera_T_target as measured (noise)
    X: np.ndarray  #: (4, 4) the true X
    outliers: np.ndarray  #: (N,) bool, robot poses carrying an outlier error
    setup: str


def continuous_sequence(
    seed: int,
    setup: str = "eye_in_hand",
    *,
    frames: int = 100,
    step_rotation_deg: float = 2.0,
    step_translation_mm: float = 5.0,
    smoothness: float = 0.9,
    camera_noise_deg_mm: Tuple[float, float] = (math.degrees(5e-4), 0.5),
    robot_noise_deg_mm: Tuple[float, float] = (math.degrees(2e-4), 0.2),
    outlier_fraction: float = 0.0,
    outlier_error: Tuple[float, float] = (3.0, 10.0),
    camera_drift_deg_mm: Tuple[float, float] = (0.0, 0.0),
) -> Sequence:
    """A smooth, endoscope-like sequence (seed 001 sec. 4.2): small rotations between neighbouring
    frames about slowly changing axes; robot pose errors of `outlier_error` at the
    `outlier_fraction` of frames where the direction of motion turns most. Every argument is in
    degrees and millimetres: the steps, the noise standard deviations (per axis: rotation deg,
    translation mm; by default 0.0286 deg / 0.5 mm for the camera, 0.0115 deg / 0.2 mm for the
    robot) and the outlier errors. `camera_drift_deg_mm` gives each frame's camera step an error
    of its own, integrated as visual odometry integrates its steps, so that the camera poses'
    errors accumulate (KinHEC's vo_drift). The poses returned are in metres."""
    robot, camera, x, outliers = _core.continuous_sequence(
        seed, setup, frames=frames, step_rotation_deg=step_rotation_deg, step_translation_mm=step_translation_mm,
        smoothness=smoothness, camera_noise=_rad_m("camera_noise_deg_mm", camera_noise_deg_mm),
        robot_noise=_rad_m("robot_noise_deg_mm", robot_noise_deg_mm),
        outlier_fraction=outlier_fraction, outlier_error=outlier_error,
        camera_drift=_rad_m("camera_drift_deg_mm", camera_drift_deg_mm))
    return Sequence(robot, camera, x, np.array(outliers, dtype=bool), setup)


def _rad_m(name: str, deg_mm: Tuple[float, float]) -> Tuple[float, float]:
    """A (deg, mm) pair as the core's (rad, m)."""
    try:
        deg, mm = (float(v) for v in deg_mm)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name}: expected (degrees, millimetres), got {deg_mm!r}") from None
    return math.radians(deg), mm / 1e3


def _pose(rotation: np.ndarray, translation) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def _inverse(m: np.ndarray) -> np.ndarray:
    return _pose(m[:3, :3].T, -m[:3, :3].T @ m[:3, 3])


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


class Cell:
    """A seeded robot cell with its true X and Y, which records noisy pose pairs.

    eye_in_hand: the camera sits on the flange (X = flange_T_camera, 8 cm out along the flange's z,
    turned by up to 20 deg) and the board lies fixed in the base frame (Y = base_T_target);
    eye_to_hand: the camera stands fixed (X = base_T_camera) and the board is on the flange
    (Y = flange_T_target). Views (camera_T_target) are drawn as a careful operator would record
    them: the board `distance` (+-20%) away, near the image centre (within 15 deg of the optical
    axis), seen from the front within `max_tilt_deg` of face-on, at any roll about the line of
    sight. The robot poses follow from the chain.

    Noise (one sigma per axis): camera poses are perturbed in the camera frame, rotation about x
    and y (the tilts) by camera_noise_deg[0] and about the optical axis by camera_noise_deg[1],
    translation across by camera_noise_mm[0] and along the optical axis (depth) by
    camera_noise_mm[1]; tilt_shift > 0 also couples each tilt with the sideways shift that mimics
    it at the board's distance (PnP trades them off). Robot poses are perturbed in the flange
    frame by robot_noise_deg and robot_noise_mm.
    """

    def __init__(self, seed: int = 0, setup: str = "eye_in_hand", *, distance: float = 0.5,
                 max_tilt_deg: float = 35.0, camera_noise_deg: Tuple[float, float] = (0.05, 0.02),
                 camera_noise_mm: Tuple[float, float] = (0.2, 1.0), robot_noise_deg: float = 0.02,
                 robot_noise_mm: float = 0.2, tilt_shift: float = 0.0) -> None:
        if setup not in SETUPS:
            raise ValueError(f"setup must be 'eye_in_hand' or 'eye_to_hand', got {setup!r}")
        self.rng = np.random.default_rng(seed)
        self.setup = setup
        self.distance = float(distance)
        self.max_tilt = math.radians(max_tilt_deg)
        self.camera_noise = (math.radians(camera_noise_deg[0]), math.radians(camera_noise_deg[1]),
                             camera_noise_mm[0] * 1e-3, camera_noise_mm[1] * 1e-3)
        self.robot_noise = (math.radians(robot_noise_deg), robot_noise_mm * 1e-3)
        self.tilt_shift = float(tilt_shift)
        rng = self.rng
        if setup == "eye_in_hand":
            self.X = _pose(rotation_matrix(_unit(rng) * math.radians(rng.uniform(0, 20))), [0.02, -0.01, 0.08])
            # The board on the table, 60 cm in front of the base, its z axis (into the board) down.
            down = rotation_matrix(np.array([math.pi, 0, 0]))
            self.Y = _pose(down @ rotation_matrix(np.array([0, 0, rng.uniform(-1, 1)])),
                           [0.6, rng.uniform(-0.1, 0.1), 0.0])
        else:
            # The camera 1.2 m in front of the base at 0.5 m height, looking back along -x.
            # Columns: image x along base y, image y down, optical axis along -x.
            look = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
            self.X = _pose(look @ rotation_matrix(_unit(rng) * math.radians(rng.uniform(0, 10))), [1.2, 0.0, 0.5])
            self.Y = _pose(rotation_matrix(_unit(rng) * math.radians(rng.uniform(0, 20))), [0.0, 0.0, 0.06])

    def base_T_flange(self, camera_T_target: np.ndarray) -> np.ndarray:
        """The robot pose that gives this view, from the chain."""
        if self.setup == "eye_in_hand":
            return self.Y @ _inverse(camera_T_target) @ _inverse(self.X)
        return self.X @ camera_T_target @ _inverse(self.Y)

    def camera_T_target(self, base_T_flange: np.ndarray) -> np.ndarray:
        """The true view from a robot pose."""
        m = np.asarray(base_T_flange, dtype=float)
        if self.setup == "eye_in_hand":
            return _inverse(self.X) @ _inverse(m) @ self.Y
        return _inverse(self.X) @ m @ self.Y

    def view(self) -> np.ndarray:
        """A random view camera_T_target as described in the class documentation."""
        rng = self.rng
        off_axis = rotation_matrix(_unit(rng) * np.array([1, 1, 0]) * math.radians(rng.uniform(0, 15)))
        direction = off_axis @ np.array([0.0, 0.0, 1.0])
        centre = direction * self.distance * rng.uniform(0.8, 1.2)
        # The board's z axis (into the board) along the line of sight, tilted, then rolled.
        tilt_axis = np.cross(direction, _unit(rng))
        tilt_axis /= np.linalg.norm(tilt_axis)
        normal = rotation_matrix(tilt_axis * self.max_tilt * math.sqrt(rng.uniform())) @ direction
        x = np.cross(_unit(rng), normal)
        x /= np.linalg.norm(x)
        rot = np.stack([x, np.cross(normal, x), normal], axis=1)
        return _pose(rot, centre)

    def start(self) -> np.ndarray:
        """The robot pose of the central, face-on view at the nominal distance."""
        return self.base_T_flange(_pose(np.eye(3), [0.0, 0.0, self.distance]))

    def measure(self, base_T_flange: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(measured base_T_flange, measured camera_T_target) for a true robot pose."""
        rng = self.rng
        tilt, roll, across, depth = self.camera_noise
        e_rot = rng.normal(size=3) * np.array([tilt, tilt, roll])
        e_t = rng.normal(size=3) * np.array([across, across, depth])
        d = self.distance
        e_t[0] += self.tilt_shift * d * e_rot[1]
        e_t[1] -= self.tilt_shift * d * e_rot[0]
        c = self.camera_T_target(base_T_flange)
        camera = _pose(rotation_matrix(e_rot) @ c[:3, :3], c[:3, 3] + e_t)
        r_rot, r_t = self.robot_noise
        robot = np.asarray(base_T_flange, dtype=float) @ _pose(rotation_matrix(rng.normal(size=3) * r_rot),
                                                               rng.normal(size=3) * r_t)
        return robot, camera

    def record(self, n: int) -> Tuple[np.ndarray, np.ndarray]:
        """n measured pose pairs at random views: (N, 4, 4) base_T_flange and camera_T_target."""
        pairs = [self.measure(self.base_T_flange(self.view())) for _ in range(n)]
        return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])

    def knock(self, rotation_deg: float = 0.5, translation_mm: float = 2.0,
              direction: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> None:
        """Moves the camera: X is turned by rotation_deg and shifted by translation_mm, about and
        along random axes (or the given (axis, direction))."""
        axis, shift = direction if direction is not None else (_unit(self.rng), _unit(self.rng))
        delta = _pose(rotation_matrix(np.asarray(axis) * math.radians(rotation_deg)),
                      np.asarray(shift) * translation_mm * 1e-3)
        self.X = self.X @ delta


__all__ = ["Sequence", "continuous_sequence", "Cell"]
