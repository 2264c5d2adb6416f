"""Seed 000 (Zhang, Zhang, Yang 2017), "Continuous tracking experiment" (Fig. 8), simulated: after a
calibration, X moves by a few millimetres, new motions are recorded and X is re-estimated from the
previous answer. handeye zhang warm-started (x0 = previous X) against zhang cold, and the SQP
baseline warm against cold.

    python benchmarks/seed000_recalibration.py [--trials 200] [--quick] [--write-docs]

What the paper says (A) and what had to be assumed (*):
  A  "the laparoscope was moved for a couple of millimeters to introduce small change in calibration
     parameter X after the robot and laparoscope was registered via the hand-eye calibration in our
     last experiment. The previous calibration result was used as the initial value to re-perform
     the hand-eye calibration." Fig. 8 shows "two sets of new poses"; "the proposed two-step
     iterative method only needs two to three steps to converge, while the traditional optimization
     method requires almost 15 steps, particularly for the translational part". No times, errors
     or trial counts are given for this experiment.
  *  The experiment was on the DVRK, whose data are not public; it is simulated here with the
     paper's own simulation protocol (benchmarks/seed000_table1.py: the paper's X, 5 motion pairs in
     a 0.25 m cube, rotations up to 90 deg, rotation noise I + [dv x] with |dv| < 0.035 and 2 mm
     translation noise on A and B).
  *  "the previous calibration": handeye zhang (its default start) on 5 such motions of the
     original X. Its answer is off the original X by the noise, so the warm start is off the new X
     by that error plus the move.
  *  "moved for a couple of millimeters": X_new = X D, D a translation of 2 mm along a uniform
     random direction and a rotation of 0.5 deg about a uniform random axis. The paper mentions only
     millimetres; a laparoscope moved by hand does not move in pure translation, and Fig. 8a shows
     the Euler angles converging too, so a small rotation is included (the sensitivity table varies
     both, 0 deg included).
  *  "new poses": 5 new motion pairs of X_new, drawn and perturbed as above (one set per trial; the
     paper shows two).
  *  "the traditional optimization method" is warm-started too (the sentence about the initial
     value does not single out a method). SQP = benchmarks/sqp_baseline.py (scipy SLSQP on eq. 8)
     in both parametrisations of seed000_table1.py; cold SQP starts at the identity, its default
     (the paper states no SQP start).
  *  "steps to converge" (read off Fig. 8) = iterations until every later iterate is within 1e-4
     (Frobenius, the paper's norm, seed000_table1.SETTLED) of the method's own final X; iteration 0
     is the start. The solvers' own stopping rules (handeye: change of the unit dual quaternion
     <= 1e-10; SLSQP: ftol 1e-12) are reported beside. handeye zhang uses only the rotation of x0
     (its iteration runs on the real part, eq. 32-33); the start counted as iteration 0 is x0 itself.
  *  Time per calibration: wall time of one call, handeye's averaged over repeated calls (they
     take microseconds), SLSQP's as solve_sqp measures it (trace recording included).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import handeye
import numpy as np
from handeye.progress import progress
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section  # noqa: E402
from seed000_table1 import (  # noqa: E402
    CUBE,
    N_MOTIONS,
    ROT_NOISE,
    SETTLED,
    TRANS_NOISE,
    X_TRUE,
    duration,
    nearest_rotation,
    settled_at,
    skew,
    unit,
)
from sqp_baseline import solve_sqp  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SHIFT_MM, SHIFT_DEG = 2.0, 0.5  # the main run's move of X
MAX_ITERATIONS = 1000  # handeye zhang's cap (its default is 100)
# (key, label, solver, start): "warm" = the previous X, "default" = handeye's own start, "identity".
SOLVERS = [
    ("zhang_warm", "handeye zhang", "zhang", "warm"),
    ("zhang_default", "handeye zhang", "zhang", "default"),
    ("zhang_identity", "handeye zhang", "zhang", "identity"),
    ("sqp_matrix_warm", "SQP, R and t (5)-(7)", "matrix", "warm"),
    ("sqp_matrix_identity", "SQP, R and t (5)-(7)", "matrix", "identity"),
    ("sqp_dq_warm", "SQP, dual quaternion", "dual_quaternion", "warm"),
    ("sqp_dq_identity", "SQP, dual quaternion", "dual_quaternion", "identity"),
]
START_WORDS = {"warm": "warm (previous X)", "default": "cold (handeye's default start)", "identity": "cold (identity)"}
# The paper's numbers for this experiment (text under Fig. 8; no table).
PAPER_STEPS = {"zhang": "2-3 (Fig. 8, text)", "matrix": "almost 15 (Fig. 8, text)", "dual_quaternion": "—"}
# (warm, cold) pairs whose ratio is reported.
RATIOS = [("handeye zhang, warm / default start", "zhang_warm", "zhang_default"),
          ("handeye zhang, warm / identity", "zhang_warm", "zhang_identity"),
          ("SQP (5)-(7), warm / identity", "sqp_matrix_warm", "sqp_matrix_identity"),
          ("SQP dual quaternion, warm / identity", "sqp_dq_warm", "sqp_dq_identity")]


def motions_of(rng, x: np.ndarray, noise: float = 1.0):
    """seed000_table1.motions with X given: 5 noisy motion pairs (A_i, B_i) of x, the paper's protocol,
    the noise scaled by `noise`."""
    a = np.tile(np.eye(4), (N_MOTIONS, 1, 1))
    for m in a:
        m[:3, :3] = Rotation.from_rotvec(unit(rng) * np.radians(rng.uniform(0, 90.0))).as_matrix()
        m[:3, 3] = rng.uniform(-CUBE / 2, CUBE / 2, 3)
    b = np.linalg.inv(x) @ a @ x  # B_i = X^-1 A_i X (eq. 1)
    for m in (*a, *b):
        dv = unit(rng) * rng.uniform(0, ROT_NOISE) * noise
        m[:3, :3] = nearest_rotation((np.eye(3) + skew(dv)) @ m[:3, :3])
        m[:3, 3] += rng.normal(0, TRANS_NOISE * noise, 3)
    return a, b


def moved(rng, x: np.ndarray, shift_mm: float, shift_deg: float) -> np.ndarray:
    """x D: D translates by shift_mm along a random direction and rotates by shift_deg about a random axis."""
    d = np.eye(4)
    d[:3, :3] = Rotation.from_rotvec(unit(rng) * np.radians(shift_deg)).as_matrix()
    d[:3, 3] = unit(rng) * shift_mm / 1000.0
    return x @ d


def run_solver(a, b, solver: str, start: str, previous: np.ndarray, reps: int) -> dict:
    """One re-calibration: final X, own iteration count, iterations to settle, seconds per call.
    Raises handeye.HandEyeError if handeye's iteration does not converge."""
    x0 = previous if start == "warm" else np.eye(4) if start == "identity" else None
    first = x0 if x0 is not None else np.eye(4)  # iteration 0 (handeye's default start is a basis quaternion)
    if solver == "zhang":
        def call():
            return handeye.solve_axxb(a, b, method="zhang", x0=x0, keep_trace=True, max_iterations=MAX_ITERATIONS)
        cal = call()
        t0 = time.perf_counter()
        for _ in range(reps):
            call()
        seconds = (time.perf_counter() - t0) / reps
        iterates = np.concatenate([first[None], cal.trace])
        return {"x": cal.X, "own": cal.iterations, "settled": settled_at(iterates), "seconds": seconds,
                "ok": True}
    res = solve_sqp(a, b, x0=x0, parametrisation=solver)
    iterates = np.concatenate([first[None], res.trace_x, res.x[None]])
    return {"x": res.x, "own": res.iterations, "settled": settled_at(iterates), "seconds": res.seconds,
            "ok": res.success}


def trial(rng, shift_mm: float = SHIFT_MM, shift_deg: float = SHIFT_DEG, noise: float = 1.0,
          exact_previous: bool = False, reps: int = 20, keys=None) -> dict:
    """One experiment: calibrate X_TRUE (or, exact_previous, take it as the previous answer), move it,
    record new motions, re-calibrate with every solver (keys: a subset of SOLVERS' keys)."""
    a0, b0 = motions_of(rng, X_TRUE, noise)
    previous = X_TRUE.copy() if exact_previous else \
        handeye.solve_axxb(a0, b0, method="zhang", max_iterations=MAX_ITERATIONS).X
    x_new = moved(rng, X_TRUE, shift_mm, shift_deg)
    a, b = motions_of(rng, x_new, noise)
    t0 = time.perf_counter()
    for _ in range(reps):
        handeye.solve_axxb(a, b, method="zhang_closed_form")
    out = {"previous_to_new": np.linalg.norm(previous - x_new),
           "previous_deg_mm": handeye.transform_difference(previous, x_new),
           "closed_form_seconds": (time.perf_counter() - t0) / reps}
    for key, _, solver, start in SOLVERS:
        if keys is not None and key not in keys:
            continue
        try:
            r = run_solver(a, b, solver, start, previous, reps)
        except handeye.HandEyeError:
            out[key] = None
            continue
        r["err"] = np.linalg.norm(r["x"] - x_new)
        r["deg_mm"] = handeye.transform_difference(r["x"], x_new)
        out[key] = r
    return out


def simulate(trials: int, seed: int, label: str, reps: int, keys=None, **kw) -> dict:
    """Per solver key: arrays over trials (NaN where it failed), plus the warm start's distance."""
    rec = {k: {f: [] for f in ("own", "settled", "seconds", "err", "deg", "mm", "ok", "vs_warm")}
           for k, *_ in SOLVERS if keys is None or k in keys}
    rec["previous_to_new"], rec["previous_deg_mm"], rec["closed_form_seconds"] = [], [], []
    for t in progress(range(trials), label=f"seed000_recalibration: {label}"):
        out = trial(np.random.default_rng([seed, t]), reps=reps, keys=keys, **kw)
        rec["previous_to_new"].append(out["previous_to_new"])
        rec["previous_deg_mm"].append(out["previous_deg_mm"])
        rec["closed_form_seconds"].append(out["closed_form_seconds"])
        for key in rec:
            if key in ("previous_to_new", "previous_deg_mm", "closed_form_seconds"):
                continue
            r, res = rec[key], out[key]
            if res is None:
                for f in r:
                    r[f].append(np.nan if f != "ok" else False)
                continue
            for f in ("own", "settled", "seconds", "err"):
                r[f].append(res[f])
            r["deg"].append(res["deg_mm"][0])
            r["mm"].append(res["deg_mm"][1])
            r["ok"].append(res["ok"])
            warm = out.get(key.rsplit("_", 1)[0] + "_warm")
            r["vs_warm"].append(np.linalg.norm(res["x"] - warm["x"]) if warm is not None else np.nan)
    for key in rec:
        rec[key] = np.array(rec[key], dtype=float) if not isinstance(rec[key], dict) else \
            {f: np.array(v, dtype=bool if f == "ok" else float) for f, v in rec[key].items()}
    rec["trials"] = trials
    return rec


def med(v: np.ndarray, digits: int = 0) -> str:
    v = v[np.isfinite(v)]
    if not len(v):
        return "—"
    return f"{np.median(v):g}" if digits == 0 else f"{np.median(v):.{digits}f}"  # counts: 3.5 stays 3.5


def main_table(rec: dict) -> str:
    t = rec["trials"]
    lines = ["| solver | start | steps to converge, median (p90) | paper's steps | own stopping rule, median (p90) | "
             "time per calibration, median | final ||X - X_hat||, median (mean) | rotation / translation error, "
             "median | failed |", "|---|---|---:|---|---:|---:|---|---|---:|"]
    for key, label, solver, start in SOLVERS:
        r = rec[key]
        ok = np.isfinite(r["err"])
        fail = int((~ok).sum())
        bad = int((ok & ~r["ok"]).sum())
        p90 = {f: np.percentile(r[f][ok], 90, method="higher") if ok.any() else np.nan for f in ("settled", "own")}
        lines.append(
            f"| {label} | {START_WORDS[start]} | {med(r['settled'])} ({p90['settled']:g}) | "
            f"{PAPER_STEPS[solver] if start == 'warm' else '—'} | {med(r['own'])} ({p90['own']:g}) | "
            f"{duration(np.nanmedian(r['seconds']))} | {med(r['err'], 4)} ({np.nanmean(r['err']):.4f}) | "
            f"{med(r['deg'], 3)} deg / {med(r['mm'], 2)} mm | "
            f"{fail} / {t}" + (f" (+{bad} SLSQP failure flags)" if bad else "") + " |")
    return "\n".join(lines)


def ratio_table(rec: dict) -> str:
    lines = ["| ratio | steps to converge | own stopping rule | time per calibration | final error |",
             "|---|---:|---:|---:|---:|"]
    for label, w, c in RATIOS:
        cells = [np.nanmedian(rec[w][f]) / np.nanmedian(rec[c][f]) for f in ("settled", "own", "seconds", "err")]
        lines.append(f"| {label} | " + " | ".join(f"{v:.2f}" for v in cells) + " |")
    return "\n".join(lines)


SENS_KEYS = ("zhang_warm", "zhang_default", "sqp_matrix_warm", "sqp_matrix_identity")
MAIN_LABEL = f"{SHIFT_MM:g} mm, {SHIFT_DEG:g} deg (main run)"
# (label, trial keyword arguments) of the sensitivity rows; the main run is the one without arguments.
SENSITIVITY = [
    ("2 mm, 0 deg", {"shift_mm": 2.0, "shift_deg": 0.0}),
    (MAIN_LABEL, {}),
    ("10 mm, 2 deg", {"shift_mm": 10.0, "shift_deg": 2.0}),
    ("50 mm, 10 deg", {"shift_mm": 50.0, "shift_deg": 10.0}),
    (f"{SHIFT_MM:g} mm, {SHIFT_DEG:g} deg, previous X exact", {"exact_previous": True}),
    (f"{SHIFT_MM:g} mm, {SHIFT_DEG:g} deg, noise x 0.1", {"noise": 0.1}),
]


def sensitivity_table(rows: list) -> str:
    lines = ["| move of X | trials | warm start off the new X, median | zhang warm | zhang default | "
             "SQP (5)-(7) warm | SQP (5)-(7) identity | final error, zhang warm, median |",
             "|---|---:|---|---:|---:|---:|---:|---|"]
    for label, rec in rows:
        d = rec["previous_deg_mm"]
        cells = [f"{med(rec[k]['settled'])} / {med(rec[k]['own'])}" for k in SENS_KEYS]
        zw = rec["zhang_warm"]
        lines.append(f"| {label} | {rec['trials']} | {np.median(rec['previous_to_new']):.4f} "
                     f"({np.median(d[:, 0]):.2f} deg, {np.median(d[:, 1]):.1f} mm) | " + " | ".join(cells)
                     + f" | {med(zw['err'], 4)} ({med(zw['deg'], 3)} deg, {med(zw['mm'], 2)} mm) |")
    return "\n".join(lines)


def summary(rec: dict, rows: list) -> str:
    zw, zd, zi, mw, mi = (rec[k] for k in ("zhang_warm", "zhang_default", "zhang_identity", "sqp_matrix_warm",
                                           "sqp_matrix_identity"))
    dw, di = rec["sqp_dq_warm"], rec["sqp_dq_identity"]
    same_z = np.nanmax(np.concatenate([zd["vs_warm"], zi["vs_warm"]]))
    same_s = np.nanmedian(np.concatenate([mi["vs_warm"], di["vs_warm"]]))
    t_ratio = np.nanmedian(mw["seconds"]) / np.nanmedian(zw["seconds"])
    by = dict(rows)
    big, exact, quiet = by["50 mm, 10 deg"], by[SENSITIVITY[4][0]], by[SENSITIVITY[5][0]]
    d = rec["previous_deg_mm"]
    text = [
        f"*Steps.* Warm-started, handeye zhang settles (within {SETTLED:g} of its final X) after a median "
        f"{med(zw['settled'])} iterations, against the paper's \"two to three\"; from its default start it takes "
        f"{med(zd['settled'])} and from the identity {med(zi['settled'])}. Its own stopping rule (change <= 1e-10) "
        f"stops it after {med(zw['own'])} iterations warm and {med(zd['own'])} cold (median), a median saving "
        f"per trial of {np.nanmedian(zd['own'] - zw['own']):g}: the iteration is a power iteration (eqs. 32-33) "
        "whose rate is set by the data, not by the start, so a close start saves only the first iterations. The "
        f"warm-started SQP on (5)-(7) settles after {med(mw['settled'])} (SLSQP's own count {med(mw['own'])}), "
        f"against the paper's \"almost 15\", and from the identity after {med(mi['settled'])} ({med(mi['own'])}); "
        f"the dual-quaternion SQP after {med(dw['settled'])} warm and {med(di['settled'])} cold. The paper's "
        "ordering (the two-step method converges in fewer steps than the optimisation) "
        + ("holds" if np.nanmedian(zw["settled"]) < np.nanmedian(mw["settled"]) else "does not hold")
        + f"; the counts differ from the paper's by {np.nanmedian(zw['settled']) - 3:+g} (handeye zhang against "
        f"the upper end of \"two to three\") and {np.nanmedian(mw['settled']) - 15:+g} (SQP against 15).",
        f"*Time.* A warm re-calibration takes {duration(np.nanmedian(zw['seconds']))} with handeye zhang and "
        f"{duration(np.nanmedian(mw['seconds']))} with the warm SQP on (5)-(7) ({t_ratio:.0f}x). A call of "
        f"zhang_closed_form, which does not iterate, takes {duration(np.nanmedian(rec['closed_form_seconds']))} "
        "on the same motions: handeye's time is mostly the call itself (input checks, conversions), so the warm "
        "start hardly changes it, while the SQP's time follows its iteration count.",
        f"*The warm start is not a few millimetres off.* With the paper's noise, 5 motions determine X only to a "
        f"median {med(zw['deg'], 2)} deg and {med(zw['mm'], 1)} mm, so the previous answer is "
        f"{np.median(d[:, 0]):.2f} deg and {np.median(d[:, 1]):.1f} mm (median) from the moved X, mostly its own "
        f"error and not the {SHIFT_MM:g} mm move, and a re-calibration from 5 motions cannot resolve a move of "
        "that size. With the previous X exact (the start then off by the move alone) handeye zhang warm settles "
        f"after {med(exact['zhang_warm']['settled'])} and the warm SQP after "
        f"{med(exact['sqp_matrix_warm']['settled'])}; with a tenth of the noise, after "
        f"{med(quiet['zhang_warm']['settled'])} and {med(quiet['sqp_matrix_warm']['settled'])}; with X moved by "
        f"50 mm and 10 deg, after {med(big['zhang_warm']['settled'])} and {med(big['sqp_matrix_warm']['settled'])}.",
        f"*Same answer.* From any start handeye zhang reaches the same X (largest difference between warm and "
        f"cold answers over the trials: {same_z:.1e}); the SQP's warm and cold answers differ by a median "
        f"{same_s:.1e}. The final error to the moved X, a median {med(zw['err'], 4)} for handeye zhang and "
        f"{med(mw['err'], 4)} for the SQP on (5)-(7), is the noise of 5 motions and does not depend on the start.",
    ]
    return "\n\n".join(text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=200,
                        help="trials of the main run (a quarter per sensitivity row)")
    parser.add_argument("--quick", action="store_true", help="20 trials, 10 per sensitivity row")
    parser.add_argument("--seed", type=int, default=2017)
    parser.add_argument("--write-docs", action="store_true", help="write the section of docs/results.md")
    args = parser.parse_args()
    trials = 20 if args.quick else args.trials
    side = max(10, trials // 4)
    started = time.perf_counter()
    rec = simulate(trials, args.seed, MAIN_LABEL, reps=20)
    rows = [(label, rec if not kw else simulate(side, args.seed + 1 + k, label, reps=1, keys=SENS_KEYS, **kw))
            for k, (label, kw) in enumerate(SENSITIVITY)]
    info = machine()
    command = "python benchmarks/seed000_recalibration.py" + (" --quick" if args.quick else f" --trials {trials}")
    d = rec["previous_deg_mm"]
    body = "\n\n".join([
        f"Measured {info['date']} on {info['cpu']} ({info['cores']} cores), Python {info['python']}, numpy "
        f"{info['numpy']}, handeye {info['handeye']}; `{command}` (seed {args.seed}), "
        f"{time.perf_counter() - started:.0f} s. The paper's DVRK re-calibration, simulated with its Table 1 "
        f"protocol: X is calibrated from 5 noisy motions (handeye zhang), then moved by {SHIFT_MM:g} mm along a "
        f"random direction and {SHIFT_DEG:g} deg about a random axis (the paper: \"a couple of millimeters\"; the "
        "rotation is assumed), 5 new noisy motions are drawn and X is re-estimated. The warm start (the previous "
        f"X) is a median {np.median(rec['previous_to_new']):.4f} (Frobenius) from the moved X "
        f"({np.median(d[:, 0]):.2f} deg, {np.median(d[:, 1]):.1f} mm). Every assumption: the docstring of "
        "`benchmarks/seed000_recalibration.py`. The paper gives step counts only (text under Fig. 8), no times.",
        f"**Re-calibration, {trials} trials** (steps to converge: iterations until every later iterate is within "
        f"{SETTLED:g} of the method's own final X, iteration 0 = the start; errors against the moved X):\n\n"
        + main_table(rec),
        "**Warm / cold** (ratio of the medians above; below 1 = the warm start is cheaper):\n\n" + ratio_table(rec),
        f"**Sensitivity** (steps to converge / own stopping rule, medians; {side} trials per row except the "
        "main one; \"previous X exact\": the warm start is the unmoved true X):\n\n" + sensitivity_table(rows),
        "**What this shows** (numbers from this run):\n\n" + summary(rec, rows),
    ])
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- seed000_recalibration:start -->",
                        "<!-- seed000_recalibration:end -->", body,
                        "Seed 000 online re-calibration: warm against cold starts", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
