"""Pieces the KinHEC benchmarks share: generating a tier's tracks, KinHEC's keyframe protocol,
and OpenCV's rotation/translation lists."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import kinhec.benchmark as kb
import numpy as np
from kinhec.motions import select_keyframes

#: KinHEC's benchmark protocol: keyframes at least this far apart, at most this many.
KEYFRAME_DEG, KEYFRAME_M, MAX_KEYFRAMES = kb.KEYFRAME_MIN_ROT_DEG, kb.KEYFRAME_MIN_TRANS_M, kb.MAX_KEYFRAMES


def generate(tier: str, data: Path, workers: int, tracks) -> None:
    """KinHEC's tracks of the tier into data (resumes; complete shards are only re-indexed)."""
    from kinhec.pipeline import generate_dataset

    with contextlib.redirect_stdout(sys.stderr):  # KinHEC prints its progress on stdout
        generate_dataset(tier, data, workers=workers, tracks=list(tracks), work_dir=data / "_work",
                         write_card=False)


def keyframes(robot: np.ndarray) -> np.ndarray:
    idx = select_keyframes(robot, KEYFRAME_DEG, KEYFRAME_M, MAX_KEYFRAMES)
    return idx if len(idx) >= 3 else np.arange(len(robot))


def split(poses):
    """OpenCV's lists of contiguous 3x3 rotations and 3x1 translations."""
    return ([np.ascontiguousarray(T[:3, :3]) for T in poses], [np.ascontiguousarray(T[:3, 3:4]) for T in poses])


def as_pose(R, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T
