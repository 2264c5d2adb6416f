"""The answer in the forms robot stacks read: JSON and YAML (the transform as a matrix, as a
translation with a labelled quaternion, and as xyz with roll-pitch-yaw), a ROS 2
static_transform_publisher command and launch snippet, and a URDF joint. Frame names are the
caller's. Files are written atomically (a temporary file in the same folder, then a rename), so a
failed write leaves no half-written file.

Roll-pitch-yaw is URDF's and ROS's convention: fixed axes, R = Rz(yaw) @ Ry(pitch) @ Rx(roll), in
radians; quaternions are Hamilton, and every key names its order.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Dict, Optional, Union

import numpy as np

from .. import _core
from ..errors import InvalidInputError

#: Export formats and what each writes.
FORMATS: Dict[str, str] = {
    "json": "JSON: matrix, translation + quaternion (xyzw and wxyz), xyz + roll-pitch-yaw, frames",
    "yaml": "YAML with the same keys as json",
    "ros2": "ROS 2 static_transform_publisher command line",
    "ros2-launch": "ROS 2 Python launch file starting a static_transform_publisher",
    "urdf": "URDF fixed joint between the two frames",
}

#: The frames X maps between, by setup: (parent, child) as X = parent_T_child.
DEFAULT_FRAMES = {"eye_in_hand": ("tool0", "camera"), "eye_to_hand": ("base_link", "camera")}


def _transform(x: Any) -> np.ndarray:
    """A checked 4x4 rigid transform from a Calibration or an array."""
    m = getattr(x, "X", x)
    try:
        m = np.asarray(m, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInputError(f"export: the transform must be a 4x4 array or a Calibration ({exc})") from None
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise InvalidInputError(f"export: the transform must be a finite 4x4 array, got shape {m.shape}")
    # Raises InvalidInputError naming the defect if the rotation block is not a rotation.
    _core.rotation_to_quaternion_wxyz(np.ascontiguousarray(m[:3, :3]))
    return m


def rpy_from_matrix(r: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) in radians with R = Rz(yaw) Ry(pitch) Rx(roll) (URDF, ROS)."""
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) < 1e-12:
        # Gimbal lock (pitch = +-90 deg): only roll - yaw (or roll + yaw) is defined; take yaw = 0.
        return np.array([math.atan2(-r[1, 2], r[1, 1]), pitch, 0.0])
    return np.array([math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])])


def _frames(x: Any, parent: Optional[str], child: Optional[str]) -> tuple:
    setup = getattr(x, "setup", None)
    default = DEFAULT_FRAMES.get(setup or "", ("parent", "child"))
    parent, child = parent or default[0], child or default[1]
    for name, value in (("parent", parent), ("child", child)):
        if not isinstance(value, str) or not value.strip() or any(c.isspace() or c in "\"'<>&" for c in value):
            raise InvalidInputError(
                f"export: the {name} frame name {value!r} must be a non-empty name without spaces, quotes or <>&"
            )
    return parent, child


def transform_record(x: Any, parent: Optional[str] = None, child: Optional[str] = None) -> Dict[str, Any]:
    """Everything the text formats are made from, as a JSON-ready dict.

    `x` is a Calibration (its X, setup and uncertainty are used) or a 4x4 array; `parent` and
    `child` name the frames of X = parent_T_child (defaults by setup: tool0/camera eye-in-hand,
    base_link/camera eye-to-hand).
    """
    m = _transform(x)
    parent, child = _frames(x, parent, child)
    w, qx, qy, qz = _core.rotation_to_quaternion_wxyz(np.ascontiguousarray(m[:3, :3]))
    rpy = rpy_from_matrix(m[:3, :3])
    record: Dict[str, Any] = {
        "parent_frame": parent,
        "child_frame": child,
        "transform": f"{parent}_T_{child}",
        "matrix": m.tolist(),
        "translation_m": m[:3, 3].tolist(),
        "quaternion_xyzw": [qx, qy, qz, w],
        "quaternion_wxyz": [w, qx, qy, qz],
        "rpy_rad": rpy.tolist(),
        "rpy_deg": np.degrees(rpy).tolist(),
        "rpy_convention": "fixed axes: R = Rz(yaw) Ry(pitch) Rx(roll) (URDF, ROS)",
    }
    setup = getattr(x, "setup", None)
    if setup is not None:
        record["setup"] = setup
    sr, st = getattr(x, "sigma_rotation_deg", None), getattr(x, "sigma_translation_mm", None)
    if sr is not None and st is not None:
        record["sigma_rotation_deg"] = [float(v) for v in sr]
        record["sigma_translation_mm"] = [float(v) for v in st]
    return record


def _yaml(value: Any, indent: int = 0) -> str:
    """A small YAML writer for the record's types (dicts, lists of numbers or lists, strings)."""
    pad = " " * indent
    lines = []
    for key, v in value.items():
        if isinstance(v, dict):
            lines.append(f"{pad}{key}:")
            lines.append(_yaml(v, indent + 2))
        elif isinstance(v, list) and v and isinstance(v[0], list):
            lines.append(f"{pad}{key}:")
            lines += [f"{pad}  - [{', '.join(repr(float(c)) for c in row)}]" for row in v]
        elif isinstance(v, list):
            lines.append(f"{pad}{key}: [{', '.join(repr(float(c)) for c in v)}]")
        elif isinstance(v, str):
            lines.append(f"{pad}{key}: {json.dumps(v)}")
        else:
            lines.append(f"{pad}{key}: {v!r}")
    return "\n".join(lines)


def _numbers(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def export_text(x: Any, fmt: str, parent: Optional[str] = None, child: Optional[str] = None) -> str:
    """The calibration (or 4x4 transform) in format `fmt` (one of FORMATS), as text."""
    if fmt not in FORMATS:
        raise InvalidInputError(f"export: unknown format {fmt!r}; use one of {', '.join(FORMATS)}")
    r = transform_record(x, parent, child)
    (tx, ty, tz), (qx, qy, qz, qw), (roll, pitch, yaw) = r["translation_m"], r["quaternion_xyzw"], r["rpy_rad"]
    p, c = r["parent_frame"], r["child_frame"]
    if fmt == "json":
        return json.dumps(r, indent=2) + "\n"
    if fmt == "yaml":
        return "# handeye calibration: " + r["transform"] + " (metres, radians)\n" + _yaml(r) + "\n"
    args = (f"--x {tx:.9g} --y {ty:.9g} --z {tz:.9g} --qx {qx:.9g} --qy {qy:.9g} --qz {qz:.9g} --qw {qw:.9g} "
            f"--frame-id {p} --child-frame-id {c}")
    if fmt == "ros2":
        return f"ros2 run tf2_ros static_transform_publisher {args}\n"
    if fmt == "ros2-launch":
        arg_list = ", ".join(json.dumps(a) for a in args.split(" "))
        return (
            f'"""Publishes the hand-eye calibration {p}_T_{c} (written by handeye)."""\n'
            "from launch import LaunchDescription\n"
            "from launch_ros.actions import Node\n\n\n"
            "def generate_launch_description():\n"
            "    return LaunchDescription([\n"
            "        Node(\n"
            '            package="tf2_ros",\n'
            '            executable="static_transform_publisher",\n'
            f'            name="handeye_{p}_to_{c}",\n'
            f"            arguments=[{arg_list}],\n"
            "        ),\n"
            "    ])\n"
        )
    # urdf
    return (
        f'<joint name="{p}_to_{c}" type="fixed">\n'
        f'  <parent link="{p}"/>\n'
        f'  <child link="{c}"/>\n'
        f'  <origin xyz="{_numbers((tx, ty, tz))}" rpy="{_numbers((roll, pitch, yaw))}"/>\n'
        "</joint>\n"
    )


def write_atomic(path: Union[str, Path], text: str) -> None:
    """Writes text to path through a temporary file in the same folder and a rename (keeping an
    existing file's permissions)."""
    path = Path(path)
    if not path.parent.is_dir():
        raise InvalidInputError(f"{path}: the folder {path.parent} does not exist; create it or choose another path")
    mode = path.stat().st_mode & 0o777 if path.exists() else 0o644
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, mode)  # mkstemp's 0600 would otherwise replace the file's permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def format_for(path: Union[str, Path], fmt: Optional[str] = None) -> str:
    """The export format: `fmt` if given, else from the suffix (.json, .yaml/.yml, .urdf/.xacro,
    .launch.py, .sh for the ros2 command)."""
    name = str(path)
    if fmt is not None:
        if fmt not in FORMATS:
            raise InvalidInputError(f"{name}: unknown export format {fmt!r}; use one of {', '.join(FORMATS)}")
        return fmt
    by_suffix = [(".launch.py", "ros2-launch"), (".json", "json"), (".yaml", "yaml"), (".yml", "yaml"),
                 (".urdf", "urdf"), (".xacro", "urdf"), (".sh", "ros2")]
    found = next((f for suffix, f in by_suffix if name.endswith(suffix)), None)
    if found is None:
        raise InvalidInputError(f"{name}: cannot tell the format from the suffix; pass one of {', '.join(FORMATS)}")
    return found


def export(x: Any, path: Union[str, Path], fmt: Optional[str] = None, parent: Optional[str] = None,
           child: Optional[str] = None) -> str:
    """Writes the export to path (format from `fmt`, else from the suffix, see format_for) and
    returns the text."""
    text = export_text(x, format_for(path, fmt), parent, child)
    write_atomic(path, text)
    return text
