"""Many calibrations at once: handeye.calibrate_many against a Python loop over handeye.calibrate (and
over OpenCV's cv2.calibrateHandEye) on the same recordings.

Run (from the repository root, with the package importable):

    python benchmarks/many.py               # full run, about a minute
    python benchmarks/many.py --quick       # fewer repeats
    python benchmarks/many.py --write-docs  # and replace its section of docs/results.md

Input: B seeded recordings of N poses each (handeye.sim.continuous_sequence, eye-in-hand, 20% bad robot
poses, 15 deg steps), for two workloads: many short recordings and fewer longer ones. What runs, on the same list of
(robot, camera) pairs, each with the defaults (the robust pipeline and the refinement):
  * loop over calibrate: handeye.calibrate(r, c) for each pair, keeping the HandEyeError of a recording
    that cannot determine X (as calibrate_many does);
  * calibrate_many: handeye.calibrate_many(pairs), every core (rayon, the GIL released);
  * calibrate_many, 1 thread: handeye.calibrate_many(pairs, threads=1), the same work on one core;
  * OpenCV TSAI loop: cv2.calibrateHandEye per recording, the fastest OpenCV method (every pair, no
    outlier handling), for scale.
Before timing, calibrate_many's answers must equal the loop's (the same dicts). Timing: the median over
REPEATS rounds, the methods interleaved within each round, garbage collector off; ratios are the loop's
time over each method's (above 1: faster than the loop). The load average of the machine before the run
is printed beside the results, since other processes take cores from the parallel run.

Target (issue 15): calibrate_many at least 1.8x faster than the loop over calibrate on 2 cores.
"""

from __future__ import annotations

import argparse
import gc
import os
import resource
import sys
import time
import warnings
from pathlib import Path

import cv2
import handeye
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- many:start -->", "<!-- many:end -->"
HEADING = "Many calibrations at once"
WORKLOADS = ((400, 10), (100, 50))  # (recordings B, poses N each)
REPEATS, QUICK_REPEATS = 7, 3
TARGET = 1.8
LOOP, MANY, ONE, OPENCV = "loop over calibrate", "calibrate_many", "calibrate_many, 1 thread", "OpenCV TSAI loop"


def recordings(count: int, frames: int, seed: int) -> list:
    out = []
    for k in range(count):
        s = handeye.sim.continuous_sequence(seed + k, frames=frames, outlier_fraction=0.2, step_rotation_deg=15.0)
        out.append((s.robot_poses, s.camera_poses))
    return out


def runners(pairs: list) -> dict:
    split = [([np.ascontiguousarray(T[:3, :3]) for T in r], [np.ascontiguousarray(T[:3, 3:4]) for T in r],
              [np.ascontiguousarray(T[:3, :3]) for T in c], [np.ascontiguousarray(T[:3, 3:4]) for T in c])
             for r, c in pairs]
    return {
        LOOP: lambda: [calibrate_or_error(r, c) for r, c in pairs],
        MANY: lambda: handeye.calibrate_many(pairs, setup="eye_in_hand"),
        ONE: lambda: handeye.calibrate_many(pairs, setup="eye_in_hand", threads=1),
        OPENCV: lambda: [cv2.calibrateHandEye(*a, method=cv2.CALIB_HAND_EYE_TSAI) for a in split],
    }


def calibrate_or_error(robot, camera):
    """What a loop keeps per recording: the calibration, or the error it raised."""
    try:
        return handeye.calibrate(robot, camera, setup="eye_in_hand")
    except handeye.HandEyeError as exc:
        return exc


def check_same(pairs: list) -> None:
    """calibrate_many must give the loop's answers: the same dicts, or the same errors."""
    def comparable(x):
        return (type(x).__name__, str(x)) if isinstance(x, Exception) else x.to_dict()
    loop = [comparable(calibrate_or_error(r, c)) for r, c in pairs]
    many = [comparable(x) for x in handeye.calibrate_many(pairs, setup="eye_in_hand")]
    if loop != many:
        raise SystemExit("calibrate_many differs from a loop over calibrate")


def cpu_seconds() -> float:
    """CPU time of this process so far, all its threads, user and system."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def measure(args) -> list:
    from handeye.progress import Progress

    repeats = QUICK_REPEATS if args.quick else REPEATS
    rows = []
    with Progress(len(WORKLOADS) * repeats, "many") as bar:
        for count, frames in WORKLOADS:
            pairs = recordings(count, frames, args.seed)
            check_same(pairs)
            run = runners(pairs)
            times = {label: [] for label in run}
            cores = {label: [] for label in run}
            gc.disable()
            try:
                for _ in range(repeats):
                    for label, call in run.items():
                        c0, t0 = cpu_seconds(), time.perf_counter()
                        call()
                        wall = time.perf_counter() - t0
                        times[label].append(wall)
                        cores[label].append((cpu_seconds() - c0) / wall)
                    bar.update()
            finally:
                gc.enable()
            rows.append((count, frames, {label: float(np.median(v)) for label, v in times.items()},
                         {label: float(np.median(v)) for label, v in cores.items()}))
    return rows


def report(info: dict, rows: list, args, load: tuple, seconds: float) -> str:
    lines = [
        f"Machine: {info['cpu']}, {info['cores']} cores, {info['os']}; load average before the run "
        f"{load[0]:.2f} (1 min), {load[1]:.2f} (5 min)  ",
        f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}, handeye {info['handeye']}; "
        f"{info['date']}  ",
        f"benchmarks/many.py{' --quick' if args.quick else ''}, {seconds:.0f} s. Input: B seeded recordings of N "
        "poses (handeye.sim.continuous_sequence, eye-in-hand, 20% bad robot poses, 15 deg steps), the defaults "
        "(robust pipeline and refinement) on each. calibrate_many's answers equal the loop's (checked first). "
        f"Median wall time over {QUICK_REPEATS if args.quick else REPEATS} interleaved rounds; in brackets the "
        "loop's time over each (above 1: faster than the loop).",
        "",
        "| recordings x poses | " + " | ".join([LOOP, MANY, ONE, OPENCV]) + " |",
        "|---|---:|---:|---:|---:|",
    ]
    for count, frames, t, c in rows:
        cells = [f"{t[label] * 1e3:.0f} ms" + ("" if label == LOOP else f" [{t[LOOP] / t[label]:.2f}x]")
                 for label in (LOOP, MANY, ONE, OPENCV)]
        lines.append(f"| {count} x {frames} | " + " | ".join(cells) + " |")
        lines.append("| (cores used: CPU time / wall time) | " + " | ".join(f"{c[label]:.2f}" for label in
                                                                            (LOOP, MANY, ONE, OPENCV)) + " |")
    worst = min(t[LOOP] / t[MANY] for _, _, t, _ in rows)
    lines += ["", f"Target \"calibrate_many at least {TARGET}x faster than a loop over calibrate on "
              f"{info['cores']} cores\": {worst:.2f}x at worst, {'MET' if worst >= TARGET else 'NOT MET'}."]
    if load[0] >= info["cores"] / 2:
        lines.append(f"The machine was busy (load average {load[0]:.2f} on {info['cores']} cores): where other "
                     "sessions keep the cores busy, Linux's scheduler (autogroup) gives this process its share of "
                     "the CPU whatever its number of threads (the cores-used row), so the ratio above measures the "
                     "machine's load, not calibrate_many; run it on an idle machine.")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_REPEATS} rounds instead of {REPEATS}")
    parser.add_argument("--seed", type=int, default=2024, help="seed of the first recording (default 2024)")
    parser.add_argument("--write-docs", action="store_true", help="replace the marked section in docs/results.md")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore", handeye.WeakDataWarning)  # the same warnings either way; not timed
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)  # its refusals are printed otherwise
    load = os.getloadavg()
    t0 = time.perf_counter()
    rows = measure(args)
    text = report(machine(), rows, args, load, time.perf_counter() - t0)
    print(text)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", START, END, text, HEADING, create=True)
        print(f"\nUpdated {ROOT / 'docs' / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
