"""Unsynchronised pose streams: reading time-stamped poses, pairing them by time with
interpolation (slerp for rotation, linear for translation), and estimating the clock offset
between the robot and the camera.

Convention: a camera sample stamped t was taken when the robot's clock read t + offset. The
offset is found in two steps: the angular speed of the robot and of the camera is the same signal
whatever X is (A = X B X^-1 rotates by the same angle as B), so the cross-correlation of the two
speed profiles gives a coarse offset; then a search around it minimises the
rotation misfit of A X = X B over the paired poses (a 1 ms grid near the coarse lag).

Streams as recorded: a 100 Hz motion-capture or tf stream often repeats a time stamp. Exact repeats
are accepted: rows with the same stamp and pose collapse to one, rows with the same stamp and
different poses are averaged (chordal mean of the rotations, mean of the translations), and the
stream says how many (`StampedPoses.note`). Only a stamp that goes backwards is refused, naming its
line (or message).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Tuple, Union

import numpy as np

from ..api import calibrate
from ..chain import chordal_mean
from ..errors import HandEyeError, InvalidInputError, PoseFileError
from .quaternions import ORDERS, rotation_matrices
from .textfile import STREAM, read_text

#: How far from 1 a stream's quaternion norm may be (it is then normalised): streams are often
#: written with few digits, and a norm off by more means a wrong column order or a corrupt row.
QUATERNION_TOLERANCE = 0.1


@dataclass(frozen=True)
class StampedPoses:
    """Poses with time stamps: `times` (N,) seconds, strictly increasing; `poses` (N, 4, 4), metres.

    `collapsed` and `averaged` say what reading did with repeated stamps: rows dropped because
    they repeat the stamp and the pose of another row, and stamps whose rows carried different
    poses and were averaged into one."""

    times: np.ndarray
    poses: np.ndarray
    collapsed: int = 0
    averaged: int = 0

    @property
    def note(self) -> Optional[str]:
        """What was done with repeated time stamps, in words, or None if there were none."""
        parts = []
        if self.collapsed:
            parts.append(f"{self.collapsed} row{'s' if self.collapsed > 1 else ''} repeating the time stamp and pose "
                         "of another dropped")
        if self.averaged:
            parts.append(f"{self.averaged} time stamp{'s' if self.averaged > 1 else ''} carrying different poses "
                         "averaged (chordal mean of the rotations, mean of the translations)")
        return "; ".join(parts) or None


def merge_repeated_stamps(source: str, times: np.ndarray, poses: np.ndarray,
                          place: Callable[[int], str]) -> StampedPoses:
    """Samples in the order recorded -> StampedPoses: exact repeats of a stamp merged (module
    docs); a stamp that goes backwards refused, named by `place(index)` (a line or a message)."""
    steps = np.diff(times)
    backwards = np.flatnonzero(steps < 0)
    if backwards.size:
        k = int(backwards[0]) + 1
        raise PoseFileError(source, place(k), f"time {float(times[k])!r} goes backwards (the sample before, "
                            f"{place(k - 1)}, is at {float(times[k - 1])!r})",
                            "sort the samples by time, or cut the recording where its clock jumps")
    starts = np.flatnonzero(np.concatenate([[True], steps > 0]))
    if len(starts) == len(times):
        return StampedPoses(times, poses)
    ends = np.append(starts[1:], len(times))
    merged = poses[starts].copy()
    collapsed = averaged = 0
    for k in np.flatnonzero(ends - starts > 1):
        # A row repeating another exactly is one measurement recorded twice: it counts once.
        distinct = np.unique(poses[starts[k]:ends[k]].reshape(-1, 16), axis=0).reshape(-1, 4, 4)
        collapsed += ends[k] - starts[k] - len(distinct)
        if len(distinct) > 1:
            merged[k] = chordal_mean(distinct)
            averaged += 1
    return StampedPoses(times[starts], merged, int(collapsed), averaged)


def read_stamped_poses(path: Union[str, Path], *, units: str, quaternion_order: str = "xyzw",
                       invert: bool = False) -> StampedPoses:
    """Reads `t x y z q q q q` rows (TUM trajectories; commas or spaces; `#` comments).

    `units` ("m" or "mm") scales the translations to metres; `quaternion_order` is "xyzw" (TUM,
    ROS) or "wxyz"; `invert=True` inverts every pose (e.g. a target_T_camera stream read as
    camera_T_target). Rows must not go back in time; rows repeating a stamp are merged (module
    docs) and counted in the result's `note`.
    """
    p = str(path)
    scale = {"m": 1.0, "mm": 1e-3}.get(units) if isinstance(units, str) else None
    if scale is None:
        raise PoseFileError(p, "", f"units must be 'm' or 'mm', got {units!r}")
    if not isinstance(quaternion_order, str) or quaternion_order not in ORDERS:
        raise PoseFileError(p, "", f"quaternion_order must be 'xyzw' or 'wxyz', got {quaternion_order!r}")
    text = read_text(p, STREAM)
    rows, lines = [], []
    for line_no, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        fields = line.replace(",", " ").split()
        try:
            values = [float(v) for v in fields]
        except ValueError:
            raise PoseFileError(p, f"line {line_no}", f"has a field that is not a number: {line[:60]!r}") from None
        if len(values) != 8 or not all(math.isfinite(v) for v in values):
            raise PoseFileError(p, f"line {line_no}", f"needs 8 finite numbers (t x y z and a quaternion), "
                                f"got {len(values)}")
        norm = math.sqrt(sum(v * v for v in values[4:8]))
        if not abs(norm - 1.0) < QUATERNION_TOLERANCE:
            raise PoseFileError(p, f"line {line_no}", f"quaternion norm is {norm:.4f}, not 1",
                                "check the column order (t x y z qx qy qz qw for xyzw)")
        rows.append(values)
        lines.append(line_no)
    if len(rows) < 2:
        raise PoseFileError(p, "", f"has {len(rows)} poses; a stream needs at least 2")
    values = np.array(rows)
    poses = np.tile(np.eye(4), (len(values), 1, 1))
    poses[:, :3, :3] = rotation_matrices(values[:, 4:8], quaternion_order)
    poses[:, :3, 3] = values[:, 1:4] * scale
    stream = merge_repeated_stamps(p, values[:, 0], poses, lambda k: f"line {lines[k]}")
    if len(stream.times) < 2:
        raise PoseFileError(p, "", f"has {len(stream.times)} distinct time stamps; a stream needs at least 2")
    return invert_poses(stream) if invert else stream


def invert_poses(stream: StampedPoses) -> StampedPoses:
    """The same stream with every pose inverted (repeats merged on the poses as recorded)."""
    return StampedPoses(stream.times, np.linalg.inv(stream.poses), stream.collapsed, stream.averaged)


def _slerp(r0: np.ndarray, r1: np.ndarray, s: float) -> np.ndarray:
    """Rotation s of the way from r0 to r1 (geodesic)."""
    d = r0.T @ r1
    angle = math.acos(max(-1.0, min(1.0, (np.trace(d) - 1) / 2)))
    if angle < 1e-12:
        return r0
    axis = np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]]) / (2 * math.sin(angle))
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    a = angle * s
    return r0 @ (np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * (k @ k))


def interpolate(stream: StampedPoses, query: np.ndarray,
                max_gap: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray]:
    """Poses of `stream` at the times `query`: (poses (M, 4, 4), valid (M,) bool). A query outside
    the stream, or between samples more than `max_gap` seconds apart, is not valid."""
    t = stream.times
    idx = np.searchsorted(t, query, side="right") - 1
    valid = (idx >= 0) & (idx < len(t) - 1)
    out = np.tile(np.eye(4), (len(query), 1, 1))
    for k in np.flatnonzero(valid):
        i = idx[k]
        gap = t[i + 1] - t[i]
        if max_gap is not None and gap > max_gap:
            valid[k] = False
            continue
        s = (query[k] - t[i]) / gap
        a, b = stream.poses[i], stream.poses[i + 1]
        out[k, :3, :3] = _slerp(a[:3, :3], b[:3, :3], s)
        out[k, :3, 3] = (1 - s) * a[:3, 3] + s * b[:3, 3]
    return out, valid


def pair_by_time(robot: StampedPoses, camera: StampedPoses, offset: float = 0.0,
                 max_gap: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot poses interpolated at each camera stamp + offset: (robot (K,4,4), camera (K,4,4),
    indices of the camera samples used)."""
    if not math.isfinite(offset):
        raise InvalidInputError(f"pair_by_time: offset must be a finite number of seconds, got {offset}")
    at, valid = interpolate(robot, camera.times + offset, max_gap)
    used = np.flatnonzero(valid)
    return at[used], camera.poses[used], used


def _angular_speed(stream: StampedPoses, grid: np.ndarray) -> np.ndarray:
    """Rotation angle per second between consecutive samples, at the grid (linear in time)."""
    r = stream.poses[:, :3, :3]
    rel = np.einsum("nji,njk->nik", r[:-1], r[1:])
    angle = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
    mid = (stream.times[:-1] + stream.times[1:]) / 2
    return np.interp(grid, mid, angle / np.diff(stream.times), left=np.nan, right=np.nan)


def _misfit(robot: StampedPoses, camera: StampedPoses, offset: float, setup: str, step: int) -> float:
    """Median rotation misfit (deg) of A X = X B on motions between paired poses `step` apart."""
    r, c, _ = pair_by_time(robot, camera, offset)
    if len(r) < 2 * step + 2:
        return math.inf
    idx = np.arange(0, len(r), step)
    try:
        # The misfit is the objective; the conventions are checked when the pairs are calibrated.
        cal = calibrate(r[idx], c[idx], setup=setup, method="daniilidis", pairs="consecutive", check=False)
    except HandEyeError:  # an offset whose pairs cannot be solved fits worst
        return math.inf
    return float(cal.residuals.rotation_deg_median)


def estimate_time_offset(robot: StampedPoses, camera: StampedPoses, *, setup: str,
                         search: Tuple[float, float] = (-0.5, 0.5), resolution: float = 0.005) -> float:
    """The clock offset (seconds; camera stamp + offset = robot time) that best aligns the streams.

    Coarse: the lag maximising the correlation of the two angular-speed profiles within `search`;
    fine: the A X = X B rotation misfit on a 1 ms grid within 25 ms of it.
    """
    lo, hi = search
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InvalidInputError(
            f"estimate_time_offset: search must be (low, high) seconds with low < high, got {search}")
    start = max(robot.times[0], camera.times[0])
    stop = min(robot.times[-1], camera.times[-1])
    if stop - start < 10 * (hi - lo) / 4 or stop <= start:
        raise InvalidInputError("estimate_time_offset: the streams overlap too little in time for the search range; "
                                "record longer or narrow the search")
    grid = np.arange(start, stop, resolution)
    cam_speed = _angular_speed(camera, grid)
    best, best_lag = -math.inf, 0.0
    for lag in np.arange(lo, hi + resolution / 2, resolution):
        rob_speed = _angular_speed(robot, grid + lag)
        ok = np.isfinite(rob_speed) & np.isfinite(cam_speed)
        if ok.sum() < 20:
            continue
        a, b = rob_speed[ok] - rob_speed[ok].mean(), cam_speed[ok] - cam_speed[ok].mean()
        denom = np.linalg.norm(a) * np.linalg.norm(b)
        score = float(a @ b / denom) if denom > 0 else -math.inf
        if score > best:
            best, best_lag = score, float(lag)
    if not math.isfinite(best):
        raise InvalidInputError("estimate_time_offset: the streams share too few samples to compare; "
                                "check that their time stamps use the same epoch")
    # Fine: the calibration misfit on a 1 ms grid within 25 ms of the coarse lag (a median is too
    # ragged for a bracketing search), motions about a tenth of a second apart.
    step = max(1, int(round(0.1 / max(np.median(np.diff(camera.times)), 1e-6))))
    width = max(0.025, 2 * resolution)
    fine = np.arange(best_lag - width, best_lag + width + 5e-4, 1e-3)
    misfits = [_misfit(robot, camera, float(o), setup, step) for o in fine]
    return float(fine[int(np.argmin(misfits))])
