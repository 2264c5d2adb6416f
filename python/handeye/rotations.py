"""Rotation vectors to matrices (Rodrigues' formula), for the Python side's own pose arithmetic:
the one copy the simulator and the candidate poses share."""

from __future__ import annotations

import math

import numpy as np


def rotation_matrix(rotvec: np.ndarray) -> np.ndarray:
    """The 3x3 rotation of `rotvec` (axis times angle, radians): `I + sin(a) K + (1 - cos(a)) K^2`
    with `K` the cross-product matrix of the unit axis."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-15:
        return np.eye(3)
    k = rotvec / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx
