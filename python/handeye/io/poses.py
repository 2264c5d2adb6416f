"""Pose files: the project's JSON, YAML and CSV forms, MoveIt calibration's `pose_samples.json`
and easy_handeye2's `.samples`.

JSON or YAML (`docs/file_formats.md`), with matrices::

    {"setup": "eye_in_hand", "units": "m",
     "robot_poses":  [[[r00, r01, r02, tx], [...], [...], [0, 0, 0, 1]], ...],   # base_T_flange
     "camera_poses": [[[...]], ...]}                                             # camera_T_target

or with a list of pose pairs, each pose a 4x4 matrix or a translation with a rotation whose key
names its order (quaternion_xyzw, quaternion_wxyz, rotation: {x, y, z, w}, rotation_matrix)::

    {"setup": ..., "units": ..., "poses": [{"robot": {...}, "camera": {...}, "image": "0.png"}, ...]}

CSV: comment lines `# setup: eye_in_hand` and `# units: m` (or `mm`), then a header naming the
columns, then one row per pose pair. Columns: robot_x, robot_y, robot_z, robot_qw, robot_qx,
robot_qy, robot_qz and the same with `camera_`; the quaternion is Hamilton and the column names
say which component is which, so any column order works.

Translations are converted to metres; nothing is guessed: a file without units is refused unless
the caller states them. Every file is read through io.textfile (size, encoding and nesting limits).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, List, Optional, Union

import numpy as np

from ..api import SETUPS
from ..errors import PoseFileError
from .quaternions import norm_error, norms, rotation_matrices
from .textfile import CSV, load_json, load_yaml, read_text

UNITS = {"m": 1.0, "mm": 1e-3}
#: How far from 1 a quaternion's norm may be (printed values are then normalised).
QUATERNION_TOLERANCE = 1e-3
CSV_FIELDS = ("x", "y", "z", "qw", "qx", "qy", "qz")


@dataclass
class PoseData:
    """Pose pairs read from a file, in metres."""

    robot_poses: np.ndarray  #: (N, 4, 4) base_T_flange
    camera_poses: np.ndarray  #: (N, 4, 4) camera_T_target
    setup: Optional[str]  #: as the file states it, or None
    source: str  #: the file it came from
    images: Optional[List[Optional[str]]] = None  #: image names per pose, where the file gives them


def _shown(value: Any) -> str:
    """A value from a file as an error message shows it: its repr, cut short."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _units_scale(path: str, where: str, units: Any) -> float:
    if not isinstance(units, str) or units not in UNITS:
        raise PoseFileError(path, where, f"units {_shown(units)} are not known", 'use "m" or "mm"')
    return UNITS[units]


def _setup(path: str, where: str, setup: Any) -> Optional[str]:
    if setup is None:
        return None
    if not isinstance(setup, str) or setup not in SETUPS:
        raise PoseFileError(path, where, f"setup {_shown(setup)} is not known", 'use "eye_in_hand" or "eye_to_hand"')
    return setup


def _matrices(path: str, key: str, value: Any, scale: float) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise PoseFileError(path, f'key "{key}"', "is not a list of 4x4 numeric matrices") from None
    if arr.ndim != 3 or arr.shape[1:] != (4, 4):
        raise PoseFileError(path, f'key "{key}"', f"has shape {arr.shape}, expected (N, 4, 4)",
                            "write each pose as a 4x4 row-major matrix")
    _finite(path, key, arr)
    arr = arr.copy()
    arr[:, :3, 3] *= scale
    return arr


def _finite(path: str, key: str, arr: np.ndarray) -> None:
    """Refuses NaN or infinity, naming the first pose that holds it."""
    bad = np.flatnonzero(~np.isfinite(arr.reshape(len(arr), -1)).all(axis=1))
    if bad.size:
        raise PoseFileError(path, f'key "{key}"[{bad[0]}]', "contains NaN or infinity",
                            "every entry of a pose must be a finite number")


def _rotation(path: str, where: str, q: np.ndarray, order: str) -> np.ndarray:
    """The rotation matrix of a quaternion read from a file, its norm 1 within QUATERNION_TOLERANCE."""
    if not float(norm_error(q)) <= QUATERNION_TOLERANCE:
        raise PoseFileError(path, where, f"quaternion norm is {float(norms(q)):.6f}, not 1",
                            "check the component order (wxyz vs xyzw) and that all four components are given")
    return rotation_matrices(q, order)


def _read_units(p: str, file_units: Any, units: Optional[str]) -> float:
    if file_units is None and units is None:
        raise PoseFileError(p, "", 'has no "units"', 'add "units": "m" (or "mm"), or pass --units')
    if file_units is not None and units is not None and file_units != units:
        raise PoseFileError(p, 'key "units"', f"says {file_units!r} but {units!r} was requested",
                            "drop the override or fix the file")
    return _units_scale(p, 'key "units"', file_units if file_units is not None else units)


def _vector(p: str, where: str, value: Any, names: str) -> np.ndarray:
    """A list of len(names) numbers, or a mapping with those component names (e.g. x, y, z, w)."""
    if isinstance(value, dict):
        missing = [k for k in names if k not in value]
        if missing:
            raise PoseFileError(p, where, f"lacks components {', '.join(missing)}", f"give {', '.join(names)}")
        value = [value[k] for k in names]
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise PoseFileError(p, where, f"is not {len(names)} numbers ({', '.join(names)})") from None
    if v.shape != (len(names),):
        raise PoseFileError(p, where, f"has shape {v.shape}, expected {len(names)} numbers ({', '.join(names)})")
    if not np.all(np.isfinite(v)):
        raise PoseFileError(p, where, "contains NaN or infinity")
    return v


#: Rotation keys of a pose mapping, each naming its component order (the Hamilton convention).
QUATERNION_KEYS = {"quaternion_xyzw": "xyzw", "quaternion_wxyz": "wxyz", "rotation": "xyzw"}


def _pose_entry(p: str, where: str, value: Any, scale: float) -> np.ndarray:
    """One pose: a 4x4 row-major matrix, or {translation, quaternion_xyzw | quaternion_wxyz |
    rotation: {x, y, z, w} | rotation_matrix}."""
    if not isinstance(value, dict):
        return _matrices(p, where, [value], scale)[0]
    if "translation" not in value:
        raise PoseFileError(p, where, "has no translation", "give translation: [x, y, z]")
    t = _vector(p, f"{where}.translation", value["translation"], "xyz")
    keys = [k for k in (*QUATERNION_KEYS, "rotation_matrix") if k in value]
    if len(keys) != 1:
        found = f"has {', '.join(keys)}" if keys else "has no rotation"
        raise PoseFileError(p, where, found, "give exactly one of quaternion_xyzw, quaternion_wxyz, "
                            "rotation: {x, y, z, w} or rotation_matrix")
    key = keys[0]
    m = np.eye(4)
    if key == "rotation_matrix":
        m[:3, :3] = _rotation_matrix(p, f"{where}.rotation_matrix", value[key])
    else:
        order = QUATERNION_KEYS[key]
        # A mapping names its components; a list is read in the order its key states.
        raw = value[key]
        if key == "rotation" and not isinstance(raw, dict):
            raise PoseFileError(p, f"{where}.rotation", "is a list, which does not say its component order",
                                "write rotation: {x: .., y: .., z: .., w: ..}, or use quaternion_xyzw / "
                                "quaternion_wxyz")
        names = "xyzw" if isinstance(raw, dict) else order
        q = _vector(p, f"{where}.{key}", raw, names)
        m[:3, :3] = _rotation(p, f"{where}.{key}", q, names)
    m[:3, 3] = t * scale
    return m


def _rotation_matrix(p: str, where: str, value: Any) -> np.ndarray:
    try:
        r = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise PoseFileError(p, where, "is not a 3x3 numeric matrix") from None
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise PoseFileError(p, where, f"must be a finite 3x3 matrix, got shape {r.shape}")
    return r


def _pose_list(p: str, entries: Any, scale: float) -> tuple:
    """The `poses:` form: [{robot: POSE, camera: POSE, image?: name}, ...]."""
    if not isinstance(entries, list) or not entries:
        raise PoseFileError(p, 'key "poses"', "must be a non-empty list of {robot, camera} entries")
    robot, camera, images = [], [], []
    for k, e in enumerate(entries):
        where = f"poses[{k}]"
        if not isinstance(e, dict) or "robot" not in e or "camera" not in e:
            raise PoseFileError(p, where, "needs both 'robot' (base_T_flange) and 'camera' (camera_T_target)")
        robot.append(_pose_entry(p, f"{where}.robot", e["robot"], scale))
        camera.append(_pose_entry(p, f"{where}.camera", e["camera"], scale))
        image = e.get("image")
        if image is not None and not isinstance(image, str):
            raise PoseFileError(p, f"{where}.image", f"is {type(image).__name__}, not a file name")
        images.append(image)
    return np.array(robot), np.array(camera), images


def _easy_handeye_samples(p: str, entries: Any, scale: float, setup: Optional[str]) -> PoseData:
    """easy_handeye2's `.samples` file (a SampleList message as YAML). Its robot transform is
    base_T_effector eye-in-hand but effector_T_base eye-to-hand (easy_handeye2's sampler looks it
    up the other way round), so the setup must be known; tracking is camera_T_marker."""
    if setup is None:
        raise PoseFileError(p, 'key "samples"', "is an easy_handeye2 sample list, which does not store the setup, "
                            "and its robot transform means base_T_effector eye-in-hand but effector_T_base "
                            "eye-to-hand", "pass --setup eye_in_hand or eye_to_hand")
    setup = _setup(p, "setup", setup)
    if not isinstance(entries, list) or not entries:
        raise PoseFileError(p, 'key "samples"', "must be a non-empty list of {robot, tracking} samples")
    robot, camera = [], []
    for k, e in enumerate(entries):
        where = f"samples[{k}]"
        if not isinstance(e, dict) or "robot" not in e or "tracking" not in e:
            raise PoseFileError(p, where, "needs both 'robot' and 'tracking' transforms")
        r = _pose_entry(p, f"{where}.robot", e["robot"], scale)
        robot.append(np.linalg.inv(r) if setup == "eye_to_hand" else r)
        camera.append(_pose_entry(p, f"{where}.tracking", e["tracking"], scale))
    return PoseData(np.array(robot), np.array(camera), setup, p)


def _from_mapping(p: str, data: Any, units: Optional[str], setup: Optional[str]) -> PoseData:
    """The project's forms as a parsed JSON or YAML document (see docs/file_formats.md)."""
    if not isinstance(data, dict):
        raise PoseFileError(p, "", "top level must be a mapping with robot_poses and camera_poses, or poses",
                            "see docs/file_formats.md")
    if "samples" in data and "poses" not in data and "robot_poses" not in data:
        # easy_handeye2 does not store units: nothing is guessed, the caller says them.
        stated = units if units is not None else data.get("units")
        if stated is None:
            raise PoseFileError(p, 'key "samples"', "is an easy_handeye2 sample list, which does not store its "
                                "translation units", "pass --units m (or units=\"m\"; easy_handeye2 records ROS "
                                "transforms, which are in metres), or add units: m to the file")
        scale = _units_scale(p, "units", stated)
        return _easy_handeye_samples(p, data["samples"], scale, setup or data.get("setup"))
    scale = _read_units(p, data.get("units"), units)
    file_setup = _setup(p, 'key "setup"', data.get("setup"))
    if "poses" in data:
        if "robot_poses" in data or "camera_poses" in data:
            raise PoseFileError(p, "", 'has both "poses" and "robot_poses"/"camera_poses"', "keep one form")
        robot, camera, images = _pose_list(p, data["poses"], scale)
        return PoseData(robot, camera, file_setup, p, images if any(i is not None for i in images) else None)
    for key in ("robot_poses", "camera_poses"):
        if key not in data:
            raise PoseFileError(p, "", f'missing key "{key}" (or a "poses" list)', "see docs/file_formats.md")
    robot = _matrices(p, "robot_poses", data["robot_poses"], scale)
    camera = _matrices(p, "camera_poses", data["camera_poses"], scale)
    if len(robot) != len(camera):
        raise PoseFileError(p, "", f"has {len(robot)} robot poses but {len(camera)} camera poses",
                            "give one camera pose per robot pose, in the same order")
    return PoseData(robot, camera, file_setup, p)


def read_json_poses(path: Union[str, Path], *, units: Optional[str] = None,
                    setup: Optional[str] = None) -> PoseData:
    """Reads the project's JSON forms (or MoveIt's `pose_samples.json`, detected by its shape)."""
    p = str(path)
    data = load_json(p)
    if isinstance(data, list):
        return read_moveit_samples(p, data=data, units=units)
    return _from_mapping(p, data, units, setup)


def read_yaml_poses(path: Union[str, Path], *, units: Optional[str] = None,
                    setup: Optional[str] = None) -> PoseData:
    """Reads a YAML pose file: the project's forms (the JSON keys, or a `poses:` list of
    translation + labelled quaternion), or easy_handeye2's `.samples` (needs `setup`)."""
    p = str(path)
    data = load_yaml(p)
    if isinstance(data, list):
        return read_moveit_samples(p, data=data, units=units)
    return _from_mapping(p, data, units, setup)


def read_moveit_samples(path: Union[str, Path], *, data: Any = None, units: Optional[str] = None) -> PoseData:
    """MoveIt calibration's sample file: a list of `[eef_wrt_world, obj_wrt_sensor]` 4x4 pairs.
    eef_wrt_world is base_T_flange; obj_wrt_sensor is camera_T_target. The file stores neither
    units nor setup: MoveIt writes metres, which is the default; `units="mm"` says otherwise."""
    p = str(path)
    if data is None:
        data = load_json(p)
    try:
        arr = np.asarray(data, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise PoseFileError(p, "", "is not a list of [4x4, 4x4] pairs") from None
    if arr.ndim != 4 or arr.shape[1:] != (2, 4, 4) or not len(arr):
        raise PoseFileError(p, "", f"has shape {arr.shape}, expected (N, 2, 4, 4) pairs of 4x4 matrices")
    _finite(p, "pairs", arr)
    scale = _units_scale(p, "units", units if units is not None else "m")
    arr = arr.copy()
    arr[:, :, :3, 3] *= scale
    return PoseData(arr[:, 0].copy(), arr[:, 1].copy(), None, p)


def _pose_from_row(p: str, line: int, side: str, row: dict, scale: float) -> np.ndarray:
    v = {}
    for f in CSV_FIELDS:
        text = row[f"{side}_{f}"]
        try:
            v[f] = float(text)
        except ValueError:
            raise PoseFileError(p, f"line {line}", f"column {side}_{f}: {text[:40]!r} is not a number") from None
    if not all(np.isfinite(list(v.values()))):
        raise PoseFileError(p, f"line {line}", f"{side} pose contains NaN or infinity")
    m = np.eye(4)
    m[:3, :3] = _rotation(p, f"line {line}: {side} quaternion", np.array([v["qw"], v["qx"], v["qy"], v["qz"]]), "wxyz")
    m[:3, 3] = [v["x"] * scale, v["y"] * scale, v["z"] * scale]
    return m


def read_csv_poses(path: Union[str, Path], *, units: Optional[str] = None) -> PoseData:
    """Reads the project's CSV form (see the module docs)."""
    p = str(path)
    lines = read_text(p, CSV).splitlines()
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
    try:
        fieldnames = reader.fieldnames or []
    except csv.Error as exc:
        raise PoseFileError(p, f"line {body_start + 1}", f"header is not valid CSV ({exc})") from None
    needed = [f"{side}_{f}" for side in ("robot", "camera") for f in CSV_FIELDS]
    missing = [c for c in needed if c not in fieldnames]
    if missing:
        raise PoseFileError(p, f"line {body_start + 1}", f"header lacks columns {', '.join(missing)}",
                            "name the columns robot_x, ..., robot_qw, ..., camera_qz (see docs/file_formats.md)")
    robot: List[np.ndarray] = []
    camera: List[np.ndarray] = []
    for row in _csv_rows(p, reader, body_start):
        line = body_start + reader.line_num  # the reader counts the lines it consumed, blank ones too
        if None in row.values() or None in row:
            raise PoseFileError(p, f"line {line}", "has the wrong number of fields")
        robot.append(_pose_from_row(p, line, "robot", row, scale))
        camera.append(_pose_from_row(p, line, "camera", row, scale))
    if not robot:
        raise PoseFileError(p, "", "has no pose rows")
    return PoseData(np.array(robot), np.array(camera), _setup(p, "header", meta.get("setup")), p)


def _csv_rows(p: str, reader: csv.DictReader, body_start: int) -> Iterator[dict]:
    """The reader's rows; a CSV syntax error (e.g. a field over the csv module's 128 KiB limit)
    becomes a PoseFileError naming the line."""
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:  # the reader has not counted the line it failed on
            raise PoseFileError(p, f"line {body_start + reader.line_num + 1}", f"is not valid CSV ({exc})") from None
        yield row


def load_poses(path: Union[str, Path], *, units: Optional[str] = None, setup: Optional[str] = None) -> PoseData:
    """Reads a pose file by its extension: `.json`, `.yaml`/`.yml`, `.samples` (easy_handeye2) or
    `.csv`. `setup` is needed only by files whose meaning depends on it (easy_handeye2 samples)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".json":
        return read_json_poses(path, units=units, setup=setup)
    if suffix in (".yaml", ".yml", ".samples"):
        return read_yaml_poses(path, units=units, setup=setup)
    if suffix == ".csv":
        return read_csv_poses(path, units=units)
    raise PoseFileError(str(path), "", f"unknown file type {suffix!r}",
                        "use a .json, .yaml, .samples or .csv pose file (docs/file_formats.md)")
