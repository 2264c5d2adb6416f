"""KinHEC's benchmark protocol on every track: handeye's methods, OpenCV and KinHEC's own baselines.

KinHEC (pip install kinhec) generates a tier locally (default `smoke`: 46 sequences over its eight
tracks noise, motion, temporal, outliers, monocular, robot_error, pnp, mixed, generated in under a
minute; `--tier small|medium|full|tier.yaml` for bigger ones) into --data (default
~/.cache/handeye/kinhec/<tier>; a re-run reuses it). Every sequence is read with
handeye.io.read_kinhec_sequence and evaluated under KinHEC's benchmark protocol
(kinhec/benchmark.py), step by step:

1. Pairing: synchronous sequences row by row. Asynchronous ones (the temporal track, some mixed
   sequences) by interpolating the measured robot stream at camera time minus the clock offset,
   evaluated twice as KinHEC's benchmark does: with the true offset ("oracle") and with the offset
   KinHEC's benchmark estimates from the streams (angular-speed cross-correlation,
   kinhec.solvers.estimate_time_offset; the value is taken from KinHEC's own evaluate_sequence).
   One difference: the reader drops the few camera frames whose instant falls outside the robot
   stream, where KinHEC clamps them to the first or last robot pose.
2. Frames without a measurement are dropped; with fewer than 3 pairs every method fails.
3. Keyframes: a frame at least 5 deg or 2 cm from the previous keyframe, at most 200 (evenly
   thinned); all frames if fewer than 3 survive.
4. Every method gets the same keyframe poses and forms its motions as it does by design:
   * handeye: `handeye.calibrate(robot, camera, setup=..., method=m)` for every m in
     handeye.METHODS (the default "robust", the AX = XB solvers, andreff_scale, and the
     robot-world solvers shah and li), each with its defaults (all pairs i < j, the refinement
     where it applies); WeakDataWarning is silenced and counted. The calls run as one
     `handeye.calibrate_many` per method and setup over every sequence, on every core (each
     answer, error and warning is the one calibrate gives);
   * OpenCV: cv2.calibrateHandEye, all five methods (OpenCV forms all pairs itself), with
     gripper2base = base_T_flange (eye_in_hand) or its inverse (eye_to_hand), target2cam =
     camera_T_target;
   * KinHEC: the eleven solver wrappers of kinhec.benchmark.SOLVERS, called as its benchmark calls
     them: AX = XB solvers on consecutive keyframe motions, AX = YB solvers (shah, li_kronecker,
     shah+lm) on the absolute keyframe poses, ransac_park_martin with the generator seed KinHEC's
     benchmark gives the sequence (its index in the run).
   Every method estimates handeye's X: flange_T_camera (eye_in_hand) or base_T_camera
   (eye_to_hand). KinHEC's own X is the marker (flange_T_marker) for eye_to_hand, so its solvers get
   the poses written in handeye's convention (A_i = flange[i], B_i = inv(camera_T_target[i]) with
   flange = base_T_flange or its inverse); for eye_in_hand this is exactly KinHEC's own input.
5. Error of X: geodesic rotation angle (deg) and translation distance (mm) to the ground truth;
   medians over the sequences a method answered (KinHEC's leaderboard rule). Failures: any
   exception (by type; handeye's DegenerateMotionError refusals apart from other errors), a
   non-finite or non-rigid X, too few frames.

KinHEC's benchmark also runs verbatim (kinhec.benchmark.evaluate_sequence on KinHEC's own Sequence):
its leaderboard numbers, errors of KinHEC's X, are reported beside. The report also compares the
reader's pose pairs with KinHEC's own pairing (Sequence.axyb_poses), and, on eye-in-hand sequences
(where the input is the same), the KinHEC rows computed here with the verbatim ones.

Before measuring, every method must recover X (and Y, where it returns one) on noise-free KinHEC
sequences of both setups, and andreff_scale X and the scale on a noise-free monocular one; else
the script aborts. This settles KinHEC's X/Y naming per setup (handeye/io/kinhec.py).

    python benchmarks/kinhec_eval.py [--tier smoke|small|medium|full|tier.yaml] [--tracks T ...]
                                     [--data DIR] [--workers N] [--write-docs]
"""

from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time
import warnings
from collections import Counter
from pathlib import Path

import cv2
import handeye
import handeye.io
import kinhec
import numpy as np
from handeye.progress import progress
from kinhec import benchmark as kb
from kinhec import se3
from kinhec.config import SequenceConfig, default_camera_noise, default_robot_noise, default_sampling, default_scale
from kinhec.io import load_manifest, load_sequence
from kinhec.motions import motion_pairs
from kinhec.plans import TRACKS, load_tier, plan_outliers

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section  # noqa: E402
from _kinhec import KEYFRAME_DEG, KEYFRAME_M, MAX_KEYFRAMES, as_pose, generate, keyframes, split  # noqa: E402
from covariance_validation import errors_of  # noqa: E402  (X's error as the covariance reads it)

ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- kinhec_eval:start -->", "<!-- kinhec_eval:end -->"
HEADING = "KinHEC benchmark: every track, every method"
EXACT_DEG, EXACT_MM = 1e-6, 1e-6  # noise-free recovery; a wrong frame mapping is off by degrees and centimetres
EXACT_SCALE = 1e-9
AGREE_DEG, AGREE_MM = 1e-6, 1e-6  # KinHEC verbatim vs KinHEC here on eye-in-hand sequences
AGREE_REL = 1e-4  # ... or this share of the error
DEFAULT_LABEL = f"handeye {handeye.DEFAULT_METHOD} (default)"
HANDEYE = {(DEFAULT_LABEL if m == handeye.DEFAULT_METHOD else f"handeye {m}"): m for m in handeye.METHODS}
# The default with the camera's scale as one more unknown (issue 16 item 2), on every sequence.
SCALED_LABEL = f"handeye {handeye.DEFAULT_METHOD}, scale=estimate"
HANDEYE_KWARGS = {label: {"method": m} for label, m in HANDEYE.items()}
HANDEYE_KWARGS[SCALED_LABEL] = {"method": handeye.DEFAULT_METHOD, "scale": "estimate"}
HANDEYE = {**HANDEYE, SCALED_LABEL: handeye.DEFAULT_METHOD}
OPENCV = {"OpenCV TSAI": cv2.CALIB_HAND_EYE_TSAI, "OpenCV PARK": cv2.CALIB_HAND_EYE_PARK,
          "OpenCV HORAUD": cv2.CALIB_HAND_EYE_HORAUD, "OpenCV ANDREFF": cv2.CALIB_HAND_EYE_ANDREFF,
          "OpenCV DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS}
KINHEC = {f"KinHEC {name}": name for name in kb.SOLVERS}
LABELS = (*HANDEYE, *OPENCV, *KINHEC)
REFUSED = "DegenerateMotionError"
TOO_FEW = "too few frames"
SCALE_METHODS = {"handeye andreff_scale", "KinHEC andreff_scale", SCALED_LABEL}
PEERS = (*OPENCV, *KINHEC)
SOLVED_DEG, SOLVED_MM = 1.0, 10.0  # a peer "solves" a sequence when its X is this close to the truth
OUTLIER_RATIO = 1.5  # target: the default's median at 50% bad poses over its median without bad poses


def log(*parts) -> None:
    print(*parts, file=sys.stderr, flush=True)


# ---------------------------------------------------------------- data

# ---------------------------------------------------------------- methods

def rigid(X) -> bool:
    X = np.asarray(X, dtype=float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        return False
    R = X[:3, :3]
    return bool(np.linalg.det(R) > 0 and np.allclose(R.T @ R, np.eye(3), atol=1e-6))


def outcome(call) -> dict:
    """{"X", "Y", "scale", "weak"} of a successful call, or {"fail": type name, "message"}."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = call()
        except Exception as exc:  # a method failing is a result, not a crash
            out = {"fail": type(exc).__name__, "message": str(exc)}
    weak = sum(issubclass(w.category, handeye.WeakDataWarning) for w in caught)
    out["weak"] = weak
    if "fail" not in out and not rigid(out["X"]):
        out = {"fail": "non-rigid X", "message": "non-finite X or not a rotation", "weak": weak}
    return out


def handeye_outcomes(inputs, labels=tuple(HANDEYE_KWARGS)) -> list:
    """[{label: outcome}] of the handeye methods `labels` (every one by default) on each (robot, camera,
    setup) of inputs: one handeye.calibrate_many call per method and setup, on every core; each answer is
    what calibrate gives."""
    out = [{} for _ in inputs]
    for setup in handeye.SETUPS:
        group = [k for k, (_, _, s) in enumerate(inputs) if s == setup]
        if not group:
            continue
        pairs = [inputs[k][:2] for k in group]
        for label in labels:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                results = handeye.calibrate_many(pairs, setup=setup, **HANDEYE_KWARGS[label])
            # Each warning names its input ("calibrate_many input B: ..."), as calibrate would have warned it.
            weak = Counter(int(str(w.message).split(":", 1)[0].rsplit(" ", 1)[1]) for w in caught
                           if issubclass(w.category, handeye.WeakDataWarning))
            for b, (k, r) in enumerate(zip(group, results)):
                if isinstance(r, Exception):
                    result = {"fail": type(r).__name__, "message": str(r), "weak": weak[b]}
                else:
                    result = {"X": r.X, "Y": r.Y, "scale": r.scale, "weak": weak[b], "covariance": r.covariance,
                              "camera_errors": (r.refinement or {}).get("camera_errors")}
                    if not rigid(result["X"]):
                        result = {"fail": "non-rigid X", "message": "non-finite X or not a rotation", "weak": weak[b]}
                out[k][label] = result
    return out


def peer_outcomes(robot: np.ndarray, camera: np.ndarray, setup: str, rng_seed: int) -> dict:
    """{label: outcome} for OpenCV's and KinHEC's methods on the keyframe poses; every X is handeye's X."""
    flange = robot if setup == "eye_in_hand" else np.linalg.inv(robot)
    results = {}
    for label, flag in OPENCV.items():
        results[label] = outcome(lambda flag=flag: {
            "X": as_pose(*cv2.calibrateHandEye(*split(flange), *split(camera), method=flag))})
    # KinHEC's benchmark input (its _keyframe_data) in handeye's convention: A_i X = Y B_i
    A_abs, B_abs = flange, se3.inverse(camera)
    pairs = motion_pairs(len(A_abs), "consecutive")
    data = (A_abs, B_abs, se3.relative_motions(A_abs, pairs), se3.relative_motions(B_abs, pairs))
    for label, name in KINHEC.items():
        rng = np.random.default_rng(rng_seed)  # KinHEC's benchmark: one generator per sequence and mode

        def call(name=name, rng=rng):
            out = kb.SOLVERS[name](data, rng)
            lam = out.get("scale_est")  # KinHEC's scale: t_measured = scale t_metric
            return {"X": out["X"], "Y": out.get("Y"), "scale": None if lam is None else 1.0 / lam}
        results[label] = outcome(call)
    return results


def run_methods(robot: np.ndarray, camera: np.ndarray, setup: str, rng_seed: int) -> dict:
    """{label: outcome} for every method on the same keyframe poses."""
    return {**handeye_outcomes([(robot, camera, setup)])[0], **peer_outcomes(robot, camera, setup, rng_seed)}


def check_sequence(cfg: SequenceConfig):
    with tempfile.TemporaryDirectory() as tmp:
        writer = kinhec.DatasetWriter(Path(tmp))
        writer.add(kinhec.generate_sequence(cfg))
        writer.close()
        return handeye.io.read_kinhec_sequence(tmp), load_sequence(Path(tmp), cfg.sequence_id,
                                                                   load_manifest(Path(tmp)))


def check_exact() -> list:
    """Every method recovers X (and Y) noise-free in both setups, andreff_scale also the scale of a
    monocular sequence; KinHEC's verbatim benchmark its own X. Aborts otherwise; returns notes."""
    base = dict(robot="ur5e", family="joint_waypoints", family_params={"n_waypoints": 12},
                sampling={**default_sampling(), "mode": "stations", "n_stations": 12},
                robot_noise={**default_robot_noise(), "models": ["none"]},
                camera_noise={**default_camera_noise(), "model": "none"})
    cases = [(setup, SequenceConfig(f"check-{k:06d}", "check", "exact", seed=100 + k, configuration=setup,
                                    target="checker_9x6_25mm" if setup == "eye_in_hand" else "marker_3x3_30mm",
                                    **base))
             for k, setup in enumerate(handeye.SETUPS)]
    cases.append(("monocular", SequenceConfig(
        "check-000002", "check", "exact", seed=102, configuration="eye_in_hand", world_frame="vo_origin",
        scale={**default_scale(), "enabled": True, "value": 2.0}, target="checker_9x6_25mm", **base)))
    worst = {}
    for case, cfg in cases:
        seq, kseq = check_sequence(cfg)
        labels = LABELS if case != "monocular" else sorted(SCALE_METHODS)
        results = run_methods(seq.robot_poses, seq.camera_poses, seq.setup, 0)
        for label in labels:
            r = results[label]
            if "fail" in r:
                raise SystemExit(f"{label} failed on a noise-free {case} sequence: {r['fail']}: {r['message']}")
            errs = [handeye.transform_difference(r["X"], seq.X)]
            if r.get("Y") is not None:
                errs.append(handeye.transform_difference(r["Y"], seq.Y))
            for what, (rot, trans) in zip("XY", errs):
                if rot > EXACT_DEG or trans > EXACT_MM:
                    raise SystemExit(f"{label} misses {what} on a noise-free {case} sequence: {rot:.3g} deg, "
                                     f"{trans:.3g} mm (wrong frame mapping?)")
                worst[what] = max(worst.get(what, (0, 0)), (rot, trans))
            if label in SCALE_METHODS and abs(1.0 / r["scale"] - seq.scale) > EXACT_SCALE * seq.scale:
                raise SystemExit(f"{label} misses the camera scale on a noise-free {case} sequence: "
                                 f"{1.0 / r['scale']:.9g} instead of {seq.scale:g}")
        verbatim = kb.evaluate_sequence(kseq, ["andreff_scale"] if case == "monocular" else list(kb.SOLVERS))
        for row in verbatim:
            if not row["ok"] or row["X_rot_err_deg"] > EXACT_DEG or row["X_trans_err_mm"] > EXACT_MM:
                raise SystemExit(f"KinHEC's benchmark verbatim, {row['solver']}, misses its own X on a noise-free "
                                 f"{case} sequence: {row['error'] or (row['X_rot_err_deg'], row['X_trans_err_mm'])}")
    return [f"X within {worst['X'][0]:.1e} deg / {worst['X'][1]:.1e} mm and Y within {worst['Y'][0]:.1e} deg / "
            f"{worst['Y'][1]:.1e} mm at worst"]


# ---------------------------------------------------------------- evaluation

def pairing_difference(seq, kseq, offset):
    """(reader's pairs, KinHEC's pairs, largest entry difference or None) against KinHEC's own pairing."""
    A_abs, B_abs = kseq.axyb_poses(time_offset=offset if not kseq.synchronous else None)
    camera = se3.inverse(B_abs) if kseq.eye_in_hand else B_abs
    if len(A_abs) != len(seq.robot_poses):
        return len(seq.robot_poses), len(A_abs), None
    diff = max(float(np.max(np.abs(A_abs - seq.robot_poses), initial=0.0)),
               float(np.max(np.abs(camera - seq.camera_poses), initial=0.0)))
    return len(seq.robot_poses), len(A_abs), diff


def undone_outliers(configs: dict, seq):
    """The camera poses of an outlier-track sequence as KinHEC measured them before it replaced some by
    outliers: the sequence generated again from its own configuration (same seed) with an outlier
    fraction of 0. KinHEC replaces the outliers last, after every other draw, so the robot poses and the
    camera poses it kept are the same to the bit (checked; None if not, or if the configuration is not
    in the tier's plan)."""
    cfg = configs.get(seq.sequence_id)
    if cfg is None:
        return None
    cfg = copy.deepcopy(cfg)
    cfg.outliers = dict(cfg.outliers, fraction=0.0)
    with tempfile.TemporaryDirectory() as tmp:
        writer = kinhec.DatasetWriter(Path(tmp))
        writer.add(kinhec.generate_sequence(cfg))
        writer.close()
        clean = handeye.io.read_kinhec_sequence(tmp, seq.sequence_id)
    kept = ~np.asarray(seq.outlier, bool)
    same = (clean.robot_poses.shape == seq.robot_poses.shape
            and np.array_equal(clean.robot_poses, seq.robot_poses)
            and np.array_equal(clean.camera_poses[kept], seq.camera_poses[kept]))
    return clean.camera_poses if same else None


def evaluate(data: Path, tracks, unscaled_only: bool = False, tier: str = "smoke") -> list:
    """One row per (sequence, synchronisation mode): every method's error of X or its failure (with
    `unscaled_only`, of the sequences whose camera translations are not metric)."""
    manifest = load_manifest(data, tracks).sort_values("sequence_id").reset_index(drop=True)
    # The outlier track's configurations, to undo its outliers (the paired clean reading of issue 16).
    configs = {c.sequence_id: c for c in plan_outliers(load_tier(tier))} if "outliers" in tracks else {}
    if unscaled_only:
        manifest = manifest[(manifest["scale"] != 1.0) | (manifest["scale_drift_std"] != 0.0)].reset_index(drop=True)
    ids = list(manifest["sequence_id"])
    rows = []
    for k, sid in enumerate(progress(ids, label="kinhec_eval: sequences")):
        kseq = load_sequence(data, sid, manifest)
        modes = ["oracle"] if kseq.synchronous else ["oracle", "estimated"]
        for mode in modes:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # KinHEC's solvers on degenerate data (RuntimeWarning)
                verbatim = kb.evaluate_sequence(kseq, list(kb.SOLVERS), sync=mode, rng=np.random.default_rng(k))
            offset = verbatim[0].get("time_offset_est_s") if mode == "estimated" else None
            seq = handeye.io.read_kinhec_sequence(data, sid, time_offset=offset)
            row = {"seq": seq, "track": seq.track, "mode": mode, "offset": offset,
                   "verbatim": {f"KinHEC {v['solver']}": v for v in verbatim},
                   "pairing": pairing_difference(seq, kseq, offset if mode == "estimated" else None)}
            if len(seq.robot_poses) < 3:
                row["n_keyframes"] = len(seq.robot_poses)
                row["results"] = {label: {"fail": TOO_FEW, "message": TOO_FEW, "weak": 0} for label in LABELS}
            else:
                idx = keyframes(seq.robot_poses)
                row["n_keyframes"] = len(idx)
                row["inputs"] = (seq.robot_poses[idx], seq.camera_poses[idx], seq.setup)
                if seq.track == "outliers":
                    # The oracle: the same default on the keyframes KinHEC did not replace by an outlier.
                    good = np.asarray(idx)[~np.asarray(seq.outlier, bool)[idx]]
                    row["oracle_inputs"] = (seq.robot_poses[good], seq.camera_poses[good], seq.setup)
                    clean = undone_outliers(configs, seq) if np.any(seq.outlier) else None
                    if clean is not None:
                        row["clean_inputs"] = (seq.robot_poses[idx], clean[idx], seq.setup)
                    elif np.any(seq.outlier):
                        row["not_undone"] = True  # named under the table, not left out silently
                row["results"] = peer_outcomes(*row["inputs"], k)
            rows.append(row)
    # The handeye methods on every sequence at once (calibrate_many), first in each row as before.
    solved = [r for r in rows if "inputs" in r]
    for row, ours in zip(solved, handeye_outcomes([r.pop("inputs") for r in solved])):
        row["results"] = {**ours, **row["results"]}
    for key in ("oracle", "clean"):
        known = [r for r in rows if f"{key}_inputs" in r]
        answers = handeye_outcomes([r.pop(f"{key}_inputs") for r in known], labels=[DEFAULT_LABEL])
        for row, ours in zip(known, (o[DEFAULT_LABEL] for o in answers)):
            row[key] = ours
            if "X" in ours:
                ours["err"] = handeye.transform_difference(ours["X"], row["seq"].X)
    for row in rows:
        for label, r in row["results"].items():
            if "X" in r:
                try:
                    r["err"] = handeye.transform_difference(r["X"], row["seq"].X)
                except handeye.InvalidInputError as exc:  # an X no pose could have (a translation of 1e14 m)
                    row["results"][label] = {"fail": "absurd X", "message": str(exc), "weak": r.get("weak", 0)}
                    continue
                if r.get("covariance") is not None:
                    r["z2"] = mahalanobis(r["X"], row["seq"].X, r["covariance"])
    return rows


#: chi-square (6 dof) at the probability of a Gaussian 3 sigma: the 3-sigma region of X.
CHI2_6_3SIGMA = 20.06


def mahalanobis(x: np.ndarray, truth: np.ndarray, covariance: np.ndarray) -> float:
    """e^T C^-1 e of X's true error e (rotation log(R_true^T R_est), then t_est - t_true, as the
    covariance) against the covariance handeye reported."""
    e = errors_of(x, truth)
    try:
        return float(e @ np.linalg.solve(covariance, e))
    except np.linalg.LinAlgError:
        return float("inf")


# ---------------------------------------------------------------- report

def fmt(v) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.3g}"


def columns(rows) -> list:
    """(title, rows) per track in KinHEC's order; asynchronous sequences also with the estimated offset."""
    out = []
    for track in TRACKS:
        sub = [r for r in rows if r["track"] == track and r["mode"] == "oracle"]
        if sub:
            out.append((track, sub))
        est = [r for r in rows if r["track"] == track and r["mode"] == "estimated"]
        if est:
            out.append((f"{track}, est. offset", est))
    return out


def median_cell(sub, label) -> str:
    errs = [r["results"][label]["err"] for r in sub if "err" in r["results"][label]]
    if not errs:
        return "-"
    rot, trans = np.median(np.array(errs), axis=0)
    return f"{fmt(rot)} / {fmt(trans)}"


def failure_cell(sub, label) -> str:
    fails = Counter(r["results"][label].get("fail") for r in sub)
    fails.pop(None, None)
    refused = fails.pop(REFUSED, 0)
    other = sum(fails.values())
    if not refused and not other:
        return "."
    return (f"{refused} R" if refused else "") + (" + " if refused and other else "") + (f"{other}" if other else "")


def verbatim_cell(sub, label) -> str:
    ok = [r["verbatim"][label] for r in sub if r["verbatim"][label]["ok"]]
    fails = len(sub) - len(ok)
    if not ok:
        return f"- ({fails} failed)"
    rot = np.median([v["X_rot_err_deg"] for v in ok])
    trans = np.median([v["X_trans_err_mm"] for v in ok])
    return f"{fmt(rot)} / {fmt(trans)}" + (f" ({fails} failed)" if fails else "")


def matrix(cols, labels, cell) -> list:
    lines = ["| method | " + " | ".join(title for title, _ in cols) + " |", "|---|" + "---:|" * len(cols),
             "| sequences | " + " | ".join(str(len(sub)) for _, sub in cols) + " |"]
    for label in labels:
        lines.append(f"| {label} | " + " | ".join(cell(sub, label) for _, sub in cols) + " |")
    return lines


def failure_types(rows) -> list:
    """Every failure that is not a DegenerateMotionError refusal, by method, track and type."""
    lines = []
    for label in LABELS:
        found = Counter()
        example = {}
        for r in rows:
            res = r["results"][label]
            if res.get("fail") and res["fail"] != REFUSED:
                key = (r["track"] + (", est. offset" if r["mode"] == "estimated" else ""), res["fail"])
                found[key] += 1
                first = res["message"].splitlines()[0] if res["message"] else ""
                example.setdefault(key, (r["seq"].sequence_id, first))
        if found:
            parts = [f"{track}: {kind} x{n} (e.g. {example[(track, kind)][0]}: {example[(track, kind)][1][:200]})"
                     for (track, kind), n in found.items()]
            lines.append(f"- {label}: " + "; ".join(parts))
    return lines or ["None."]


def weak_cell(sub, label) -> str:
    n = sum(r["results"][label]["weak"] > 0 for r in sub)
    return str(n) if n else "."


def default_failures(rows) -> list:
    lines = []
    for r in rows:
        res = r["results"][DEFAULT_LABEL]
        if "fail" in res:
            seq = r["seq"]
            msg = res["message"].splitlines()[0] if res["message"] else ""
            lines.append(f"- {seq.sequence_id} ({seq.track}{', est. offset' if r['mode'] == 'estimated' else ''}, "
                         f"{seq.setup}, {seq.manifest['robot']} {seq.manifest['family']}, level `{seq.level}`, "
                         f"{r['n_keyframes']} keyframes): {res['fail']}: {msg[:300]}{'...' if len(msg) > 300 else ''}")
    return lines or ["None."]


def solving_peers(row) -> list:
    """The peers whose X is within SOLVED_DEG / SOLVED_MM of the truth on this row."""
    return [label for label in PEERS if "err" in row["results"][label]
            and row["results"][label]["err"][0] <= SOLVED_DEG and row["results"][label]["err"][1] <= SOLVED_MM]


def refused_but_solved(rows) -> list:
    """Per track: the default's refusals (DegenerateMotionError) of sequences some peer solves within
    SOLVED_DEG / SOLVED_MM, each listed with the peers and the refusal."""
    lines = ["| track | default's refusals | of which a peer solves |", "|---|---:|---:|"]
    cases = []
    for title, sub in columns(rows):
        refused = [r for r in sub if r["results"][DEFAULT_LABEL].get("fail") == REFUSED]
        solved = [(r, solving_peers(r)) for r in refused]
        solved = [(r, peers) for r, peers in solved if peers]
        lines.append(f"| {title} | {len(refused)} | {len(solved)} |")
        for r, peers in solved:
            best = min(peers, key=lambda label: r["results"][label]["err"][0])
            rot, trans = r["results"][best]["err"]
            msg = r["results"][DEFAULT_LABEL]["message"].splitlines()[0]
            cases.append(f"- {r['seq'].sequence_id} ({title}, level `{r['seq'].level}`, {r['n_keyframes']} keyframes): "
                         f"{len(peers)} peers within {SOLVED_DEG:g} deg / {SOLVED_MM:g} mm, best {best} "
                         f"{rot:.3g} deg / {trans:.3g} mm; refusal: {msg[:240]}{'...' if len(msg) > 240 else ''}")
    return lines + [""] + (cases or ["No such refusal."])


def outlier_fractions(rows) -> list:
    """The outlier track per share of bad poses: the default's median error and refusals, the best peer's
    median, and the default's median over its own median without bad poses (target at most OUTLIER_RATIO
    at 50%)."""
    sub = [r for r in rows if r["track"] == "outliers" and r["mode"] == "oracle"]
    if not sub:
        return ["No outlier track in this run."]
    def frac(r) -> float:  # KinHEC's level "fraction=0.5|model=...|tails=..."
        return float(r["seq"].level.split("|")[0].split("=")[1])

    def med(rs, label) -> np.ndarray:
        errs = [r["results"][label]["err"] for r in rs if "err" in r["results"][label]]
        return np.median(np.array(errs), axis=0) if errs else np.array([np.nan, np.nan])

    def oracle_med(rs, key="oracle") -> np.ndarray:
        errs = [r[key]["err"] for r in rs if "err" in r.get(key, {})]
        return np.median(np.array(errs), axis=0) if errs else np.array([np.nan, np.nan])

    def paired(rs) -> tuple:
        """The default's median over the same sequences with their outliers undone, where both answered."""
        both = [r for r in rs if "err" in r.get("clean", {}) and "err" in r["results"][DEFAULT_LABEL]]
        return len(both), med(both, DEFAULT_LABEL), oracle_med(both, "clean")

    levels = sorted({frac(r) for r in sub})
    clean = med([r for r in sub if frac(r) == 0.0], DEFAULT_LABEL)
    lines = ["| bad poses | sequences | default: rot (deg) / trans (mm) | default refused | over its 0% median "
             "(rot, trans) | outliers undone: sequences, rot / trans | over the same sequences undone (rot, trans) | "
             "oracle: rot / trans | default over oracle (rot, trans) | best peer by median rotation: "
             "rot / trans | that peer failed |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
    for f in levels:
        rs = [r for r in sub if frac(r) == f]
        ours = med(rs, DEFAULT_LABEL)
        refused = sum(r["results"][DEFAULT_LABEL].get("fail") is not None for r in rs)
        peers = {label: med(rs, label) for label in PEERS}
        best = min((label for label in peers if np.isfinite(peers[label][0])), key=lambda label: peers[label][0],
                   default=None)
        peer_cell = f"{best}: {fmt(peers[best][0])} / {fmt(peers[best][1])}" if best else "-"
        peer_fail = sum("err" not in r["results"][best] for r in rs) if best else 0
        oracle = oracle_med(rs)
        n_both, ours_both, undone = paired(rs)
        undone_cells = (f"{n_both}, {fmt(undone[0])} / {fmt(undone[1])} | {ours_both[0] / undone[0]:.2f}x, "
                        f"{ours_both[1] / undone[1]:.2f}x" if n_both else "- | -")
        lines.append(f"| {f:.0%} | {len(rs)} | {fmt(ours[0])} / {fmt(ours[1])} | {refused} | "
                     f"{ours[0] / clean[0]:.2f}x, {ours[1] / clean[1]:.2f}x | {undone_cells} | "
                     f"{fmt(oracle[0])} / {fmt(oracle[1])} | "
                     f"{ours[0] / oracle[0]:.2f}x, {ours[1] / oracle[1]:.2f}x | {peer_cell} | {peer_fail} |")
    missing = [r["seq"].sequence_id for r in sub if r.get("not_undone")]
    lines += ["", "Sequences with bad poses left out of the undone columns (no configuration in the tier's plan, "
              "or its regeneration with outlier fraction 0 did not give the same robot poses and kept camera poses "
              "to the bit): " + (", ".join(missing) if missing else "none") + "."]
    return lines


def agreement(rows) -> list:
    """The reader's pairs against KinHEC's own pairing, and KinHEC's solvers here against KinHEC's
    benchmark verbatim on eye-in-hand sequences (where both get the same input)."""
    pairs = [r["pairing"] for r in rows]
    same = [p for p in pairs if p[2] is not None]
    fewer = [(r["seq"].sequence_id, r["mode"], p) for r, p in zip(rows, pairs) if p[2] is None]
    text = (f"Pairing: the reader's pose pairs equal KinHEC's own (`Sequence.axyb_poses`) on {len(same)} of "
            f"{len(pairs)} (sequence, mode) cases, to {max((p[2] for p in same), default=0.0):.1e} per matrix entry")
    if fewer:
        text += ("; frame counts differ on " + ", ".join(f"{sid} {mode} ({p[0]} against {p[1]})"
                                                        for sid, mode, p in fewer)
                 + " (the reader drops camera frames outside the robot stream, KinHEC clamps them)")
    lines = [text + "."]
    n = exact = close = mismatch = 0
    worst = (0.0, "")
    for r in rows:
        if r["seq"].setup != "eye_in_hand":
            continue
        for label in KINHEC:
            n += 1
            here, there = r["results"][label], r["verbatim"][label]
            if "err" not in here or not there["ok"]:
                same_fate = ("err" not in here) == (not there["ok"])
                exact += same_fate
                mismatch += not same_fate
                continue
            d = np.abs(np.subtract(here["err"], (there["X_rot_err_deg"], there["X_trans_err_mm"])))
            if np.all(d <= (AGREE_DEG, AGREE_MM)):
                exact += 1
                continue
            rel = float(np.max(d / np.maximum(np.abs(here["err"]), 1e-12)))
            close += rel <= AGREE_REL
            worst = max(worst, (rel, f"{r['seq'].sequence_id} {r['mode']} {label}"))
    text = (f"KinHEC's solvers as run here against KinHEC's benchmark verbatim, on the eye-in-hand (sequence, mode, "
            f"solver) cases: {exact} of {n} agree within {AGREE_DEG:g} deg / {AGREE_MM:g} mm (or fail alike)")
    if n - exact - mismatch:
        beyond = n - exact - close - mismatch
        text += (f", {close} more within {AGREE_REL:g} of the error" + (f", {beyond} by more" if beyond else "")
                 + f" (largest relative difference {worst[0]:.2g}, {worst[1]}): the reader's and KinHEC's pose "
                 "conversions differ in rounding, which the iterative refinements' stopping rules and "
                 "ill-conditioned (degenerate) motions amplify")
    if mismatch:
        text += f"; {mismatch} succeed on one side only"
    return lines + ["", text + "."]


def offset_lines(rows) -> list:
    est = [r for r in rows if r["mode"] == "estimated"]
    if not est:
        return []
    err = [1e3 * abs(r["offset"] - r["seq"].time_offset) for r in est]
    return [f"Clock offset estimated by KinHEC's benchmark (angular-speed cross-correlation) on the {len(est)} "
            f"asynchronous sequences: error median {np.median(err):.3g} ms, largest {np.max(err):.3g} ms.", ""]


def scale_lines(rows) -> list:
    """andreff_scale's relative scale error, as KinHEC's leaderboard states it, per track with scale."""
    lines = []
    for title, sub in columns(rows):
        sub = [r for r in sub if not r["seq"].metric]
        if not sub:
            continue
        parts = []
        for label in sorted(SCALE_METHODS):
            rel = [abs(1.0 / r["results"][label]["scale"] - r["seq"].scale) / r["seq"].scale for r in sub
                   if "scale" in r["results"][label] and r["results"][label]["scale"]]
            parts.append(f"{label} median {fmt(np.median(rel)) if rel else '-'} over {len(rel)}")
        lines.append(f"- {title} ({len(sub)} sequences with camera translations not in metres): " + "; ".join(parts))
    return lines or ["No sequence with a camera scale."]


def unscaled_columns(rows) -> list:
    """(title, rows) per track of the sequences whose camera translations are not metric (KinHEC's
    scale != 1 or drifting: the monocular track, some mixed sequences)."""
    out = []
    for title, sub in columns(rows):
        sub = [r for r in sub if not r["seq"].metric]
        if sub:
            out.append((title, sub))
    return out


def answered_cell(sub, label) -> str:
    """Median error over the sequences answered, and how many were not."""
    failed = sum("err" not in r["results"][label] for r in sub)
    return median_cell(sub, label) + (f" ({failed} failed)" if failed else "")


def paired_lines(cols) -> list:
    """Per track and peer: the scale-estimating default's median error against the peer's on the sequences
    both answered, and the default's refusals of sequences the peer solves within SOLVED_DEG / SOLVED_MM."""
    lines = [f"| track | peer | both answered | {SCALED_LABEL}: rot / trans | peer: rot / trans | ours lower (rot, "
             "trans) | refused where the peer solves |", "|---|---|---:|---:|---:|---|---:|"]
    for title, sub in cols:
        for peer in ("handeye andreff_scale", *PEERS):
            both = [r for r in sub if "err" in r["results"][SCALED_LABEL] and "err" in r["results"][peer]]
            refused = sum(r["results"][SCALED_LABEL].get("fail") is not None and "err" in r["results"][peer]
                          and r["results"][peer]["err"][0] <= SOLVED_DEG and r["results"][peer]["err"][1] <= SOLVED_MM
                          for r in sub)
            if not both:
                lines.append(f"| {title} | {peer} | 0 | - | - | - | {refused} |")
                continue
            ours = np.median([r["results"][SCALED_LABEL]["err"] for r in both], axis=0)
            theirs = np.median([r["results"][peer]["err"] for r in both], axis=0)
            lower = ", ".join("yes" if o < t else "no" for o, t in zip(ours, theirs))
            lines.append(f"| {title} | {peer} | {len(both)} | {fmt(ours[0])} / {fmt(ours[1])} | "
                         f"{fmt(theirs[0])} / {fmt(theirs[1])} | {lower} | {refused} |")
    return lines


def coverage_cell(sub, label) -> str:
    """Answers outside the reported 3-sigma region over answers with a covariance, and how many of
    them took the accumulating camera errors (refine/drift.rs)."""
    answers = [r["results"][label] for r in sub if "z2" in r["results"][label]]
    if not answers:
        return "-"
    outside = sum(a["z2"] > CHI2_6_3SIGMA for a in answers)
    steps = sum(a.get("camera_errors") == "accumulating" for a in answers)
    return f"{outside} of {len(answers)}" + (f" ({steps} steps)" if steps else "")


def scaled_lines(rows) -> list:
    """The default with scale=estimate on the sequences whose camera is not metric, against every peer."""
    cols = unscaled_columns(rows)
    if not cols:
        return ["No sequence with a camera scale in this run."]
    labels = [SCALED_LABEL, "handeye andreff_scale", *PEERS]
    return [*matrix(cols, labels, answered_cell), "", *paired_lines(cols)]


def report(rows, args, seconds: float, t_gen: float, check_notes) -> str:
    info = machine()
    cols = columns(rows)
    n_seq = len({r["seq"].sequence_id for r in rows})
    setups = Counter(r["seq"].setup for r in rows if r["mode"] == "oracle")
    eth = [t for t in TRACKS if any(r["track"] == t and r["seq"].setup == "eye_to_hand" for r in rows)]
    lines = [
        f"Machine: {info['cpu']}, {info['cores']} cores, {info['os']}  ",
        f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}, handeye {info['handeye']}, "
        f"KinHEC {kinhec.__version__}; {info['date']}  ",
        f"`python benchmarks/kinhec_eval.py --tier {args.tier}"
        + (f" --tracks {' '.join(args.tracks)}" if args.tracks else "")
        + (" --unscaled-only" if args.unscaled_only else "") + f"`: {n_seq} sequences of KinHEC's tier "
        f"`{args.tier}` ({', '.join(f'{n} {s}' for s, n in sorted(setups.items()))}), {seconds:.0f} s in one process "
        f"({t_gen:.0f} s generating or re-indexing the cache). Protocol: KinHEC's benchmark (kinhec/benchmark.py): "
        "synchronous streams paired row by row, asynchronous ones by interpolating the robot stream at camera time "
        "minus the true offset (columns without a note) and minus the offset KinHEC's benchmark estimates "
        "(\"est. offset\"); frames without a measurement dropped; keyframes at least "
        f"{KEYFRAME_DEG:g} deg or {KEYFRAME_M * 100:g} cm apart, at most {MAX_KEYFRAMES}. Every method gets the same "
        "keyframe poses and estimates handeye's X (flange_T_camera, or base_T_camera for eye_to_hand): handeye "
        "`calibrate(robot, camera, setup=..., method=m)` with its defaults (all pairs i < j; the refinement where it "
        "applies); OpenCV `calibrateHandEye` (all pairs, formed by OpenCV); KinHEC's solver wrappers "
        "(`kinhec.benchmark.SOLVERS`) as its benchmark calls them, on consecutive keyframe motions (absolute poses "
        "for shah, li_kronecker, shah+lm), in handeye's convention. Before the run every method recovered X and Y "
        f"on noise-free KinHEC sequences of both setups ({'; '.join(check_notes)}) and andreff_scale X and the "
        "scale on a noise-free monocular one. The monocular track (and some mixed sequences) has camera "
        "translations in unknown units (KinHEC's `scale`, drifting in some): only andreff_scale is meant for it; "
        "handeye's andreff solves the same joint system and projects its block to a rotation, so it returns "
        "andreff_scale's X wherever andreff_scale answers (also on the monocular track).",
        "",
        "Median error of X over the sequences each method answered, rotation (deg) / translation (mm):",
        "",
        *matrix(cols, LABELS, median_cell),
        "",
        "Failures out of the sequences above: \"R\" = refused with handeye's DegenerateMotionError, the other "
        "number = any other exception, a non-finite or non-rigid X, or too few frames (\".\" = none). Medians "
        "above are over different subsets where methods fail differently:",
        "",
        *matrix(cols, LABELS, failure_cell),
        "",
        "The failures that are not DegenerateMotionError, by type (first line of one message):",
        "",
        *failure_types(rows),
        "",
        "handeye calls that raised a WeakDataWarning (silenced in the loop, counted here; sequences):",
        "",
        *matrix(cols, list(HANDEYE), weak_cell),
        "",
        f"Answers of handeye's refined methods whose true error lies outside the 3-sigma region of the covariance "
        f"they report (e^T C^-1 e > {CHI2_6_3SIGMA}, 6 dof: confident wrong answers), over the answers; \"steps\": "
        "how many took the camera errors as accumulating along the path (odometry) and X from the steps between "
        "poses:",
        "",
        *matrix(cols, [DEFAULT_LABEL, SCALED_LABEL], coverage_cell),
        "",
        f"Refusals of {DEFAULT_LABEL} (DegenerateMotionError) of sequences that some peer (OpenCV's or KinHEC's "
        f"methods above) solves within {SOLVED_DEG:g} deg / {SOLVED_MM:g} mm, per track (target 0, unless answering "
        "would be confidently wrong):",
        "",
        *refused_but_solved(rows),
        "",
        f"The outlier track by share of bad poses (KinHEC's `fraction`): {DEFAULT_LABEL}'s median error and "
        f"refusals, its median over its own median without bad poses (target at most {OUTLIER_RATIO}x at 50%), "
        "read two ways: over the 0% row (KinHEC draws new sequences per level, so that row is other sequences) "
        "and over the same sequences with their outliers undone (each generated again from its own KinHEC "
        "configuration and seed with an outlier fraction of 0: the same robot poses and the same camera poses, "
        "those KinHEC had replaced restored, checked to the bit; over the sequences where both answered); "
        "the oracle's (the same default on the keyframes KinHEC did not make outliers, by its per-frame label: "
        "half the poses at 50%) and the peer with the lowest median rotation error (over the sequences it "
        "answered):",
        "",
        *outlier_fractions(rows),
        "",
        f"Every refusal or error of {DEFAULT_LABEL}:",
        "",
        *default_failures(rows),
        "",
        f"Camera translations not in metres (KinHEC's `scale` != 1 or drifting: the monocular track, some mixed "
        f"sequences): {SCALED_LABEL} (the default pipeline with the camera's scale as one more unknown) against "
        "handeye's andreff_scale and every peer; median error of X, rotation (deg) / translation (mm), over the "
        "sequences each answered, then per peer on the sequences both answered:",
        "",
        *scaled_lines(rows),
        "",
        "Camera scale (andreff_scale and the scale-estimating default), relative error |scale_est - scale| / scale "
        "with KinHEC's scale (t_measured = scale t_metric; for drifting scale the nominal value):",
        "",
        *scale_lines(rows),
        "",
        *offset_lines(rows),
        "KinHEC's own leaderboard, computed here (`kinhec.benchmark.evaluate_sequence`, verbatim): median error of "
        "KinHEC's X over the sequences each solver answered, rotation (deg) / translation (mm). KinHEC's X is "
        "handeye's X for eye_in_hand and the marker pose flange_T_marker (handeye's Y) for eye_to_hand, so on the "
        f"tracks with eye-to-hand sequences ({', '.join(eth) or 'none here'}) the numbers differ from the KinHEC "
        "rows above:",
        "",
        *matrix(cols, list(KINHEC), verbatim_cell),
        "",
        *agreement(rows),
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tier", default="smoke", help="KinHEC tier: smoke (46 sequences, default), small (about "
                        "500), medium, full, or a tier YAML")
    parser.add_argument("--tracks", nargs="+", choices=TRACKS, default=None, help="only these tracks (default all)")
    parser.add_argument("--data", type=Path, default=None, help="cache of generated data "
                        "(default ~/.cache/handeye/kinhec/<tier>)")
    parser.add_argument("--workers", type=int, default=1, help="KinHEC generation processes")
    parser.add_argument("--write-docs", action="store_true", help="replace the marked section of docs/results.md")
    parser.add_argument("--unscaled-only", action="store_true", help="only the sequences whose camera translations "
                        "are not metric (KinHEC's scale != 1 or drifting); not with --write-docs")
    args = parser.parse_args(argv)
    if args.unscaled_only and args.write_docs:
        parser.error("--unscaled-only runs part of the study; docs/results.md takes the whole of it")
    data = args.data or Path.home() / ".cache" / "handeye" / "kinhec" / Path(args.tier).stem
    tracks = args.tracks or list(TRACKS)
    t0 = time.perf_counter()
    log(f"generating / reusing KinHEC tier {args.tier!r} ({', '.join(tracks)}) in {data}")
    generate(args.tier, data, args.workers, tracks)
    t_gen = time.perf_counter() - t0
    log("checking every method on noise-free KinHEC sequences (both setups, monocular)")
    notes = check_exact()
    rows = evaluate(data, tracks, args.unscaled_only, args.tier)
    seconds = time.perf_counter() - t0
    body = report(rows, args, seconds, t_gen, notes)
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", START, END, body, HEADING, create=True)
        log("docs/results.md updated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
