"""Seeded synthetic data (the Rust core's generators, so a seed gives the same data everywhere)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from . import _core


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
    camera_noise: Tuple[float, float] = (5e-4, 5e-4),
    robot_noise: Tuple[float, float] = (2e-4, 2e-4),
    outlier_fraction: float = 0.0,
    outlier_error: Tuple[float, float] = (3.0, 10.0),
) -> Sequence:
    """A smooth, endoscope-like sequence (seed 001 sec. 4.2): small rotations between neighbouring
    frames about slowly changing axes; robot pose errors of `outlier_error` (deg, mm) at the
    `outlier_fraction` of frames where the direction of motion turns most. Noise standard
    deviations are per axis, in radians and metres."""
    robot, camera, x, outliers = _core.continuous_sequence(
        seed, setup, frames=frames, step_rotation_deg=step_rotation_deg, step_translation_mm=step_translation_mm,
        smoothness=smoothness, camera_noise=camera_noise, robot_noise=robot_noise,
        outlier_fraction=outlier_fraction, outlier_error=outlier_error)
    return Sequence(robot, camera, x, np.array(outliers, dtype=bool), setup)


__all__ = ["Sequence", "continuous_sequence"]
