"""Speed of handeye.calibrate versus cv2.calibrateHandEye, timed from Python on identical inputs.

Run (from the repository root, with the package importable):

    python benchmarks/speed_vs_opencv.py            # full run, about 1.5 minutes
    python benchmarks/speed_vs_opencv.py --quick    # about 10 seconds
    python benchmarks/speed_vs_opencv.py --write-docs --json bench.json

What is timed, for N = 5, 10, 30, 100 poses (all pairs, N(N-1)/2 motions; OpenCV also uses all pairs):
  * every project method: handeye.calibrate(robot, camera, setup="eye_in_hand", method=m, pairs="all").X
    with robot, camera the (N, 4, 4) float64 arrays (built before timing);
  * every OpenCV method (TSAI, PARK, HORAUD, ANDREFF, DANIILIDIS): cv2.calibrateHandEye(R_gripper2base,
    t_gripper2base, R_target2cam, t_target2cam, method=...) with the same poses as lists of contiguous
    3x3 / 3x1 arrays (built before timing, as a user holding those arrays would).
Note that handeye.calibrate also returns residuals and observability; OpenCV returns only R and t.

Inputs: a seeded synthetic eye-in-hand rig. X = flange_T_camera has a random rotation and a 0.1 m
translation; robot poses base_T_flange lie in a 0.5 m cube with rotations of up to 60 deg about random
axes around a tool-down orientation; camera_T_target follows from the closure
base_T_flange @ X @ camera_T_target = base_T_target and is perturbed by a rotation vector and a
translation with N(0, 1 mrad) and N(0, 1 mm) components. Before any timing every method's X must be
within 1 deg and 10 mm of the truth, else the script aborts (a fast wrong answer is not reported).

Protocol: each (N, method) case is warmed up, then its repetitions per block are chosen so one block
lasts about 20 ms. Blocks are interleaved: every round runs one block of every case, in a fresh
(seeded) random order, until the time budget is spent, so machine noise is spread over all cases.
Each block is timed with time.perf_counter_ns with the garbage collector off (as timeit does); the
reported figure is the median over blocks of the time per call, with the interquartile range.
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

import handeye

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section as _replace_section  # noqa: E402

SIZES = (5, 10, 30, 100)
OPENCV_METHODS = {
    "TSAI": cv2.CALIB_HAND_EYE_TSAI,
    "PARK": cv2.CALIB_HAND_EYE_PARK,
    "HORAUD": cv2.CALIB_HAND_EYE_HORAUD,
    "ANDREFF": cv2.CALIB_HAND_EYE_ANDREFF,
    "DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
BLOCK_NS = 20_000_000  # target duration of one measurement block
MAX_ROT_DEG, MAX_TRANS_MM = 1.0, 10.0  # sanity limits against the true X
TARGET_N, TARGET_RATIO = 10, 50.0
ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- speed_vs_opencv:start -->", "<!-- speed_vs_opencv:end -->"


# ---------------------------------------------------------------- synthetic rig

def rotvec_to_matrix(v: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(v))
    if angle < 1e-15:
        return np.eye(3)
    k = v / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def transform(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def make_rig(n: int, seed: int):
    """(base_T_flange, camera_T_target, X_true) for n poses."""
    rng = np.random.default_rng([seed, n])
    X = transform(rotvec_to_matrix(unit(rng) * rng.uniform(0, np.pi)), 0.1 * unit(rng))
    base_T_target = transform(rotvec_to_matrix(unit(rng) * 0.3), np.array([0.6, 0.0, 0.0]))
    tool_down = rotvec_to_matrix(np.array([np.pi, 0.0, 0.0]))
    robot, camera = np.empty((n, 4, 4)), np.empty((n, 4, 4))
    for i in range(n):
        R = tool_down @ rotvec_to_matrix(unit(rng) * np.radians(rng.uniform(5, 60)))
        robot[i] = transform(R, np.array([0.5, 0.0, 0.4]) + rng.uniform(-0.25, 0.25, 3))
        exact = np.linalg.inv(robot[i] @ X) @ base_T_target
        camera[i] = transform(rotvec_to_matrix(rng.normal(0, 1e-3, 3)) @ exact[:3, :3],
                              exact[:3, 3] + rng.normal(0, 1e-3, 3))
    return robot, camera, X


def make_cases(seed: int):
    """One (N, label, zero-argument callable returning a 4x4 X, X_true) per case; inputs prepared here."""
    cases = []
    for n in SIZES:
        robot, camera, X_true = make_rig(n, seed)
        for name in handeye.METHODS:
            def run(name=name, robot=robot, camera=camera):
                return handeye.calibrate(robot, camera, setup="eye_in_hand", method=name, pairs="all").X
            cases.append((n, f"handeye {name}", run, X_true))
        R_g2b = [np.ascontiguousarray(T[:3, :3]) for T in robot]
        t_g2b = [np.ascontiguousarray(T[:3, 3:4]) for T in robot]
        R_t2c = [np.ascontiguousarray(T[:3, :3]) for T in camera]
        t_t2c = [np.ascontiguousarray(T[:3, 3:4]) for T in camera]
        for name, flag in OPENCV_METHODS.items():
            def run(flag=flag, a=R_g2b, b=t_g2b, c=R_t2c, d=t_t2c):
                return cv2.calibrateHandEye(a, b, c, d, method=flag)
            cases.append((n, f"OpenCV {name}", run, X_true))
    return cases


def as_matrix(result) -> np.ndarray:
    if isinstance(result, tuple):  # OpenCV: (R, t)
        return transform(result[0], np.asarray(result[1]).ravel())
    return result


def check_sanity(cases) -> dict:
    errors, bad = {}, []
    for n, label, run, X_true in cases:
        rot_deg, trans_mm = handeye.transform_difference(as_matrix(run()), X_true)
        errors[f"{n}/{label}"] = (rot_deg, trans_mm)
        if not (rot_deg <= MAX_ROT_DEG and trans_mm <= MAX_TRANS_MM):
            bad.append(f"  N={n} {label}: {rot_deg:.4g} deg, {trans_mm:.4g} mm from the true X")
    if bad:
        sys.exit("ABORT: answers outside 1 deg / 10 mm of the truth, not timing them:\n" + "\n".join(bad))
    return errors


# ---------------------------------------------------------------- timing

def time_block(run, reps: int) -> int:
    gc.disable()
    try:
        t0 = time.perf_counter_ns()
        for _ in range(reps):
            run()
        return time.perf_counter_ns() - t0
    finally:
        gc.enable()


def choose_reps(run) -> int:
    """Warm up, then the repetitions that make one block last about BLOCK_NS."""
    time_block(run, 3)
    reps = 1
    while (elapsed := time_block(run, reps)) < BLOCK_NS // 4:
        reps *= 2
    return max(1, round(reps * BLOCK_NS / elapsed))


def measure(cases, budget_s: float, seed: int, min_rounds: int = 5):
    reps = [choose_reps(run) for _, _, run, _ in cases]
    per_call = [[] for _ in cases]
    rng = np.random.default_rng(seed)
    t_end = time.perf_counter() + budget_s
    rounds = 0
    while rounds < min_rounds or time.perf_counter() < t_end:
        for k in rng.permutation(len(cases)):
            per_call[k].append(time_block(cases[k][2], reps[k]) / reps[k] / 1000.0)  # µs
        rounds += 1
    return reps, per_call, rounds


# ---------------------------------------------------------------- report

def report(info: dict, labels, stats, rounds: int, quick: bool):
    """Markdown text and the ratio at TARGET_N (OpenCV fastest / handeye daniilidis)."""
    ocv = [label for label in labels if label.startswith("OpenCV")]
    lines = [
        f"Machine: {info['cpu']}, {info['cores']} cores, {info['os']}  ",
        f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}, "
        f"handeye {info['handeye']}; {info['date']}  ",
        f"Median µs per call (interquartile range) over {rounds} interleaved blocks of ~20 ms each"
        f"{' (--quick)' if quick else ''}; all pairs, eye-in-hand, seeded synthetic rig.",
        "",
        "| N | motions | " + " | ".join(labels)
        + " | OpenCV fastest / handeye daniilidis | OpenCV Daniilidis / handeye daniilidis |",
        "|---:|---:|" + "---:|" * (len(labels) + 2),
    ]
    target_ratio = None
    for n in SIZES:
        med = {label: stats[(n, label)][0] for label in labels}
        cells = [f"{med[label]:.1f} ({stats[(n, label)][1]:.1f})" for label in labels]
        fastest = min(ocv, key=med.get)
        ratio = med[fastest] / med["handeye daniilidis"]
        ratio_dq = med["OpenCV DANIILIDIS"] / med["handeye daniilidis"]
        if n == TARGET_N:
            target_ratio = (ratio, fastest)
        lines.append(f"| {n} | {n * (n - 1) // 2} | " + " | ".join(cells)
                     + f" | {ratio:.1f}x ({fastest.split()[1]}) | {ratio_dq:.1f}x |")
    ratio, fastest = target_ratio
    met = "MET" if ratio >= TARGET_RATIO else "NOT MET"
    lines += ["", f"Target \"handeye daniilidis at least {TARGET_RATIO:g}x faster than OpenCV's fastest method "
                  f"at N = {TARGET_N}\": {met} (measured {ratio:.1f}x against {fastest})."]
    return "\n".join(lines), ratio


def replace_section(path: Path, body: str, create: bool) -> bool:
    """Put body between the markers of path; create the file if allowed. False if not done."""
    return _replace_section(path, START, END, body, "Speed versus OpenCV", create)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help="about 10 s instead of 1-2 min")
    parser.add_argument("--write-docs", action="store_true",
                        help="replace the marked section in docs/results.md and README.md")
    parser.add_argument("--json", metavar="PATH", help="dump the raw numbers to PATH")
    parser.add_argument("--seed", type=int, default=2024, help="seed of the synthetic rig (default 2024)")
    args = parser.parse_args(argv)
    if "daniilidis" not in handeye.METHODS:
        sys.exit("ABORT: handeye.METHODS has no 'daniilidis'")

    cases = make_cases(args.seed)
    errors = check_sanity(cases)
    reps, per_call, rounds = measure(cases, 8.0 if args.quick else 80.0, args.seed)
    stats = {}
    for (n, label, _, _), samples in zip(cases, per_call):
        q25, q50, q75 = np.percentile(samples, [25, 50, 75])
        stats[(n, label)] = (float(q50), float(q75 - q25))
    labels = list(dict.fromkeys(label for _, label, _, _ in cases))
    info = machine()
    text, ratio = report(info, labels, stats, rounds, args.quick)
    print(text)

    if args.json:
        raw = {
            "machine": info, "seed": args.seed, "quick": args.quick, "rounds": rounds,
            "block_target_ns": BLOCK_NS, f"ratio_opencv_fastest_over_handeye_daniilidis_at_N{TARGET_N}": ratio,
            "cases": [{"n": n, "motions": n * (n - 1) // 2, "method": label, "reps_per_block": r,
                       "median_us": stats[(n, label)][0], "iqr_us": stats[(n, label)][1],
                       "error_deg_mm": errors[f"{n}/{label}"], "per_call_us": samples}
                      for (n, label, _, _), r, samples in zip(cases, reps, per_call)],
        }
        Path(args.json).write_text(json.dumps(raw, indent=1), encoding="utf-8")
        print(f"\nRaw numbers written to {args.json}")
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", text, create=True)
        print(f"\nUpdated {ROOT / 'docs' / 'results.md'}")
        if replace_section(ROOT / "README.md", text, create=False):
            print(f"Updated {ROOT / 'README.md'}")
        else:
            print(f"Notice: README.md has no {START} ... {END} markers; left unchanged.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
