"""Live calibration (handeye.Calibrator, docs/streaming.md): what an add costs over a 1000-pose
recording, how close the streamed X stays to calibrate on the same poses, and the drift check's
false-alarm and detection rates, in simulation (handeye.sim.Cell: anisotropic camera noise
0.05/0.02 deg and 0.2/1.0 mm across/along the optical axis, robot noise 0.02 deg and 0.2 mm).

1. Cost: every add of a 1000-pose eye-in-hand recording is timed; the amortised cost is the total
   over 1000. Beside it, what a user without a streaming calibrator would run: handeye.calibrate,
   and OpenCV's cv2.calibrateHandEye (TSAI; all pose pairs, as the project's speed benchmark), on all
   the poses once, and the total of re-running handeye.calibrate after every pose (integrated from
   its times at 125, 250, 500 and 1000 poses by a quadratic fit: its motions grow as N^2).
2. Accuracy: the streamed X (Update.X) against handeye.calibrate on the poses added so far, at
   checkpoints, over several recordings; result() is calibrate, exactly.
3. Drift: on unchanged rigs, the fraction of single-pose checks (and of checks of runs of 5 poses)
   that say "moved"; after a knock of 0.5 deg and 2 mm about and along random directions, how many
   single-pose checks it takes to flag it. Per rig, 30 (or 100) poses are added first. The
   confidence interval treats rigs, not checks, as the independent units.

    python benchmarks/streaming.py [--quick] [--write-docs]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import cv2
import handeye
import numpy as np
from _common import machine, replace_section
from handeye.progress import progress

ROOT = Path(__file__).resolve().parent.parent
KNOCK = (0.5, 2.0)


def cost(n: int, seed: int) -> dict:
    cell = handeye.sim.Cell(seed, "eye_in_hand")
    robot, camera = cell.record(n)
    stream = handeye.Calibrator(setup="eye_in_hand")
    times, full = [], 0
    for r, c in zip(robot, camera):
        t0 = time.perf_counter()
        u = stream.add(r, c)
        times.append(time.perf_counter() - t0)
        full += u.full_run
    t0 = time.perf_counter()
    result = stream.result()
    t_result = time.perf_counter() - t0
    sizes = [125, 250, 500, n]
    t_cal = {}
    for k in sizes:
        t0 = time.perf_counter()
        direct = handeye.calibrate(robot[:k], camera[:k], setup="eye_in_hand")
        t_cal[k] = time.perf_counter() - t0
    fit = np.polyfit(sizes, [t_cal[k] for k in sizes], 2)
    naive = float(np.sum(np.clip(np.polyval(fit, np.arange(3, n + 1)), 0, None)))
    t0 = time.perf_counter()
    cv2.calibrateHandEye(list(robot[:, :3, :3]), list(robot[:, :3, 3]), list(camera[:, :3, :3]),
                         list(camera[:, :3, 3]), method=cv2.CALIB_HAND_EYE_TSAI)
    t_cv = time.perf_counter() - t0
    return {"n": n, "total": sum(times), "max": max(times), "median": float(np.median(times)), "full": full,
            "result": t_result, "calibrate": t_cal[n], "naive": naive, "opencv": t_cv,
            "same": bool(np.array_equal(result.X, direct.X))}


def accuracy(recordings: int, checkpoints) -> dict:
    out = {k: [] for k in checkpoints}
    for seed in range(recordings):
        setup = ("eye_in_hand", "eye_to_hand")[seed % 2]
        cell = handeye.sim.Cell(100 + seed, setup)
        robot, camera = cell.record(max(checkpoints))
        stream = handeye.Calibrator(setup=setup)
        for i, (r, c) in enumerate(zip(robot, camera), 1):
            u = stream.add(r, c)
            if i in out:
                x = handeye.calibrate(robot[:i], camera[:i], setup=setup).X
                out[i].append(handeye.transform_difference(u.X, x) if u.X is not None else (np.nan, np.nan))
    return out


def drift(setup: str, rigs: int, warmup: int, checks: int, seed: int, **cell_options) -> dict:
    single, runs, first = [], [], []
    for k in range(rigs):
        cell = handeye.sim.Cell(seed + k, setup, **cell_options)
        stream = handeye.Calibrator(setup=setup)
        for r, c in zip(*cell.record(warmup)):
            stream.add(r, c)
        robot, camera = cell.record(checks)
        single.append(np.mean([stream.check(r, c).moved for r, c in zip(robot, camera)]))
        runs.append(np.mean([stream.check(robot[i:i + 5], camera[i:i + 5]).moved for i in range(0, checks - 4, 5)]))
        cell.knock(*KNOCK)
        robot, camera = cell.record(10)
        flagged = [stream.check(r, c).moved for r, c in zip(robot, camera)]
        first.append(flagged.index(True) + 1 if any(flagged) else math.inf)
    single, runs, first = np.array(single), np.array(runs), np.array(first)

    def rate(per_rig):
        m = float(per_rig.mean())
        return m, 1.96 * float(per_rig.std(ddof=1)) / math.sqrt(len(per_rig))
    return {"single": rate(single), "runs": rate(runs), "within10": float(np.mean(first <= 10)),
            "first1": float(np.mean(first <= 1)), "median_first": float(np.median(first)),
            "checks": rigs * checks}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer rigs and recordings")
    parser.add_argument("--write-docs", action="store_true")
    args = parser.parse_args()
    rigs = 60 if args.quick else 300
    recordings = 2 if args.quick else 6
    checkpoints = [25, 50, 100, 200, 400] if args.quick else [25, 50, 100, 200, 400, 1000]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        c = cost(1000, 1)
        print(f"cost: {c}", flush=True)
        acc = accuracy(recordings, checkpoints)
        configs = [("eye_in_hand", 30, {}), ("eye_to_hand", 30, {}), ("eye_in_hand", 100, {}),
                   ("eye_to_hand", 100, {}), ("eye_in_hand", 30, {"tilt_shift": 0.5})]
        drifts = []
        for i, (setup, warmup, options) in enumerate(progress(configs, label="streaming drift")):
            drifts.append(drift(setup, rigs, warmup, 20, 50_000 + 1000 * i, **options))
            print(configs[i], drifts[-1], flush=True)
    info = machine()
    amortised = c["total"] / c["n"] * 1e3
    lines = [
        f"Measured {info['date']}, handeye {info['handeye']}, OpenCV {info['opencv']}, {info['cpu']}, "
        f"{info['cores']} cores; `python benchmarks/streaming.py{' --quick' if args.quick else ''}`.",
        "",
        f"**Cost over a {c['n']}-pose recording** (eye-in-hand, one run):",
        "",
        "| | time |",
        "|---|---:|",
        f"| Calibrator.add, amortised over the {c['n']} poses | {amortised:.3f} ms |",
        f"| Calibrator.add, median | {c['median'] * 1e3:.3f} ms |",
        f"| Calibrator.add, slowest (a scheduled full run; {c['full']} in all) | {c['max'] * 1e3:.1f} ms |",
        f"| Calibrator.result() on the {c['n']} poses | {c['result'] * 1e3:.1f} ms |",
        f"| handeye.calibrate on the {c['n']} poses, once | {c['calibrate'] * 1e3:.1f} ms |",
        f"| cv2.calibrateHandEye (TSAI) on the {c['n']} poses, once | {c['opencv'] * 1e3:.1f} ms |",
        f"| handeye.calibrate after every pose, 3 to {c['n']} (estimated total) | {c['naive']:.1f} s |",
        "",
        f"Target: add at most 2 ms amortised over 1,000 poses: {'MET' if amortised <= 2.0 else 'NOT MET'} "
        f"({amortised:.3f} ms; {c['naive'] / c['total']:.0f}x less than re-calibrating after every pose). "
        f"result() equals calibrate on the same poses: {'yes' if c['same'] else 'NO'}.",
        "",
        f"**Streamed X against calibrate on the poses so far** ({recordings} recordings, both setups; "
        "largest difference):",
        "",
        "| poses | rotation deg | translation mm |",
        "|---:|---:|---:|",
    ]
    worst = (0.0, 0.0)
    for k in checkpoints:
        v = np.array(acc[k], dtype=float)
        r, t = float(np.nanmax(v[:, 0])), float(np.nanmax(v[:, 1]))
        worst = (max(worst[0], r), max(worst[1], t))
        lines.append(f"| {k} | {r:.5f} | {t:.4f} |")
    lines += ["", f"Within 0.02 deg / 0.2 mm of calibrate at every checkpoint: "
              f"{'MET' if worst[0] <= 0.02 and worst[1] <= 0.2 else 'NOT MET'}.", "",
              f"**Drift check** ({rigs} rigs per row, 20 single-pose checks and 4 checks of 5-pose runs per rig on the "
              f"unchanged rig, then a knock of {KNOCK[0]} deg / {KNOCK[1]} mm and single-pose checks of the next "
              "10 poses; rates with 95% intervals over rigs):", "",
              "| setup | poses added | camera noise | false alarms, 1 pose | false alarms, 5-pose runs | "
              "knock flagged within 10 poses | by the first pose | median poses to flag |",
              "|---|---:|---|---:|---:|---:|---:|---:|"]
    ok_fa, ok_det = True, True
    for (setup, warmup, options), d in zip(configs, drifts):
        noise = "with tilt-shift correlation 0.5 (not modelled)" if options else "as above"
        fa, fr = d["single"], d["runs"]
        if not options:
            ok_fa &= fa[0] - fa[1] <= 0.01 and fr[0] - fr[1] <= 0.01
            ok_det &= d["within10"] >= 0.99
        lines.append(f"| {setup} | {warmup} | {noise} | {100 * fa[0]:.2f}% +- {100 * fa[1]:.2f} | "
                     f"{100 * fr[0]:.2f}% +- {100 * fr[1]:.2f} | {100 * d['within10']:.1f}% | "
                     f"{100 * d['first1']:.1f}% | {d['median_first']:g} |")
    lines += ["", f"Targets: false-alarm rate at most 1% on an unchanged rig (within the 95% interval of each row): "
              f"{'MET' if ok_fa else 'NOT MET'}; "
              f"a {KNOCK[0]} deg / {KNOCK[1]} mm knock flagged within 10 poses: {'MET' if ok_det else 'NOT MET'} "
              "(rows with the modelled noise; the correlated row shows the check's behaviour when the noise model "
              "misses a correlation)."]
    body = "\n".join(lines)
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- streaming:start -->", "<!-- streaming:end -->", body,
                        "Live calibration: cost, agreement with calibrate, drift check", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
