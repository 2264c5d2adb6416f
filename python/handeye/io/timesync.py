"""Unsynchronised pose streams: reading time-stamped poses, pairing them by time with
interpolation (slerp for rotation, linear for translation), and estimating the clock offset
between the robot and the camera.

Convention: a camera sample stamped t was taken when the robot's clock read t + offset. The
offset is found in two steps: the angular speed of the robot and of the camera is the same signal
whatever X is (A = X B X^-1 rotates by the same angle as B), so the cross-correlation of the two
speed profiles gives a coarse offset; then a search around it minimises the
rotation misfit of A X = X B over the paired poses (a 1 ms grid near the coarse lag).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Tuple, Union

import numpy as np

from ..errors import InvalidInputError, PoseFileError


@dataclass(frozen=True)
class StampedPoses:
    """Poses with time stamps: `times` (N,) seconds, increasing; `poses` (N, 4, 4), metres."""

    times: np.ndarray
    poses: np.ndarray


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a Hamilton quaternion (x, y, z, w), normalised first (the readers check
    its norm)."""
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def read_stamped_poses(path: Union[str, Path], *, units: str, quaternion_order: str = "xyzw",
                       invert: bool = False) -> StampedPoses:
    """Reads `t x y z q q q q` rows (TUM trajectories; commas or spaces; `#` comments).

    `units` ("m" or "mm") scales the translations to metres; `quaternion_order` is "xyzw" (TUM,
    ROS) or "wxyz"; `invert=True` inverts every pose (e.g. a target_T_camera stream read as
    camera_T_target). Rows must be in increasing time.
    """
    p = str(path)
    scale = {"m": 1.0, "mm": 1e-3}.get(units)
    if scale is None:
        raise PoseFileError(p, "", f"units must be 'm' or 'mm', got {units!r}")
    if quaternion_order not in ("xyzw", "wxyz"):
        raise PoseFileError(p, "", f"quaternion_order must be 'xyzw' or 'wxyz', got {quaternion_order!r}")
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise PoseFileError(p, "", f"cannot be read ({exc.strerror or exc})") from None
    times, poses = [], []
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
        q = np.array(values[4:8] if quaternion_order == "xyzw" else values[5:8] + values[4:5])
        norm = np.linalg.norm(q)
        if not 0.9 < norm < 1.1:
            raise PoseFileError(p, f"line {line_no}", f"quaternion norm is {norm:.4f}, not 1",
                                "check the column order (t x y z qx qy qz qw for xyzw)")
        m = np.eye(4)
        m[:3, :3] = quat_xyzw_to_matrix(q)
        m[:3, 3] = np.array(values[1:4]) * scale
        if invert:
            m = np.linalg.inv(m)
        if times and values[0] <= times[-1]:
            raise PoseFileError(p, f"line {line_no}", f"time {values[0]} does not increase (previous {times[-1]})",
                                "sort the rows by time and drop duplicates")
        times.append(values[0])
        poses.append(m)
    if len(times) < 2:
        raise PoseFileError(p, "", f"has {len(times)} poses; a stream needs at least 2")
    return StampedPoses(np.array(times), np.array(poses))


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
    from .. import calibrate

    r, c, _ = pair_by_time(robot, camera, offset)
    if len(r) < 2 * step + 2:
        return math.inf
    idx = np.arange(0, len(r), step)
    try:
        cal = calibrate(r[idx], c[idx], setup=setup, method="daniilidis", pairs="consecutive")
    except Exception:  # noqa: BLE001 -- an offset that breaks the solve fits worst
        return math.inf
    return float(cal.residuals.rotation_deg_median)


def estimate_time_offset(robot: StampedPoses, camera: StampedPoses, *, setup: str = "eye_in_hand",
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
