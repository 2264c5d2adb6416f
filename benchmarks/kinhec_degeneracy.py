"""KinHEC's `motion` track (motion design and degeneracy): does handeye refuse what it cannot
determine, and is the uncertainty it reports honest when it answers?

KinHEC (pip install kinhec) generates the track locally: sub-track `cone` (free-floating flange,
rotation axes inside a cone of half-angle 0-90 deg, rotation magnitude range, number of stations),
`joint_subsets` (real arms moving a subset of joints: single, parallel axes, wrist, all) and
`n_poses` (look-at stations, 3-100 poses). Every sequence is read with handeye.io.read_kinhec_sequence
and the same poses go to every method: KinHEC's benchmark protocol keyframes (frames at least 5 deg
or 2 cm apart, at most 200; all frames if fewer than 3 survive).

* handeye: `handeye.calibrate(robot, camera, setup=..., **DEFAULT_CALL)`, classified as
  - "raised": DegenerateMotionError / InsufficientDataError (the message is kept);
  - "within 3 sigma" / "confident wrong": answered, and the true error e lies inside / outside the
    3-sigma region of the reported 6x6 covariance C. e is in C's frame (docs/methods.md,
    refinement): R_true = R_est exp([w]) gives w = log(R_est^T R_true) (rad), then
    v = t_true - t_est (m). The 6-dof Mahalanobis form decides: e^T C^-1 e <= chi2_6(0.9973)
    = 20.06, the probability of |z| <= 3 for one Gaussian. The per-component test
    (|e_k| <= 3 sqrt(C_kk) for all six) is counted beside it;
  - "other error": any other exception, or no covariance.
* peers on the same keyframes: cv2.calibrateHandEye (TSAI, PARK, DANIILIDIS; all pairs, as OpenCV
  forms them) and KinHEC's baselines as its benchmark runs them (consecutive keyframe motions for
  A X = X B, absolute poses for shah), with motions written in handeye's convention so that every
  method estimates handeye's X (base_T_camera for eye_to_hand, where KinHEC's own X is the marker).
  Before measuring, every method must recover X on noise-free KinHEC sequences of both setups.

Data are cached in --data (default ~/.cache/handeye/kinhec/<tier>); a re-run reuses them.

    python benchmarks/kinhec_degeneracy.py [--tier small|smoke|medium|full|tier.yaml] [--data DIR] [--write-docs]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import handeye
import handeye.io
import kinhec
import numpy as np
from handeye.progress import progress
from kinhec import solvers
from kinhec.config import SequenceConfig, default_camera_noise, default_robot_noise, default_sampling
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section  # noqa: E402
from _kinhec import KEYFRAME_DEG, KEYFRAME_M, MAX_KEYFRAMES, as_pose, generate, keyframes, split  # noqa: E402

#: handeye's call under test: the default (robust pipeline, then the refinement).
DEFAULT_CALL: dict = {}
RAISED = tuple(getattr(handeye, name) for name in ("DegenerateMotionError", "InsufficientDataError")
               if hasattr(handeye, name))  # InsufficientDataError is not in every handeye yet
CHI2_3SIGMA = float(chi2.ppf(chi2.cdf(9.0, 1), 6))  # 6-dof region with the probability of |z| <= 3
EXACT_DEG, EXACT_MM = 1e-6, 1e-6
DEGENERATE_LAMBDA2 = 1e-9  # KinHEC's values: 0 to 1e-16 for parallel axes, >= 1e-4 for a 2 deg cone
ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- kinhec_degeneracy:start -->", "<!-- kinhec_degeneracy:end -->"
HEADING = "KinHEC motion track: degeneracy and reported uncertainty"
OUTCOMES = ("raised", "within 3 sigma", "confident wrong", "other error")
HANDEYE = "handeye " + (", ".join(f"{k}={v}" for k, v in DEFAULT_CALL.items()) or "default")
OPENCV = {"OpenCV TSAI": cv2.CALIB_HAND_EYE_TSAI, "OpenCV PARK": cv2.CALIB_HAND_EYE_PARK,
          "OpenCV DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS}
KINHEC_AXXB = {"KinHEC tsai_lenz": solvers.tsai_lenz, "KinHEC park_martin": solvers.park_martin,
               "KinHEC horaud_dornaika": solvers.horaud_dornaika, "KinHEC daniilidis": solvers.daniilidis,
               "KinHEC andreff": solvers.andreff,
               "KinHEC park_martin+lm": lambda A, B: solvers.refine_lm(A, B, solvers.park_martin(A, B))}
PEERS = (*OPENCV, *KINHEC_AXXB, "KinHEC shah")


def log(*parts) -> None:
    print(*parts, file=sys.stderr, flush=True)


# ---------------------------------------------------------------- data

# ---------------------------------------------------------------- methods

def peers(robot: np.ndarray, camera: np.ndarray, setup: str) -> dict:
    """{label: X estimate or an exception}; every peer estimates handeye's X.

    handeye's closure, flange[i] X camera[i] = const with flange = base_T_flange (eye_in_hand) or
    its inverse (eye_to_hand), is KinHEC's A_i X = Y B_i with A_i = flange[i], B_i = inv(camera[i]),
    and OpenCV's calibrateHandEye with gripper2base = flange, target2cam = camera.
    """
    flange = robot if setup == "eye_in_hand" else np.linalg.inv(robot)
    A_abs, B_abs = flange, np.linalg.inv(camera)
    A = np.linalg.inv(A_abs[:-1]) @ A_abs[1:]  # consecutive keyframes, as KinHEC's benchmark
    B = np.linalg.inv(B_abs[:-1]) @ B_abs[1:]
    out = {}
    calls = {label: (lambda flag=flag: as_pose(*cv2.calibrateHandEye(*split(flange), *split(camera), method=flag)))
             for label, flag in OPENCV.items()}
    calls.update({label: (lambda fn=fn: fn(A, B)) for label, fn in KINHEC_AXXB.items()})
    calls["KinHEC shah"] = lambda: solvers.shah(A_abs, B_abs)[0]
    for label, call in calls.items():
        try:
            X = np.asarray(call(), dtype=float)
            R = X[:3, :3]
            rigid = np.all(np.isfinite(X)) and np.linalg.det(R) > 0 and np.allclose(R.T @ R, np.eye(3), atol=1e-6)
            out[label] = X if rigid else ValueError("not a rigid transform (non-finite or reflected rotation)")
        except Exception as exc:  # a peer failing is a result, not a crash
            out[label] = exc
    return out


def error_vector(X_est: np.ndarray, X_true: np.ndarray) -> np.ndarray:
    """True error in the covariance's parameters: R_true = R_est exp([w]), t_true = t_est + v."""
    w = Rotation.from_matrix(X_est[:3, :3].T @ X_true[:3, :3]).as_rotvec()
    return np.concatenate([w, X_true[:3, 3] - X_est[:3, 3]])


def mahalanobis2(e: np.ndarray, C: np.ndarray) -> float:
    """e^T C^-1 e; infinite if e has a component where C has no (or a negative) variance."""
    lam, U = np.linalg.eigh(C)
    proj = U.T @ e
    floor = 1e-12 * max(lam.max(), 0.0)
    if np.any((lam <= floor) & (np.abs(proj) > 0)):
        return float("inf")
    return float(np.sum(proj**2 / lam))


def run_handeye(seq, robot, camera) -> dict:
    try:
        cal = handeye.calibrate(robot, camera, setup=seq.setup, **DEFAULT_CALL)
    except RAISED as exc:
        return {"outcome": "raised", "message": f"{type(exc).__name__}: {exc}"}
    except Exception as exc:  # anything else is reported as such
        return {"outcome": "other error", "message": f"{type(exc).__name__}: {exc}"}
    kept = cal.pose_inliers  # the robust pipeline's choice of poses
    res = {"X": cal.X, "observability": cal.observability.to_dict(), "noise_estimate": cal.noise_estimate,
           "kept": len(robot) if kept is None else int(np.sum(kept))}
    C = cal.covariance
    if C is None:
        return {**res, "outcome": "other error", "message": "no covariance"}
    e = error_vector(cal.X, seq.X)
    sigma = np.sqrt(np.clip(np.diag(C), 0.0, None))
    m2 = mahalanobis2(e, C)
    res.update(e=e, sigma=sigma, m2=m2, per_component=bool(np.all(np.abs(e) <= 3 * sigma)),
               outcome="within 3 sigma" if m2 <= CHI2_3SIGMA else "confident wrong")
    return res


def check_exact() -> None:
    """Every method recovers X on noise-free KinHEC sequences of both setups, else abort."""
    for seed, setup in enumerate(handeye.SETUPS):
        cfg = SequenceConfig(
            f"check-{seed:06d}", "check", "exact", seed=100 + seed, robot="ur5e", configuration=setup,
            family="joint_waypoints", family_params={"n_waypoints": 12},
            sampling={**default_sampling(), "mode": "stations", "n_stations": 12},
            robot_noise={**default_robot_noise(), "models": ["none"]},
            camera_noise={**default_camera_noise(), "model": "none"},
            target="checker_9x6_25mm" if setup == "eye_in_hand" else "marker_3x3_30mm")
        with tempfile.TemporaryDirectory() as tmp:
            writer = kinhec.DatasetWriter(Path(tmp))
            writer.add(kinhec.generate_sequence(cfg))
            writer.close()
            seq = handeye.io.read_kinhec_sequence(tmp)
        found = {HANDEYE: run_handeye(seq, seq.robot_poses, seq.camera_poses).get("X")}
        found.update(peers(seq.robot_poses, seq.camera_poses, setup))
        for label, X in found.items():
            if not isinstance(X, np.ndarray):
                raise SystemExit(f"{label} failed on a noise-free {setup} sequence: {X}")
            rot, trans = handeye.transform_difference(X, seq.X)
            if rot > EXACT_DEG or trans > EXACT_MM:
                raise SystemExit(f"{label} misses X on a noise-free {setup} sequence: {rot:.3g} deg, {trans:.3g} mm")


# ---------------------------------------------------------------- evaluation

def subtrack(seq) -> str:
    return (seq.manifest["config_json"] or {}).get("tags", {}).get("subtrack", "?")


def describe(seq) -> str:
    """The factors of a sequence in words."""
    tags = seq.manifest["config_json"]["tags"]
    if tags.get("subtrack") == "cone":
        return (f"cone {tags['cone_half_angle_deg']} deg, rotations {tags['rot_min_deg']}-{tags['rot_max_deg']} deg, "
                f"{tags['n_waypoints']} stations")
    if tags.get("subtrack") == "joint_subsets":
        return f"{seq.manifest['robot']}, joints {tags['subset']}, continuous {seq.manifest['duration_s']:g} s"
    return f"{seq.manifest['robot']}, {tags.get('n_stations')} look-at stations"


def noise_text(m: dict) -> str:
    return (f"robot {m['robot_rot_std_rad'] * 1e3:g} mrad / {m['robot_trans_std_m'] * 1e3:g} mm, camera "
            f"{m['camera_rot_std_rad'] * 1e3:g} mrad / {m['camera_trans_std_m'] * 1e3:g} mm lateral, "
            f"{m['camera_trans_std_z_m'] * 1e3:g} mm depth")


def evaluate(data: Path, ids) -> list:
    rows = []
    for sid in progress(ids, label="kinhec_degeneracy: sequences"):
        seq = handeye.io.read_kinhec_sequence(data, sid)
        idx = keyframes(seq.robot_poses)
        robot, camera = seq.robot_poses[idx], seq.camera_poses[idx]
        ours = run_handeye(seq, robot, camera)
        errors = {}
        for label, X in peers(robot, camera, seq.setup).items():
            errors[label] = handeye.transform_difference(X, seq.X) if isinstance(X, np.ndarray) else None
        if "X" in ours:
            errors[HANDEYE] = handeye.transform_difference(ours["X"], seq.X)
        rows.append({"seq": seq, "subtrack": subtrack(seq), "n_keyframes": len(idx), "handeye": ours,
                     "errors": errors})
    return rows


# ---------------------------------------------------------------- report

def fmt(v: float) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.3g}"


def medians(rows, label: str, keep=lambda r: True) -> str:
    errs = [r["errors"].get(label) for r in rows if keep(r)]
    errs = [e for e in errs if e is not None]
    if not errs:
        return "- | - | 0"
    rot, trans = np.median(np.array(errs), axis=0)
    return f"{fmt(rot)} | {fmt(trans)} | {len(errs)}"


def outcome_cells(rows) -> str:
    counts = [sum(r["handeye"]["outcome"] == o for r in rows) for o in OUTCOMES]
    return " | ".join(str(c) for c in counts)


def tables(rows) -> list:
    groups = list(dict.fromkeys(r["subtrack"] for r in rows))
    answered = lambda r: "X" in r["handeye"]  # noqa: E731
    raised = lambda r: r["handeye"]["outcome"] == "raised"  # noqa: E731
    lines = ["Outcome of handeye per sub-track (sequences):", "",
             "| sub-track | sequences | " + " | ".join(OUTCOMES) + " | outside 3 sigma per component "
             "| answers with poses dropped by the robust pipeline |",
             "|---|---:|" + "---:|" * (len(OUTCOMES) + 2)]
    for g in groups + ["all"]:
        sub = [r for r in rows if g in ("all", r["subtrack"])]
        outside = sum(r["handeye"].get("per_component") is False for r in sub)
        dropped = sum(r["handeye"].get("kept", r["n_keyframes"]) < r["n_keyframes"] for r in sub)
        lines.append(f"| {g} | {len(sub)} | {outcome_cells(sub)} | {outside} | {dropped} |")
    lines += ["", "Per factor level (KinHEC's `level`): handeye's outcome, its median error where it answered, and the "
              "median sigma it reported (norms of the three rotation / translation sigmas):", "",
              "| sub-track | level | n | " + " | ".join(OUTCOMES) + " | error rot (deg) | error trans (mm) "
              "| sigma rot (deg) | sigma trans (mm) |",
              "|---|---|---:|" + "---:|" * (len(OUTCOMES) + 4)]
    for g in groups:
        for level in dict.fromkeys(r["seq"].level for r in rows if r["subtrack"] == g):
            sub = [r for r in rows if r["subtrack"] == g and r["seq"].level == level]
            ans = [r for r in sub if "sigma" in r["handeye"]]
            err = np.median([r["errors"][HANDEYE] for r in ans], axis=0) if ans else (None, None)
            sig = np.median([[np.degrees(np.linalg.norm(r["handeye"]["sigma"][:3])),
                              1e3 * np.linalg.norm(r["handeye"]["sigma"][3:])] for r in ans], axis=0) if ans \
                else (None, None)
            robots = sorted({r["seq"].manifest["robot"] for r in sub})
            lines.append(f"| {g} | {level}{' (' + ', '.join(robots) + ')' if g != 'cone' else ''} | {len(sub)} | "
                         f"{outcome_cells(sub)} | {fmt(err[0])} | {fmt(err[1])} | {fmt(sig[0])} | {fmt(sig[1])} |")
    lines += ["", "Median error of X per method (rotation deg | translation mm | sequences answered): over every "
              "sequence the method answered, over those handeye answered, and over those handeye refused:", "",
              "| sub-track | method | all: rot | trans | n | handeye answered: rot | trans | n "
              "| handeye raised: rot | trans | n |", "|---|---|" + "---:|" * 9]
    for g in groups:
        sub = [r for r in rows if r["subtrack"] == g]
        for label in (HANDEYE, *PEERS):
            lines.append(f"| {g} | {label} | {medians(sub, label)} | {medians(sub, label, answered)} | "
                         f"{medians(sub, label, raised)} |")
    return lines


def wrong_cases(rows) -> list:
    bad = [r for r in rows if r["handeye"]["outcome"] == "confident wrong"]
    lines = [f"Confident-wrong cases ({len(bad)}): true error e (rotation in the camera frame, deg; translation, mm) "
             "against the reported sigma per component, the Mahalanobis value e^T C^-1 e "
             f"(3-sigma bound {CHI2_3SIGMA:.2f}), and what handeye's observability said:", ""]
    if not bad:
        return lines + ["None."]
    for r in bad:
        seq, h = r["seq"], r["handeye"]
        e, s = h["e"], h["sigma"]
        rot, trans = r["errors"][HANDEYE]
        obs = h["observability"]
        noise = h["noise_estimate"]
        estimate = f"; per-pose noise it estimated {noise[0]:.3g} deg / {noise[1]:.3g} mm" if noise else ""
        lines.append(
            f"- {seq.sequence_id} ({r['subtrack']}: {describe(seq)}, {seq.setup}; {r['n_keyframes']} keyframes; "
            f"noise {noise_text(seq.manifest)}): error {rot:.3g} deg / {trans:.3g} mm; "
            f"e rot ({', '.join(f'{np.degrees(v):.3g}' for v in e[:3])}) deg vs sigma "
            f"({', '.join(f'{np.degrees(v):.3g}' for v in s[:3])}); e trans "
            f"({', '.join(f'{1e3 * v:.3g}' for v in e[3:])}) mm vs sigma "
            f"({', '.join(f'{1e3 * v:.3g}' for v in s[3:])}); "
            f"max |e_k|/sigma_k {np.max(np.abs(e) / s):.1f}, e^T C^-1 e {h['m2']:.1f}; "
            f"per-component test {'passes' if h['per_component'] else 'fails'}; observability: "
            f"{obs['rotating_motions']} rotating motions, axis spread {obs['axis_spread_deg']:.3g} deg{estimate}; "
            f"robust pipeline kept {h['kept']} of {r['n_keyframes']} poses")
    return lines


def degenerate_answers(rows) -> list:
    """Answers on motions KinHEC's own descriptor calls exactly degenerate (all rotation axes parallel)."""
    hits = [r for r in rows if r["seq"].manifest["axis_scatter_lambda2"] < DEGENERATE_LAMBDA2 and "e" in r["handeye"]]
    n = sum(r["seq"].manifest["axis_scatter_lambda2"] < DEGENERATE_LAMBDA2 for r in rows)
    lines = [f"Answered although the true motions are exactly degenerate (KinHEC's axis_scatter_lambda2 < "
             f"{DEGENERATE_LAMBDA2:g}: every rotation axis parallel): {len(hits)} of {n}:", ""]
    for r in hits:
        h = r["handeye"]
        rot, trans = r["errors"][HANDEYE]
        s_rot, s_trans = np.degrees(np.linalg.norm(h["sigma"][:3])), 1e3 * np.linalg.norm(h["sigma"][3:])
        lines.append(f"- {r['seq'].sequence_id} ({describe(r['seq'])}; {r['n_keyframes']} keyframes): {h['outcome']}, "
                     f"error {rot:.3g} deg / {trans:.3g} mm, reported sigma {s_rot:.3g} deg / {s_trans:.3g} mm, "
                     f"axis spread it measured {h['observability']['axis_spread_deg']:.3g} deg")
    return lines


def raised_cases(rows) -> list:
    raised = [r for r in rows if r["handeye"]["outcome"] in ("raised", "other error")]
    lines = [f"Refusals and other errors ({len(raised)}), first line of the message:", ""]
    for r in raised:
        msg = r["handeye"]["message"].splitlines()[0]
        lines.append(f"- {r['seq'].sequence_id} ({r['subtrack']}: {describe(r['seq'])}; {r['n_keyframes']} keyframes):"
                     f" {r['handeye']['outcome']}: {msg[:300]}{'...' if len(msg) > 300 else ''}")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tier", default="small", help="KinHEC tier: smoke (8 sequences), small (84, default), "
                        "medium (1100), full (3580), or a tier YAML")
    parser.add_argument("--data", type=Path, default=None, help="cache of generated data "
                        "(default ~/.cache/handeye/kinhec/<tier>)")
    parser.add_argument("--workers", type=int, default=1, help="KinHEC generation processes")
    parser.add_argument("--write-docs", action="store_true", help="replace the marked section of docs/results.md")
    args = parser.parse_args(argv)
    data = args.data or Path.home() / ".cache" / "handeye" / "kinhec" / Path(args.tier).stem
    t0 = time.perf_counter()
    log(f"generating / reusing KinHEC tier {args.tier!r}, motion track, in {data}")
    generate(args.tier, data, args.workers, ["motion"])
    t_gen = time.perf_counter() - t0
    log("checking every method on noise-free KinHEC sequences")
    check_exact()
    ids = handeye.io.kinhec_sequence_ids(data, track="motion")
    rows = evaluate(data, ids)
    seconds = time.perf_counter() - t0

    info = machine()
    setups = sorted({r["seq"].setup for r in rows})
    noises = sorted({noise_text(r["seq"].manifest) for r in rows})
    header = [
        f"Machine: {info['cpu']}, {info['cores']} cores, {info['os']}  ",
        f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}, handeye {info['handeye']}, "
        f"KinHEC {kinhec.__version__}; {info['date']}  ",
        f"`python benchmarks/kinhec_degeneracy.py --tier {args.tier}`: {len(rows)} sequences of KinHEC's motion "
        f"track ({', '.join(setups)}), {seconds:.0f} s ({t_gen:.0f} s generating or checking the cache). Noise: "
        f"{'; '.join(noises)}. Every method gets the same KinHEC keyframes (at least {KEYFRAME_DEG:g} deg or "
        f"{KEYFRAME_M * 100:g} cm apart, at most {MAX_KEYFRAMES}). handeye = `calibrate(robot, camera, setup=..."
        f"{''.join(f', {k}={v}' for k, v in DEFAULT_CALL.items())})` (the default: robust pipeline, then the "
        "refinement). \"within 3 sigma\" / \"confident wrong\": the "
        f"true error e = (log(R_est^T R_true), t_true - t_est) against the reported covariance C, decided by "
        f"e^T C^-1 e <= {CHI2_3SIGMA:.2f} (chi-square, 6 dof, probability of 3 sigma); the per-component test "
        "(every |e_k| <= 3 sigma_k) is counted beside it. Peers: cv2.calibrateHandEye on all pairs; "
        "KinHEC's baselines on consecutive keyframe motions (shah on the absolute poses), all estimating handeye's "
        f"X. Every method recovered X within {EXACT_DEG:g} deg / {EXACT_MM:g} mm on noise-free KinHEC sequences "
        "of both setups first.",
    ]
    body = "\n".join(header + [""] + tables(rows) + [""] + wrong_cases(rows) + [""] + degenerate_answers(rows)
                     + [""] + raised_cases(rows))
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", START, END, body, HEADING, create=True)
        log("docs/results.md updated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
