"""Pose files: the project's JSON and CSV forms, and MoveIt calibration's `pose_samples.json`.

JSON (`docs/file_formats.md`)::

    {"setup": "eye_in_hand", "units": "m",
     "robot_poses":  [[[r00, r01, r02, tx], [...], [...], [0, 0, 0, 1]], ...],   # base_T_flange
     "camera_poses": [[[...]], ...]}                                             # camera_T_target

CSV: comment lines `# setup: eye_in_hand` and `# units: m` (or `mm`), then a header naming the
columns, then one row per pose pair. Columns: robot_x, robot_y, robot_z, robot_qw, robot_qx,
robot_qy, robot_qz and the same with `camera_`; the quaternion is Hamilton and the column names
say which component is which, so any column order works.

Translations are converted to metres; nothing is guessed: a file without units is refused unless
the caller states them.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Optional, Union

import numpy as np

from .. import _core
from ..errors import PoseFileError

UNITS = {"m": 1.0, "mm": 1e-3}
SETUPS = ("eye_in_hand", "eye_to_hand")
CSV_FIELDS = ("x", "y", "z", "qw", "qx", "qy", "qz")


@dataclass
class PoseData:
    """Pose pairs read from a file, in metres."""

    robot_poses: np.ndarray  #: (N, 4, 4) base_T_flange
    camera_poses: np.ndarray  #: (N, 4, 4) camera_T_target
    setup: Optional[str]  #: as the file states it, or None
    source: str  #: the file it came from


def _units_scale(path: str, where: str, units: Any) -> float:
    if units not in UNITS:
        raise PoseFileError(path, where, f"units {units!r} are not known", 'use "m" or "mm"')
    return UNITS[units]


def _setup(path: str, where: str, setup: Any) -> Optional[str]:
    if setup is None:
        return None
    if setup not in SETUPS:
        raise PoseFileError(path, where, f"setup {setup!r} is not known", 'use "eye_in_hand" or "eye_to_hand"')
    return setup


def _matrices(path: str, key: str, value: Any, scale: float) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise PoseFileError(path, f'key "{key}"', "is not a list of 4x4 numeric matrices") from None
    if arr.ndim != 3 or arr.shape[1:] != (4, 4):
        raise PoseFileError(path, f'key "{key}"', f"has shape {arr.shape}, expected (N, 4, 4)",
                            "write each pose as a 4x4 row-major matrix")
    arr = arr.copy()
    arr[:, :3, 3] *= scale
    return arr


def read_json_poses(path: Union[str, Path], *, units: Optional[str] = None) -> PoseData:
    """Reads the project's JSON form (or MoveIt's `pose_samples.json`, detected by its shape)."""
    p = str(path)
    try:
        data = json.loads(Path(p).read_text())
    except json.JSONDecodeError as exc:
        raise PoseFileError(p, f"line {exc.lineno}", f"is not valid JSON ({exc.msg})") from None
    except OSError as exc:
        raise PoseFileError(p, "", f"cannot be read ({exc.strerror})") from None
    if isinstance(data, list):
        return read_moveit_samples(p, data=data, units=units)
    if not isinstance(data, dict):
        raise PoseFileError(p, "", "top level must be an object with robot_poses and camera_poses")
    for key in ("robot_poses", "camera_poses"):
        if key not in data:
            raise PoseFileError(p, "", f'missing key "{key}"', "see docs/file_formats.md")
    file_units = data.get("units")
    if file_units is None and units is None:
        raise PoseFileError(p, "", 'has no "units"', 'add "units": "m" (or "mm"), or pass --units')
    if file_units is not None and units is not None and file_units != units:
        raise PoseFileError(p, 'key "units"', f"says {file_units!r} but {units!r} was requested",
                            "drop the override or fix the file")
    scale = _units_scale(p, 'key "units"', file_units if file_units is not None else units)
    robot = _matrices(p, "robot_poses", data["robot_poses"], scale)
    camera = _matrices(p, "camera_poses", data["camera_poses"], scale)
    return PoseData(robot, camera, _setup(p, 'key "setup"', data.get("setup")), p)


def read_moveit_samples(path: Union[str, Path], *, data: Any = None, units: Optional[str] = None) -> PoseData:
    """MoveIt calibration's sample file: a list of `[eef_wrt_world, obj_wrt_sensor]` 4x4 pairs.
    eef_wrt_world is base_T_flange; obj_wrt_sensor is camera_T_target. The file stores neither
    units nor setup: MoveIt writes metres, which is the default; `units="mm"` says otherwise."""
    p = str(path)
    if data is None:
        try:
            data = json.loads(Path(p).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise PoseFileError(p, "", f"cannot be read as JSON ({exc})") from None
    try:
        arr = np.asarray(data, dtype=np.float64)
    except (TypeError, ValueError):
        raise PoseFileError(p, "", "is not a list of [4x4, 4x4] pairs") from None
    if arr.ndim != 4 or arr.shape[1:] != (2, 4, 4):
        raise PoseFileError(p, "", f"has shape {arr.shape}, expected (N, 2, 4, 4) pairs of 4x4 matrices")
    scale = _units_scale(p, "units", units if units is not None else "m")
    arr = arr.copy()
    arr[:, :, :3, 3] *= scale
    return PoseData(arr[:, 0].copy(), arr[:, 1].copy(), None, p)


def _pose_from_row(p: str, line: int, side: str, row: dict, scale: float) -> np.ndarray:
    try:
        v = {f: float(row[f"{side}_{f}"]) for f in CSV_FIELDS}
    except ValueError as exc:
        raise PoseFileError(p, f"line {line}", f"{side}: {exc}") from None
    if not all(np.isfinite(list(v.values()))):
        raise PoseFileError(p, f"line {line}", f"{side} pose contains NaN or infinity")
    try:
        rot = _core.quaternion_wxyz_to_rotation([v["qw"], v["qx"], v["qy"], v["qz"]], f"{side} quaternion")
    except Exception as exc:  # InvalidInputError from the core, re-raised with the file and line
        raise PoseFileError(p, f"line {line}", str(exc)) from None
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = [v["x"] * scale, v["y"] * scale, v["z"] * scale]
    return m


def read_csv_poses(path: Union[str, Path], *, units: Optional[str] = None) -> PoseData:
    """Reads the project's CSV form (see the module docs)."""
    p = str(path)
    try:
        lines = Path(p).read_text().splitlines()
    except OSError as exc:
        raise PoseFileError(p, "", f"cannot be read ({exc.strerror})") from None
    meta = {}
    body_start = 0
    for i, line in enumerate(lines):
        if line.startswith("#"):
            key, _, value = line[1:].partition(":")
            meta[key.strip().lower()] = value.strip()
            body_start = i + 1
        elif line.strip():
            break
        else:
            body_start = i + 1
    file_units = meta.get("units")
    if file_units is None and units is None:
        raise PoseFileError(p, "header", "has no '# units: m' (or mm) line", "add it, or pass --units")
    if file_units is not None and units is not None and file_units != units:
        raise PoseFileError(p, "header", f"says units {file_units!r} but {units!r} was requested")
    scale = _units_scale(p, "header", file_units if file_units is not None else units)
    reader = csv.DictReader(lines[body_start:])
    needed = [f"{side}_{f}" for side in ("robot", "camera") for f in CSV_FIELDS]
    missing = [c for c in needed if c not in (reader.fieldnames or [])]
    if missing:
        raise PoseFileError(p, f"line {body_start + 1}", f"header lacks columns {', '.join(missing)}",
                            "name the columns robot_x, ..., robot_qw, ..., camera_qz (see docs/file_formats.md)")
    robot: List[np.ndarray] = []
    camera: List[np.ndarray] = []
    for row in reader:
        line = body_start + reader.line_num  # the reader counts the lines it consumed, blank ones too
        if None in row.values() or None in row:
            raise PoseFileError(p, f"line {line}", "has the wrong number of fields")
        robot.append(_pose_from_row(p, line, "robot", row, scale))
        camera.append(_pose_from_row(p, line, "camera", row, scale))
    if not robot:
        raise PoseFileError(p, "", "has no pose rows")
    return PoseData(np.array(robot), np.array(camera), _setup(p, "header", meta.get("setup")), p)


def load_poses(path: Union[str, Path], *, units: Optional[str] = None) -> PoseData:
    """Reads a pose file by its extension: `.json` or `.csv`."""
    suffix = Path(path).suffix.lower()
    if suffix == ".json":
        return read_json_poses(path, units=units)
    if suffix == ".csv":
        return read_csv_poses(path, units=units)
    raise PoseFileError(str(path), "", f"unknown file type {suffix!r}", "use a .json or .csv pose file")
