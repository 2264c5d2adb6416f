"""Which image goes with which robot pose: a pose file that names the image of each pose, or
images paired with the poses in sorted file-name order.

Pose files:
- ROS-Industrial `cal_data.yaml`: `data: [{image: images/0.png, pose: poses/0.yaml}, ...]`, each
  pose file `x y z qx qy qz qw` (metres, base_T_flange);
- JSON: `{"units": "m" | "mm", "robot_poses": [4x4, ...], "images": [name, ...]}` (`images`
  optional: without it, the images of the folder in sorted order).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import List, Optional, Tuple, Union

import numpy as np

from ..errors import PoseFileError
from ..io.quaternions import norm_error, norms, rotation_matrices
from ..io.textfile import load_json, load_yaml

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm")


def images_in(folder: Union[str, Path]) -> List[Path]:
    """The image files of a folder, sorted by name (natural order: 2 before 10)."""
    d = Path(folder)
    if not d.is_dir():
        raise PoseFileError(str(d), "", "is not a folder of images")
    def natural(p: Path) -> list:
        # re.split with a group alternates text and digit runs, so parts compare str to str, int to int.
        return [int(t) if i % 2 else t for i, t in enumerate(re.split(r"(\d+)", p.name))]

    try:
        return sorted((p for p in d.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES), key=natural)
    except OSError as exc:
        raise PoseFileError(str(d), "", f"cannot be listed ({exc.strerror or exc})") from None


def _resolve(name: str, bases: List[Path], where: str, pose_file: str) -> Path:
    try:
        found = _find_image(name, bases)
    except (OSError, ValueError) as exc:  # a name the file system refuses: too long, a NUL character
        raise PoseFileError(pose_file, where, f"names image {name[:80]!r}, which cannot be looked up ({exc})") from None
    if found is None:
        raise PoseFileError(pose_file, where, f"names image {name[:80]!r}, which does not exist",
                            "check the path (relative to the pose file or --images)")
    return found


def _find_image(name: str, bases: List[Path]) -> Optional[Path]:
    for base in bases:
        p = (base / name) if not Path(name).is_absolute() else Path(name)
        if p.exists():
            return p
        # The same image stored under another image format (a converted copy).
        same = [q for q in p.parent.glob(p.stem + ".*") if q.suffix.lower() in IMAGE_SUFFIXES] \
            if p.parent.is_dir() else []
        if len(same) == 1:
            return same[0]
    return None


def _pose_yaml(path: Path, where: str, pose_file: str) -> np.ndarray:
    try:
        found = path.is_file()
    except (OSError, ValueError):  # a name the file system refuses: too long, a NUL character
        found = False
    if not found:
        raise PoseFileError(pose_file, where, f"pose file {str(path)[:200]!r} does not exist",
                            "check the path (relative to the cal_data.yaml)")
    d = load_yaml(path, "reading cal_data.yaml pose files")
    try:
        values = np.array([float(d[k]) for k in ("x", "y", "z", "qx", "qy", "qz", "qw")])
    except (KeyError, TypeError, ValueError, OverflowError, IndexError):
        raise PoseFileError(str(path), "", "needs numbers x, y, z, qx, qy, qz, qw (metres)") from None
    if not np.all(np.isfinite(values)):
        raise PoseFileError(str(path), "", "contains NaN or infinity")
    if not norm_error(values[3:]) < 0.1:
        raise PoseFileError(str(path), "", f"quaternion norm is {float(norms(values[3:])):.4f}, not 1")
    m = np.eye(4)
    m[:3, :3] = rotation_matrices(values[3:], "xyzw")
    m[:3, 3] = values[:3]
    return m


def image_pose_pairs(pose_file: Union[str, Path],
                     images: Optional[Union[str, Path]] = None) -> Tuple[List[Path], np.ndarray]:
    """(image paths, (N, 4, 4) base_T_flange in metres), paired as the pose file says."""
    pf = Path(pose_file)
    p = str(pf)
    bases = ([Path(images)] if images else []) + [pf.parent]
    if not pf.exists():
        raise PoseFileError(p, "", "does not exist")
    if pf.suffix.lower() in (".yaml", ".yml"):
        d = load_yaml(pf, "reading cal_data.yaml")
        entries = d.get("data") if isinstance(d, dict) else None
        if not isinstance(entries, list) or not entries:
            raise PoseFileError(p, "data", "needs a list of {image, pose} entries (ROS-Industrial cal_data.yaml)")
        paths, poses = [], []
        for k, e in enumerate(entries):
            where = f"data[{k}]"
            if not isinstance(e, dict) or "image" not in e or "pose" not in e:
                raise PoseFileError(p, where, "needs both 'image' and 'pose'")
            paths.append(_resolve(str(e["image"]), bases, where, p))
            poses.append(_pose_yaml(pf.parent / str(e["pose"]), where, p))
        return paths, np.array(poses)
    d = load_json(pf)
    if not isinstance(d, dict) or "robot_poses" not in d:
        raise PoseFileError(p, "", "needs 'robot_poses' (and 'units'; 'images' optional)")
    units = d.get("units")
    scale = {"m": 1.0, "mm": 1e-3}.get(units) if isinstance(units, str) else None
    if scale is None:
        raise PoseFileError(p, "units", f"must be 'm' or 'mm', got {d.get('units')!r}")
    try:
        robot = np.array(d["robot_poses"], dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise PoseFileError(p, "robot_poses", "is not a list of 4x4 matrices") from None
    if robot.ndim != 3 or robot.shape[1:] != (4, 4):
        raise PoseFileError(p, "robot_poses", f"has shape {robot.shape}, expected (N, 4, 4)")
    bad = np.flatnonzero(~np.isfinite(robot).all(axis=(1, 2)))
    if bad.size:
        raise PoseFileError(p, f"robot_poses[{bad[0]}]", "contains NaN or infinity")
    robot[:, :3, 3] *= scale
    if "images" in d:
        names = d["images"]
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise PoseFileError(p, "images", "must be a list of image file names")
        paths = [_resolve(n, bases, f"images[{k}]", p) for k, n in enumerate(names)]
    else:
        if not images:
            raise PoseFileError(p, "images", "is missing; name the image of each pose, or pass --images DIR")
        paths = images_in(images)
    if len(paths) != len(robot):
        raise PoseFileError(p, "", f"{len(robot)} robot poses for {len(paths)} images",
                            "give one image per robot pose (sorted file names pair with the poses in order)")
    return paths, robot
