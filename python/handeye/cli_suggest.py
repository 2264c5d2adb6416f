"""`handeye suggest`: the next robot poses to record, read from files and printed. No maths here:
it calls handeye.plan (docs/next_pose.md)."""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path
from typing import Any, List, Optional

import numpy as np

from .api import SETUPS
from .cli_io import UsageError, table
from .errors import PoseFileError, WeakDataWarning
from .io import load_poses
from .io.export import rpy_from_matrix
from .io.textfile import load_yaml
from .plan import candidate_poses, suggest_poses

UNITS = {"m": 1.0, "mm": 1e-3}


def read_candidates(path: str, units: Optional[str]) -> np.ndarray:
    """(M, 4, 4) base_T_flange in metres from a JSON or YAML file: {"units": "m", "candidates":
    [4x4, ...]} (or "robot_poses"), or a pose file, whose robot poses are taken."""
    p = str(path)
    suffix = Path(p).suffix.lower()
    try:
        text = Path(p).read_text(encoding="utf-8")
    except OSError as exc:
        raise PoseFileError(p, "", f"cannot be read ({exc.strerror or exc})") from None
    if suffix in (".yaml", ".yml"):
        data = load_yaml(p, "reading YAML candidate files")
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise PoseFileError(p, f"line {exc.lineno}", f"is not valid JSON ({exc.msg})") from None
    key = "candidates" if isinstance(data, dict) and "candidates" in data else "robot_poses"
    if isinstance(data, dict) and key in data and "camera_poses" not in data:
        file_units = data.get("units")
        if file_units is None and units is None:
            raise PoseFileError(p, "", 'has no "units"', 'add "units": "m" (or "mm"), or pass --units')
        chosen = file_units if file_units is not None else units
        if chosen not in UNITS:
            raise PoseFileError(p, 'key "units"', f"units {chosen!r} are not known", 'use "m" or "mm"')
        try:
            arr = np.asarray(data[key], dtype=np.float64)
        except (TypeError, ValueError):
            raise PoseFileError(p, f'key "{key}"', "is not a list of 4x4 numeric matrices") from None
        if arr.ndim != 3 or arr.shape[1:] != (4, 4) or len(arr) == 0:
            raise PoseFileError(p, f'key "{key}"', f"has shape {arr.shape}, expected (M, 4, 4) with M >= 1",
                                "write each base_T_flange as a 4x4 row-major matrix")
        arr = arr.copy()
        arr[:, :3, 3] *= UNITS[chosen]
        return arr
    return load_poses(p, units=units).robot_poses


def _start(args: argparse.Namespace, robot: np.ndarray) -> np.ndarray:
    if args.around == "last":
        return robot[-1]
    try:
        k = int(args.around)
    except ValueError:
        raise UsageError(f"--around takes 'last' or a pose index, got {args.around!r}") from None
    if not -len(robot) <= k < len(robot):
        raise UsageError(f"--around {k}: the file has {len(robot)} poses")
    return robot[k]


def _image_size(text: Optional[str]) -> Optional[tuple]:
    if text is None:
        return None
    w, sep, h = text.lower().partition("x")
    try:
        return (int(w), int(h)) if sep else None
    except ValueError:
        return None


def run(args: argparse.Namespace) -> int:
    data = load_poses(args.file, units=args.units, setup=args.setup)
    setup = args.setup or data.setup
    if setup is None:
        raise UsageError(f"{args.file} does not state the setup; pass --setup eye_in_hand or eye_to_hand")
    if args.candidates:
        cands = read_candidates(args.candidates, args.units)
        origin = args.candidates
    else:
        start = _start(args, data.robot_poses)
        cands = candidate_poses(start, rotation_deg=args.rotation_deg, translation_mm=args.translation_mm,
                                count=args.count, seed=args.seed)
        origin = (f"{args.count} generated around pose {args.around} (+-{args.rotation_deg:g} deg, "
                  f"+-{args.translation_mm:g} mm, seed {args.seed})")
    size = _image_size(args.image_size)
    if args.image_size is not None and size is None:
        raise UsageError(f"--image-size takes WIDTHxHEIGHT in pixels, e.g. 1280x720, got {args.image_size!r}")
    visibility: dict = {}
    if args.intrinsics or args.board or size:
        visibility = dict(intrinsics=args.intrinsics, image_size=size, board=args.board,
                          max_view_angle_deg=args.max_view_angle)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WeakDataWarning)
        s = suggest_poses(data.robot_poses, data.camera_poses, cands, setup=setup, k=args.k, **visibility)
    filtered = bool(visibility)
    if args.format == "json":
        print(json.dumps(to_json(s, setup, origin, len(cands), filtered), indent=2))
    else:
        print("\n".join(text_lines(s, setup, args.file, origin, len(cands), len(data.robot_poses), filtered)))
    return 0


def _sigmas(values: np.ndarray) -> Optional[list]:
    """A sigma triple for JSON: None while X is not determined (inf, which JSON cannot hold)."""
    return values.tolist() if np.all(np.isfinite(values)) else None


def to_json(s: Any, setup: str, origin: str, count: int, filtered: bool = False) -> dict:
    """The suggestion as JSON: while X is not determined the sigmas and gains are null and each row
    has the axis scatter's eigenvalues (`axis_spread`); `visibility_applied` says whether the
    visibility filter asked for (`filtered`) could run."""
    rows = []
    for rank, (i, pose, sr, st, g) in enumerate(zip(s.indices, s.poses, s.predicted_sigma_rotation_deg,
                                                    s.predicted_sigma_translation_mm, s.gains), 1):
        row = {"rank": rank, "index": int(i), "base_T_flange": pose.tolist(),
               "predicted_sigma_rotation_deg": _sigmas(sr), "predicted_sigma_translation_mm": _sigmas(st),
               "gain_nats": float(g) if s.x_determined else None}
        if s.axis_spread is not None:
            row["axis_spread"] = s.axis_spread[rank - 1].tolist()
        rows.append(row)
    return {"setup": setup, "criterion": s.criterion, "x_determined": bool(s.x_determined), "candidates": origin,
            "candidate_count": count, "visibility_applied": bool(filtered and s.visible is not None),
            "visible": None if s.visible is None else int(np.sum(s.visible)),
            "sigma_rotation_deg": _sigmas(s.sigma_rotation_deg),
            "sigma_translation_mm": _sigmas(s.sigma_translation_mm), "suggestions": rows}


def text_lines(s: Any, setup: str, source: str, origin: str, count: int, n_poses: int,
               filtered: bool = False) -> List[str]:
    lines = [f"handeye suggest: {setup}, {n_poses} poses in {source}; candidates: {origin}"]
    if s.x_determined:
        lines.append(f"X now (1 sigma): rotation {' '.join(f'{v:.4f}' for v in s.sigma_rotation_deg)} deg, "
                     f"translation {' '.join(f'{v:.3f}' for v in s.sigma_translation_mm)} mm")
    else:
        lines.append("X is not determined by these poses yet: the poses below spread the robot's rotation axes "
                     "(no sigma is predicted until X is determined)")
        if filtered:
            lines.append("the visibility filter needs X to predict the views: not applied; check that the board is "
                         "in view at each pose")
    if s.visible is not None:
        lines.append(f"{int(np.sum(s.visible))} of {count} candidates see the whole board at a usable angle")
    rows = []
    for rank, (i, pose, sr, st, g) in enumerate(zip(s.indices, s.poses, s.predicted_sigma_rotation_deg,
                                                    s.predicted_sigma_translation_mm, s.gains), 1):
        t = pose[:3, 3] * 1e3
        rpy = np.degrees(rpy_from_matrix(pose[:3, :3]))
        sigma = (f"{max(sr):.4f}", f"{max(st):.3f}", f"{g:.2f}") if s.x_determined else ("-", "-", "-")
        rows.append([str(rank), str(int(i)), *sigma,
                     " ".join(f"{v:+.1f}" for v in t), " ".join(f"{v:+.2f}" for v in rpy)])
    lines.append("next poses, best first (sigma: X's largest per-axis 1 sigma predicted after this pose and the "
                 "ones above it):" if s.x_determined else "next poses, best first:")
    lines += table(["rank", "candidate", "sigma deg", "sigma mm", "gain", "base_T_flange xyz (mm)",
                    "roll pitch yaw (deg)"], rows)
    lines.append(f"criterion: {s.criterion}")
    return lines


def add_parser(sub: Any) -> None:
    p = sub.add_parser("suggest", help="the next robot poses to record, chosen by the information they add",
                       description="Calibrates the poses so far and ranks candidate robot poses (base_T_flange) "
                       "by how much each would shrink X's uncertainty (D-optimal, greedy); while the poses do not "
                       "determine X, by how much each spreads the robot's rotation axes; docs/next_pose.md.")
    p.add_argument("file", help="the poses so far: a pose file (docs/file_formats.md)")
    p.add_argument("--candidates", metavar="FILE", help='candidate robot poses: JSON/YAML {"units": "m", '
                   '"candidates": [4x4, ...]} or a pose file; without, candidates are generated around --around')
    p.add_argument("-k", type=int, default=1, help="how many poses to suggest (default 1)")
    p.add_argument("--setup", choices=SETUPS, help="overrides the file's setup")
    p.add_argument("--units", choices=("m", "mm"), help="translation units when the files do not state them")
    p.add_argument("--format", choices=("text", "json"), default="text")
    g = p.add_argument_group("generated candidates (without --candidates)")
    g.add_argument("--around", default="last", help="'last' (default) or the index of the pose to generate around")
    g.add_argument("--rotation-deg", type=float, default=25.0, help="rotation range about the flange axes (25)")
    g.add_argument("--translation-mm", type=float, default=100.0, help="translation range per axis (100)")
    g.add_argument("--count", type=int, default=500, help="how many candidates (500)")
    g.add_argument("--seed", type=int, default=0)
    v = p.add_argument_group("visibility filter (all three, or intrinsics that state the image size)")
    v.add_argument("--intrinsics", metavar="FILE", help="camera intrinsics (OpenCV YAML/JSON or ROS camera_info)")
    v.add_argument("--image-size", metavar="WxH", help="image size in pixels, e.g. 1280x720")
    v.add_argument("--board", metavar="SPEC", help="the board, e.g. charuco:5x7:0.036195:0.018256:DICT_6X6_250")
    v.add_argument("--max-view-angle", type=float, default=60.0, help="largest angle between the board's normal "
                   "and the line of sight, degrees (60)")
    p.set_defaults(run=run)
