"""Long recordings: time, peak memory and error of the default calibration from 1,000 to 100,000 frames.

Run (from the repository root, with the package importable):

    python benchmarks/long_recordings.py               # full run, about three minutes
    python benchmarks/long_recordings.py --quick       # 1,000 and 10,000 frames only
    python benchmarks/long_recordings.py --write-docs  # and replace its section of docs/results.md

Input: handeye.sim.continuous_sequence, a seeded smooth endoscope-like eye-in-hand recording (as in
benchmarks/robust_vs_peers.py) with 20% bad robot poses (3 deg / 10 mm errors at the sharpest turns),
one sequence per length (seed --seed).

What runs, each in a subprocess of its own so that its peak memory (resource.getrusage ru_maxrss) is
its own, on the same poses:
  * handeye default: handeye.calibrate(robot, camera, setup="eye_in_hand"): every pair of poses up to
    robust max_motions = 500,000 movements (1,000 frames), a sample stratified by time above
    (docs/methods.md, "Long recordings"), then RANSAC, the consensus solve and the refinement;
  * handeye every pair: the same with robust={"max_motions": None}, every N(N-1)/2 pair as before the
    sample existed; only up to --exhaustive-frames (3,000) frames, as it needs tens of GB above;
  * handeye sample of 32 partners: the same with robust={"max_motions": 32 N}, the smallest sample the
    default ever forms, where the default still forms every pair or a larger sample (up to 3,000 frames);
  * OpenCV TSAI, the fastest cv2.calibrateHandEye method, which forms every pair itself and has no
    outlier handling, up to --opencv-frames (1,000) frames.
Time is the one call (data generated and libraries imported before); peak memory is the process's
(Python, numpy and the input included) and, in brackets, what the call added to it. Errors are of X
against the true X; for the handeye rows also against the every-pair run where there is one (rotation
deg / translation mm, and the pose verdicts that differ).

Targets (issue 15): 10,000 frames under 3 s and under 1.5 GB peak; 100,000 frames under 60 s with
memory growing linearly (the call's memory per frame at 100,000 at most 1.25 times that at 30,000;
all pairs would grow it 3.3-fold).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- long_recordings:start -->", "<!-- long_recordings:end -->"
HEADING = "Long recordings"
SIZES = (1000, 3000, 10_000, 30_000, 100_000)
QUICK_SIZES = (1000, 10_000)
OUTLIERS = 0.2
DEFAULT, EVERY, SAMPLE32, OPENCV = "handeye default", "handeye every pair", "handeye sample of 32 partners", \
    "OpenCV TSAI"
TARGET_10K_S, TARGET_10K_GB, TARGET_100K_S, TARGET_LINEAR = 3.0, 1.5, 60.0, 1.25


# ---------------------------------------------------------------- one run (in a subprocess)

def child(frames: int, path: str, seed: int) -> dict:
    """Runs one calibration and returns what the parent reports (peak memory in MB)."""
    import warnings

    import handeye

    s = handeye.sim.continuous_sequence(seed, "eye_in_hand", frames=frames, outlier_fraction=OUTLIERS)
    robot, camera = s.robot_poses, s.camera_poses
    if path == OPENCV:
        import cv2

        args = ([np.ascontiguousarray(T[:3, :3]) for T in robot], [np.ascontiguousarray(T[:3, 3:4]) for T in robot],
                [np.ascontiguousarray(T[:3, :3]) for T in camera], [np.ascontiguousarray(T[:3, 3:4]) for T in camera])
        call = lambda: cv2.calibrateHandEye(*args, method=cv2.CALIB_HAND_EYE_TSAI)  # noqa: E731
    else:
        robust = {DEFAULT: None, EVERY: {"max_motions": None}, SAMPLE32: {"max_motions": 32 * frames}}[path]
        call = lambda: handeye.calibrate(robot, camera, setup="eye_in_hand", robust=robust)  # noqa: E731
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the rejected poses are reported below
        t0 = time.perf_counter()
        result = call()
        seconds = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out = {"frames": frames, "path": path, "seconds": seconds, "peak_mb": peak, "added_mb": peak - before}
    if path == OPENCV:
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = result[0], np.ravel(result[1])
        out.update(X=X.tolist(), motions=frames * (frames - 1) // 2, kept=None)
    else:
        X = result.X
        out.update(X=X.tolist(), motions=result.n_motions, partners=result.robust.partners,
                   kept="".join("1" if k else "0" for k in result.pose_inliers))
        flagged = ~result.pose_inliers
        out.update(bad_found=int(np.sum(flagged & s.outliers)), good_lost=int(np.sum(flagged & ~s.outliers)),
                   bad=int(np.sum(s.outliers)))
    out["error"] = handeye.transform_difference(X, s.X)
    return out


def run_child(frames: int, path: str, seed: int) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--child", str(frames), path, "--seed", str(seed)],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"long_recordings: {path} at {frames} frames failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------- the study

def paths_for(frames: int, args) -> list:
    paths = [DEFAULT]
    if frames <= args.exhaustive_frames:
        paths += [EVERY, SAMPLE32]
    if frames <= args.opencv_frames:
        paths.append(OPENCV)
    return paths


def measure(args) -> list:
    from handeye.progress import progress

    sizes = QUICK_SIZES if args.quick else SIZES
    jobs = [(n, p) for n in sizes for p in paths_for(n, args)]
    return [run_child(n, p, args.seed) for n, p in progress(jobs, label="long_recordings")]


def duration(s: float) -> str:
    return f"{s * 1e3:.0f} ms" if s < 1 else f"{s:.2f} s"


def report(info: dict, rows: list, args, load: tuple, seconds: float) -> str:
    import handeye

    every = {r["frames"]: r for r in rows if r["path"] == EVERY}
    lines = [
        f"Machine: {info['cpu']}, {info['cores']} cores, {info['os']}; load average before the run "
        f"{load[0]:.2f} (1 min), {load[1]:.2f} (5 min)  ",
        f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}, handeye {info['handeye']}; "
        f"{info['date']}  ",
        f"benchmarks/long_recordings.py{' --quick' if args.quick else ''}, {seconds:.0f} s. Input: "
        f"handeye.sim.continuous_sequence (eye-in-hand, seed {args.seed}, {OUTLIERS:.0%} bad robot poses), one "
        "sequence per length; each run in its own process. handeye default = calibrate(setup=\"eye_in_hand\") "
        "(every pair up to 500,000 movements, a sample stratified by time above); every pair = "
        "robust={\"max_motions\": None} (as before the sample; not run above "
        f"{args.exhaustive_frames} frames); sample of 32 partners = robust={{\"max_motions\": 32 N}}; OpenCV TSAI "
        f"= cv2.calibrateHandEye (every pair, no outlier handling; not run above {args.opencv_frames} frames). "
        "Peak memory is the process's, Python and the input included, with what the call added in brackets.",
        "",
        "| frames | method | movements | time | peak memory (MB) | X error (deg / mm) | bad poses found | "
        "good poses lost | against every pair (deg / mm, verdicts differing) |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        n, path = r["frames"], r["path"]
        found = f"{r['bad_found']} of {r['bad']}" if r.get("kept") is not None else "-"
        lost = f"{r['good_lost']}" if r.get("kept") is not None else "-"
        against = "-"
        if path not in (EVERY, OPENCV) and n in every:
            d = handeye.transform_difference(np.array(r["X"]), np.array(every[n]["X"]))
            differing = sum(a != b for a, b in zip(r["kept"], every[n]["kept"]))
            against = f"{d[0]:.2g} / {d[1]:.2g}, {differing}"
        movements = f"{r['motions']:,}" + (f" ({r['partners']} partners)" if r.get("partners") else "")
        lines.append(f"| {n:,} | {path} | {movements} | {duration(r['seconds'])} | {r['peak_mb']:.0f} "
                     f"({r['added_mb']:.0f}) | {r['error'][0]:.2g} / {r['error'][1]:.2g} | {found} | {lost} "
                     f"| {against} |")
    default = {r["frames"]: r for r in rows if r["path"] == DEFAULT}
    lines.append("")
    if 10_000 in default:
        r = default[10_000]
        ok = r["seconds"] < TARGET_10K_S and r["peak_mb"] < TARGET_10K_GB * 1024
        lines.append(f"Target \"10,000 frames under {TARGET_10K_S:.0f} s and under {TARGET_10K_GB} GB peak\": "
                     f"{duration(r['seconds'])}, {r['peak_mb'] / 1024:.2f} GB, {'MET' if ok else 'NOT MET'}.")
    if 100_000 in default and 30_000 in default:
        r, q = default[100_000], default[30_000]
        per = lambda x: x["added_mb"] * 1024 / x["frames"]  # noqa: E731  KB per frame
        ratio = per(r) / per(q)
        ok = r["seconds"] < TARGET_100K_S and ratio <= TARGET_LINEAR
        lines.append(f"Target \"100,000 frames under {TARGET_100K_S:.0f} s, memory growing linearly\": "
                     f"{duration(r['seconds'])}; the call's memory per frame {per(q):.1f} KB at 30,000 and "
                     f"{per(r):.1f} KB at 100,000 frames ({ratio:.2f}x, at most {TARGET_LINEAR}x; every pair would "
                     f"be 3.3x): {'MET' if ok else 'NOT MET'}.")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help="1,000 and 10,000 frames only")
    parser.add_argument("--seed", type=int, default=2024, help="seed of the sequences (default 2024)")
    parser.add_argument("--exhaustive-frames", type=int, default=3000,
                        help="longest recording run with every pair (default 3000; it needs 18 GB at 10,000)")
    parser.add_argument("--opencv-frames", type=int, default=1000,
                        help="longest recording given to OpenCV (default 1000; it forms every pair)")
    parser.add_argument("--write-docs", action="store_true", help="replace the marked section in docs/results.md")
    parser.add_argument("--child", nargs=2, metavar=("FRAMES", "PATH"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(int(args.child[0]), args.child[1], args.seed)))
        return 0
    load = os.getloadavg()  # other processes take cores from the runs: said beside the times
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
