"""Writers of the project's pose files (JSON and CSV), written from the documented formats
(python/handeye/io/poses.py module docs), independently of handeye's readers."""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
from rigs import Rig
from scipy.spatial.transform import Rotation

FIELDS = ("x", "y", "z", "qw", "qx", "qy", "qz")
COLUMNS = [f"{side}_{f}" for side in ("robot", "camera") for f in FIELDS]


def write_json(path: Path, rig: Rig, units: str = "m", setup=True, **extra) -> Path:
    scale = {"m": 1.0, "mm": 1000.0}[units]
    robot, camera = rig.robot_poses.copy(), rig.camera_poses.copy()
    robot[:, :3, 3] *= scale
    camera[:, :3, 3] *= scale
    doc = {"units": units, "robot_poses": robot.tolist(), "camera_poses": camera.tolist()}
    if setup:
        doc["setup"] = rig.setup
    doc.update(extra)
    path.write_text(json.dumps(doc, indent=1))
    return path


def pose_row(pose: np.ndarray, side: str, scale: float) -> dict:
    x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()  # scipy: xyzw, Hamilton
    t = pose[:3, 3] * scale
    return {f"{side}_x": t[0], f"{side}_y": t[1], f"{side}_z": t[2],
            f"{side}_qw": w, f"{side}_qx": x, f"{side}_qy": y, f"{side}_qz": z}


def csv_lines(rig: Rig, units: str = "m", columns=COLUMNS, setup=True) -> list:
    scale = {"m": 1.0, "mm": 1000.0}[units]
    lines = []
    if setup:
        lines.append(f"# setup: {rig.setup}")
    lines.append(f"# units: {units}")
    lines.append(",".join(columns))
    for r, c in zip(rig.robot_poses, rig.camera_poses):
        row = {**pose_row(r, "robot", scale), **pose_row(c, "camera", scale)}
        lines.append(",".join(repr(float(row[col])) for col in columns))
    return lines


def write_csv(path: Path, rig: Rig, **kwargs) -> Path:
    path.write_text("\n".join(csv_lines(rig, **kwargs)) + "\n")
    return path


def shuffled_columns(seed=3):
    cols = list(COLUMNS)
    random.Random(seed).shuffle(cols)
    assert cols != list(COLUMNS)
    return cols
