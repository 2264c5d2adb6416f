"""KinHEC sequences (https://github.com/Ezharjan/kinhec, format of kinhec 1.x) as handeye inputs.

A KinHEC copy is a folder with `sequences.parquet` (one row per sequence: ground truth, factors,
file locations) and `robot/<track>-<shard>.parquet`, `camera/<track>-<shard>.parquet` (one row group
per sequence). Poses are stored as `<prefix>_px, _py, _pz` in metres and a Hamilton unit quaternion
`<prefix>_qw, _qx, _qy, _qz`, scalar first (KinHEC's schema.py and dataset card; the files carry
no unit field, the format fixes it).

What KinHEC stores, and what handeye gets (KinHEC's card, "Frames and conventions"):

| KinHEC | eye_in_hand | eye_to_hand |
|---|---|---|
| `base_ee_meas` (robot stream) | base_T_flange | base_T_flange |
| `cam_target_meas` (camera stream) | camera_T_board = camera_T_target | camera_T_marker = camera_T_target |
| index `X` | flange_T_camera = handeye's X | flange_T_marker = handeye's Y |
| index `Y` | base_T_board = handeye's Y | base_T_camera = handeye's X |

Both streams are what handeye expects as they stand; only X and Y swap for eye-to-hand.

Monocular sequences (`world_frame = "vo_origin"`): the "target" is the visual-odometry origin, and
the camera translations are `scale` times the metric ones (times a random walk when
`scale_drift_std > 0`), so `camera_poses` are not in metres (`metric` is False) unless
`rescale=True` divides them by KinHEC's ground-truth scale of each frame (an oracle).

Pairing: synchronous sequences share one clock and are paired row by row. Asynchronous ones are
paired as KinHEC's benchmark does: the measured robot stream is interpolated (slerp, linear) at
each camera time minus the clock offset (KinHEC's ground truth unless `time_offset` is given);
camera frames whose instant falls outside the robot stream are dropped. Frames without a
measurement (target not visible in `pnp` sequences) are dropped; `frames` says which remain.

pyarrow (which KinHEC itself requires) is imported only when a sequence is read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np

from ..api import SETUPS
from ..errors import InvalidInputError, PoseFileError
from .quaternions import norms, rotation_matrices
from .textfile import parse_json

POSE_FIELDS = ("px", "py", "pz", "qw", "qx", "qy", "qz")
INDEX = "sequences.parquet"
MANIFEST_KEY = b"kinhec_manifest"  # shard metadata: the index rows of the shard's sequences
QUATERNION_TOLERANCE = 1e-3  # as the project's CSV reader: |q| must be 1 within this
INDEX_COLUMNS = ("sequence_id", "track", "configuration", "sync", "world_frame", "time_offset_s", "scale",
                 "robot_file", "camera_file", "robot_row_group", "camera_row_group",
                 *(f"X_{c}" for c in POSE_FIELDS), *(f"Y_{c}" for c in POSE_FIELDS))


@dataclass
class KinhecSequence:
    """One KinHEC sequence, paired and in handeye's conventions (metres unless `metric` is False)."""

    sequence_id: str
    track: str
    level: str  #: KinHEC's factor levels, e.g. "cone=2|rot=3-8|n=20"
    setup: str  #: "eye_in_hand" or "eye_to_hand"
    robot_poses: np.ndarray  #: (N, 4, 4) base_T_flange as the robot reported it
    camera_poses: np.ndarray  #: (N, 4, 4) camera_T_target as measured
    times: np.ndarray  #: (N,) camera time stamps [s], camera clock
    frames: np.ndarray  #: (N,) camera frame index of each pair
    X: np.ndarray  #: true X: flange_T_camera (eye_in_hand) or base_T_camera (eye_to_hand)
    Y: np.ndarray  #: true target pose: base_T_target (eye_in_hand) or flange_T_target (eye_to_hand)
    robot_poses_true: np.ndarray  #: (N, 4, 4) true base_T_flange at the capture instants
    camera_poses_true: np.ndarray  #: (N, 4, 4) true camera_T_target, metric
    outlier: np.ndarray  #: (N,) KinHEC's label: the measurement was replaced by an outlier
    synchronous: bool
    time_offset: float  #: true clock offset [s]: camera stamp = true instant + offset (+ jitter)
    world_frame: str  #: "target" (board or marker) or "vo_origin" (monocular)
    scale: float  #: stored camera translation = scale x metric (1 for metric tracks)
    scale_drift_std: float
    scale_per_frame: Optional[np.ndarray]  #: (N,) KinHEC's true scale of each pair, or None
    metric: bool  #: whether camera_poses translations are in metres
    robot_times: np.ndarray  #: (M,) the whole robot stream's time stamps [s], robot clock
    robot_stream: np.ndarray  #: (M, 4, 4) the whole measured robot stream, base_T_flange
    manifest: Dict[str, Any] = field(repr=False)  #: KinHEC's index row (config_json, extra_json decoded)
    source: str = ""  #: the dataset folder


def _pyarrow():
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise InvalidInputError("reading KinHEC files needs pyarrow: pip install pyarrow (kinhec installs it)") \
            from None
    return pq


def _unit_quaternions(q: np.ndarray, path: str, where: str, prefix: str, frames: np.ndarray) -> np.ndarray:
    """Normalises (N, 4) quaternions; refuses norms off 1 by more than QUATERNION_TOLERANCE."""
    n = norms(q)
    bad = np.flatnonzero(~(np.abs(n - 1.0) <= QUATERNION_TOLERANCE))
    if len(bad):
        i = bad[0]
        raise PoseFileError(path, f"{where}, frame {int(frames[i])}",
                            f"quaternion {prefix}_q* has norm {n[i]:.6g}, not 1", "the file is corrupt")
    return q / n[:, None]


def _poses(values: np.ndarray, path: str, where: str, prefix: str, frames: np.ndarray) -> np.ndarray:
    """(N, 7) px..qz -> (N, 4, 4); rows that are all NaN (no measurement) stay NaN."""
    finite = np.isfinite(values)
    partial = np.flatnonzero(finite.any(axis=1) & ~finite.all(axis=1))
    if len(partial):
        raise PoseFileError(path, f"{where}, frame {int(frames[partial[0]])}",
                            f"pose {prefix} is partly NaN or infinite", "the file is corrupt")
    out = np.full((len(values), 4, 4), np.nan)
    ok = finite.all(axis=1)
    out[ok] = 0.0
    out[ok, 3, 3] = 1.0
    out[ok, :3, 3] = values[ok, :3]
    out[ok, :3, :3] = rotation_matrices(_unit_quaternions(values[ok, 3:], path, where, prefix, frames[ok]), "wxyz")
    return out


def _columns(table, path: str, where: str, names) -> Dict[str, np.ndarray]:
    missing = [n for n in names if n not in table.column_names]
    if missing:
        raise PoseFileError(path, where, f"lacks columns {', '.join(missing)}", "is it a KinHEC 1.x file?")
    out = {}
    for n in names:
        try:
            out[n] = np.asarray(table[n].to_numpy(zero_copy_only=False), dtype=np.float64)
        except Exception:  # noqa: BLE001 -- pyarrow's and numpy's errors for a column of another type
            raise PoseFileError(path, f"{where}, column {n}", f"holds {table[n].type}, not numbers",
                                "the file is corrupt") from None
    if "frame" in out and not np.all(np.isfinite(out["frame"]) & (out["frame"] == np.round(out["frame"]))):
        raise PoseFileError(path, f"{where}, column frame", "must hold whole numbers", "the file is corrupt")
    if "outlier" in out and not np.all(np.isin(out["outlier"], (0.0, 1.0))):
        raise PoseFileError(path, f"{where}, column outlier", "must hold booleans", "the file is corrupt")
    return out


def _stream_poses(cols: Dict[str, np.ndarray], prefix: str, path: str, where: str, frames) -> np.ndarray:
    return _poses(np.stack([cols[f"{prefix}_{c}"] for c in POSE_FIELDS], axis=1),
                  path, where, prefix, frames)


def _increasing(t: np.ndarray, path: str, where: str, what: str, strictly: bool = True) -> None:
    """Time stamps: finite, at least 2, and (`strictly`) increasing. The robot stream is interpolated,
    so its stamps must increase; the camera's are only read at their frames, and KinHEC's clock
    jitter may put a frame's stamp before the previous one's."""
    if len(t) < 2:
        raise PoseFileError(path, where, f"the {what} stream has {len(t)} samples; a sequence needs at least 2")
    if not np.all(np.isfinite(t)):
        raise PoseFileError(path, where, f"{what} time stamps are not finite")
    if strictly and np.any(np.diff(t) <= 0):
        raise PoseFileError(path, where, f"{what} time stamps are not strictly increasing")


def _interpolate(times: np.ndarray, q: np.ndarray, t: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Poses at query times inside [times[0], times[-1]] from unit quaternions q (slerp) and
    translations t (linear) of a stream, as KinHEC's own pairing does."""
    i = np.clip(np.searchsorted(times, query, side="right") - 1, 0, len(times) - 2)
    s = ((query - times[i]) / (times[i + 1] - times[i]))[:, None]
    q0, q1 = q[i], q[i + 1]
    q1 = np.where((np.sum(q0 * q1, axis=1) < 0)[:, None], -q1, q1)  # the shorter arc
    angle = np.arccos(np.clip(np.sum(q0 * q1, axis=1), -1.0, 1.0))[:, None]
    sin = np.sin(angle)
    tiny = sin < 1e-12  # (nearly) equal rotations: linear blend, renormalised below
    a = np.where(tiny, 1 - s, np.sin((1 - s) * angle) / np.where(tiny, 1.0, sin))
    b = np.where(tiny, s, np.sin(s * angle) / np.where(tiny, 1.0, sin))
    qi = a * q0 + b * q1
    out = np.zeros((len(query), 4, 4))
    out[:, 3, 3] = 1.0
    out[:, :3, :3] = rotation_matrices(qi, "wxyz")
    out[:, :3, 3] = (1 - s) * t[i] + s * t[i + 1]
    return out


#: The index columns read, by the type of value each must hold (optional ones may be null).
TEXT_COLUMNS = ("sequence_id", "track", "configuration", "sync", "world_frame", "robot_file", "camera_file")
NUMBER_COLUMNS = ("time_offset_s", "scale", *(f"{p}_{c}" for p in "XY" for c in POSE_FIELDS))
INTEGER_COLUMNS = ("robot_row_group", "camera_row_group")
OPTIONAL_TEXT = ("level", "generator_version", "config_json", "extra_json")
OPTIONAL_NUMBER = ("scale_drift_std",)


def _check_row(row: Any, path: str) -> Dict[str, Any]:
    """The index row, its values of the types the reader needs (KinHEC's schema), else a
    PoseFileError naming the column."""
    if not isinstance(row, dict):
        raise PoseFileError(path, "", "lists a sequence that is not a record", "the file is corrupt")
    sid = row.get("sequence_id")
    where = f"sequence {sid!r}" if isinstance(sid, str) else "a sequence"

    def fail(column: str, kind: str) -> PoseFileError:
        return PoseFileError(path, f"{where}, column {column}", f"is {str(row.get(column))[:40]!r}, not {kind}",
                             "the index is corrupt; rebuild it with `kinhec index`")

    for c in TEXT_COLUMNS + OPTIONAL_TEXT:
        if not isinstance(row.get(c), str) and not (c in OPTIONAL_TEXT and row.get(c) is None):
            raise fail(c, "text")
    for c in NUMBER_COLUMNS + OPTIONAL_NUMBER:
        v = row.get(c)
        if v is None and c in OPTIONAL_NUMBER:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise fail(c, "a finite number")
    for c in INTEGER_COLUMNS:
        if isinstance(row.get(c), bool) or not isinstance(row.get(c), int) or row[c] < 0:
            raise fail(c, "a row-group number")
    return row


def _json_column(row: Dict[str, Any], column: str, path: str, sid: str) -> Any:
    """The decoded JSON of an optional text column, or None (through io.textfile's nesting limit)."""
    text = row.get(column)
    return parse_json(text, path, where=f"sequence {sid!r}, column {column}") if text else None


def _pose7(row: Dict[str, Any], name: str, path: str, sid: str) -> np.ndarray:
    values = np.array([[float(row[f"{name}_{c}"]) for c in POSE_FIELDS]])
    pose = _poses(values, path, f"sequence {sid!r}", name, np.zeros(1, dtype=int))[0]
    if not np.all(np.isfinite(pose)):
        raise PoseFileError(path, f"sequence {sid!r}", f"ground truth {name} is missing or not finite")
    return pose


def _locate(path: Union[str, Path], sequence_id: Optional[str]):
    """(dataset folder, index file or shard named, index row)."""
    p = Path(path)
    pq = _pyarrow()
    if p.is_dir():
        root, index = p, p / INDEX
    elif p.name == INDEX:
        root, index = p.parent, p
    elif p.suffix == ".parquet" and p.parent.name in ("robot", "camera"):
        root, index = p.parent.parent, p  # a shard: its own metadata lists its sequences
    else:
        raise PoseFileError(str(p), "", "is not a KinHEC dataset folder, sequences.parquet or shard file",
                            "pass the folder that holds sequences.parquet")
    if not index.exists():
        raise PoseFileError(str(index), "", "does not exist",
                            "pass a KinHEC dataset folder (it holds sequences.parquet)")
    try:
        if index.name == INDEX:
            names = set(pq.read_schema(index).names)
            missing = [c for c in INDEX_COLUMNS if c not in names]
            if missing:
                raise PoseFileError(str(index), "", f"lacks columns {', '.join(missing)}", "is it a KinHEC 1.x index?")
            filters = [("sequence_id", "==", sequence_id)] if sequence_id is not None else None
            rows = pq.read_table(index, filters=filters).to_pylist()
        else:
            meta = pq.read_schema(index).metadata or {}
            if MANIFEST_KEY not in meta:
                raise PoseFileError(str(index), "", "carries no KinHEC manifest metadata")
            manifest = meta[MANIFEST_KEY]
    except PoseFileError:
        raise
    except Exception as exc:  # pyarrow's own errors for a file that is not Parquet
        raise PoseFileError(str(index), "", f"cannot be read as Parquet ({type(exc).__name__}: {exc})") from None
    if index.name != INDEX:
        try:
            text = manifest.decode("utf-8")
        except UnicodeDecodeError:
            raise PoseFileError(str(index), "metadata kinhec_manifest", "is not UTF-8 text") from None
        rows = parse_json(text, str(index), where="metadata kinhec_manifest")
        if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
            raise PoseFileError(str(index), "metadata kinhec_manifest", "is not a list of sequence records")
        rows = [r for r in rows if sequence_id is None or r.get("sequence_id") == sequence_id]
    if not rows:
        what = f"has no sequence {sequence_id!r}" if sequence_id is not None else "lists no sequences"
        raise PoseFileError(str(index), "", what, "see kinhec_sequence_ids() for the ids it holds")
    if len(rows) > 1:
        raise PoseFileError(str(index), "", f"holds {len(rows)} sequences and no sequence_id was given",
                            "pass sequence_id= (see kinhec_sequence_ids())")
    return root, index, rows[0]


def kinhec_sequence_ids(path: Union[str, Path], track: Optional[str] = None) -> List[str]:
    """The sequence ids a KinHEC folder (or its sequences.parquet) holds, optionally of one track."""
    p = Path(path)
    index = p / INDEX if p.is_dir() else p
    pq = _pyarrow()
    try:
        table = pq.read_table(index, columns=["sequence_id", "track"])
    except Exception as exc:
        raise PoseFileError(str(index), "", f"cannot be read as a KinHEC index ({type(exc).__name__}: {exc})") from None
    return [s for s, t in zip(table["sequence_id"].to_pylist(), table["track"].to_pylist()) if track in (None, t)]


def _read_row_group(root: Path, row: Dict[str, Any], stream: str, sid: str):
    path = str(root / str(row[f"{stream}_file"]))
    group = int(row[f"{stream}_row_group"])
    where = f"row group {group} (sequence {sid!r})"
    try:
        f = _pyarrow().ParquetFile(path)
        if not 0 <= group < f.num_row_groups:
            raise PoseFileError(path, "", f"has {f.num_row_groups} row groups, the index points to {group}",
                                "rebuild the index with `kinhec index`")
        table = f.read_row_group(group)
    except PoseFileError:
        raise
    except Exception as exc:
        raise PoseFileError(path, where, f"cannot be read ({type(exc).__name__}: {exc})") from None
    ids = set(table["sequence_id"].to_pylist()) if "sequence_id" in table.column_names else set()
    if ids != {sid}:
        raise PoseFileError(path, where, f"holds sequence(s) {sorted(ids)[:3]}, not {sid!r}",
                            "the index and the shard disagree; rebuild the index with `kinhec index`")
    return path, where, table


def read_kinhec_sequence(path_or_dir: Union[str, Path], sequence_id: Optional[str] = None, *,
                         time_offset: Optional[float] = None, rescale: bool = False) -> KinhecSequence:
    """Reads one KinHEC sequence as paired base_T_flange / camera_T_target arrays (see the module docs).

    path_or_dir: the dataset folder, its sequences.parquet, or one robot/camera shard file.
    sequence_id: e.g. "motion-000012"; may be omitted if the path holds one sequence only.
    time_offset: clock offset [s] used to pair asynchronous streams; default KinHEC's true offset.
    rescale: divide monocular camera translations by KinHEC's true per-frame scale (an oracle).
    """
    if time_offset is not None and not (isinstance(time_offset, (int, float)) and math.isfinite(time_offset)):
        raise InvalidInputError(f"read_kinhec_sequence: time_offset must be a finite number of seconds, got "
                                f"{time_offset!r}")
    root, index, row = _locate(path_or_dir, sequence_id)
    ipath = str(index)
    row = _check_row(row, ipath)
    sid = row["sequence_id"]
    version = str(row.get("generator_version") or "1")
    if not version.startswith("1."):
        raise PoseFileError(ipath, f"sequence {sid!r}", f"was written by KinHEC {version}; this reader knows 1.x",
                            "check KinHEC's changelog for changed conventions")
    setup = row["configuration"]
    if setup not in SETUPS:
        raise PoseFileError(ipath, f"sequence {sid!r}", f"configuration {setup!r} is not known",
                            'expected "eye_in_hand" or "eye_to_hand"')
    truth_x, truth_y = _pose7(row, "X", ipath, sid), _pose7(row, "Y", ipath, sid)
    # KinHEC's X is what sits on the flange (camera or marker); Y what is fixed in the base.
    X, Y = (truth_x, truth_y) if setup == "eye_in_hand" else (truth_y, truth_x)

    rpath, rwhere, rtable = _read_row_group(root, row, "robot", sid)
    cpath, cwhere, ctable = _read_row_group(root, row, "camera", sid)
    rc = _columns(rtable, rpath, rwhere, ["frame", "t", *(f"base_ee_meas_{c}" for c in POSE_FIELDS)])
    cc = _columns(ctable, cpath, cwhere, ["frame", "t", "outlier", *(
        f"{p}_{c}" for p in ("base_ee_gt", "cam_target_gt", "cam_target_meas") for c in POSE_FIELDS)])
    robot_times, camera_times = rc["t"], cc["t"]
    _increasing(robot_times, rpath, rwhere, "robot")
    _increasing(camera_times, cpath, cwhere, "camera", strictly=False)
    robot_stream = _stream_poses(rc, "base_ee_meas", rpath, rwhere, rc["frame"])
    if not np.all(np.isfinite(robot_stream)):
        bad = int(rc["frame"][np.flatnonzero(~np.isfinite(robot_stream).all(axis=(1, 2)))[0]])
        raise PoseFileError(rpath, f"{rwhere}, frame {bad}", "robot pose base_ee_meas is NaN")
    measured = _stream_poses(cc, "cam_target_meas", cpath, cwhere, cc["frame"])
    camera_true = _stream_poses(cc, "cam_target_gt", cpath, cwhere, cc["frame"])
    robot_true = _stream_poses(cc, "base_ee_gt", cpath, cwhere, cc["frame"])

    synchronous = row["sync"] == "synchronous"
    offset_true = float(row["time_offset_s"])
    keep = np.isfinite(measured).all(axis=(1, 2))
    if synchronous and time_offset is None:
        if len(robot_times) != len(camera_times) or np.any(robot_times != camera_times):
            raise PoseFileError(cpath, cwhere,
                                "is marked synchronous but its time stamps differ from the robot stream's")
        robot = robot_stream
    else:  # interpolate the robot stream at the camera instants on the robot clock
        instants = camera_times - (offset_true if time_offset is None else float(time_offset))
        keep &= (instants >= robot_times[0]) & (instants <= robot_times[-1])
        robot = np.full_like(measured, np.nan)
        if keep.any():
            q = _unit_quaternions(np.stack([rc[f"base_ee_meas_{c}"] for c in ("qw", "qx", "qy", "qz")], axis=1),
                                  rpath, rwhere, "base_ee_meas", rc["frame"])
            robot[keep] = _interpolate(robot_times, q, robot_stream[:, :3, 3], instants[keep])

    scale, drift = float(row["scale"]), float(row.get("scale_drift_std") or 0.0)
    if not (scale > 0 and drift >= 0):
        raise PoseFileError(ipath, f"sequence {sid!r}", f"scale {scale} and scale_drift_std {drift} must be positive "
                            "and non-negative", "the index is corrupt")
    extra = _json_column(row, "extra_json", ipath, sid) or {}
    if not isinstance(extra, dict):
        raise PoseFileError(ipath, f"sequence {sid!r}, column extra_json", "is not a JSON object")
    per_frame = None
    if "scale_per_frame" in extra:  # KinHEC lists it for the frames that carry a measurement
        try:
            s = np.asarray(extra["scale_per_frame"], dtype=float)
        except (TypeError, ValueError, OverflowError):
            s = np.array([np.nan])
        if s.ndim != 1 or not np.all(np.isfinite(s) & (s > 0)):
            raise PoseFileError(ipath, f"sequence {sid!r}, extra_json", "scale_per_frame is not a list of positive "
                                "numbers")
        has = np.isfinite(measured).all(axis=(1, 2))
        if len(s) != has.sum():
            raise PoseFileError(ipath, f"sequence {sid!r}",
                                f"scale_per_frame has {len(s)} values for {has.sum()} measured frames")
        per_frame = np.full(len(measured), np.nan)
        per_frame[has] = s
    metric = scale == 1.0 and drift == 0.0
    camera = measured.copy()
    if rescale and not metric:
        camera[:, :3, 3] /= (per_frame if per_frame is not None else np.full(len(camera), scale))[:, None]
        metric = True

    manifest = dict(row)
    manifest["config_json"] = _json_column(row, "config_json", ipath, sid)
    manifest["extra_json"] = extra
    return KinhecSequence(
        sequence_id=sid, track=str(row["track"]), level=str(row.get("level", "")), setup=setup,
        robot_poses=robot[keep], camera_poses=camera[keep], times=camera_times[keep],
        frames=cc["frame"][keep].astype(np.int64), X=X, Y=Y,
        robot_poses_true=robot_true[keep], camera_poses_true=camera_true[keep],
        outlier=cc["outlier"][keep].astype(bool), synchronous=synchronous, time_offset=offset_true,
        world_frame=str(row["world_frame"]), scale=scale, scale_drift_std=drift,
        scale_per_frame=None if per_frame is None else per_frame[keep], metric=metric,
        robot_times=robot_times, robot_stream=robot_stream, manifest=manifest, source=str(root),
    )


__all__ = ["KinhecSequence", "read_kinhec_sequence", "kinhec_sequence_ids"]
