"""Quaternions as the readers meet them: the one conversion to rotation matrices, and its norm check.

Hamilton quaternions, with the component order always stated ("xyzw" as ROS and TUM write them,
"wxyz" as the project's own wxyz keys and KinHEC do).
"""

from __future__ import annotations

from typing import Any

import numpy as np

ORDERS = ("xyzw", "wxyz")


def as_wxyz(q: Any, order: str) -> np.ndarray:
    """(..., 4) quaternions in the stated order, as float (..., 4) in (w, x, y, z) order."""
    if order not in ORDERS:
        raise ValueError(f"quaternion order must be one of {ORDERS}, got {order!r}")
    q = np.asarray(q, dtype=np.float64)
    return q[..., [3, 0, 1, 2]] if order == "xyzw" else q


def norms(q: Any) -> np.ndarray:
    """The norms of (..., 4) quaternions; inf where the squares overflow (components near 1e154
    and beyond: a corrupt file, which the norm check then refuses), NaN for non-finite ones."""
    with np.errstate(over="ignore"):
        return np.linalg.norm(np.asarray(q, dtype=np.float64), axis=-1)


def norm_error(q: Any) -> np.ndarray:
    """|norm - 1| of (..., 4) quaternions (NaN for non-finite ones): what the readers check."""
    return np.abs(norms(q) - 1.0)


def rotation_matrices(q: Any, order: str) -> np.ndarray:
    """(..., 4) Hamilton quaternions in the stated order -> (..., 3, 3) rotation matrices. Each is
    normalised first; the readers refuse norms far from 1 before calling this."""
    w, x, y, z = np.moveaxis(as_wxyz(q, order), -1, 0)
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)
