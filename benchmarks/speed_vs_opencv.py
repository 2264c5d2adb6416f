"""Speed of handeye.calibrate versus OpenCV's hand-eye functions, timed from Python on identical inputs.

Run (from the repository root, with the package importable):

    python benchmarks/speed_vs_opencv.py            # full run, about 3 minutes
    python benchmarks/speed_vs_opencv.py --quick    # about 15 seconds
    python benchmarks/speed_vs_opencv.py --write-docs --json bench.json

What is timed, for N = 5, 10, 30, 100 poses (all pairs, N(N-1)/2 motions; OpenCV's calibrateHandEye
also uses all pairs):
  * every project method: handeye.calibrate(robot, camera, setup="eye_in_hand", method=m, pairs="all").X
    (and .Y for the robot-world methods shah and li) with robot, camera the (N, 4, 4) float64 arrays
    (built before timing);
  * every OpenCV hand-eye method (TSAI, PARK, HORAUD, ANDREFF, DANIILIDIS): cv2.calibrateHandEye(
    R_gripper2base, t_gripper2base, R_target2cam, t_target2cam, method=...), and both robot-world
    methods (SHAH, LI): cv2.calibrateRobotWorldHandEye(R_world2cam, t_world2cam, R_base2gripper,
    t_base2gripper, method=...) with world2cam = camera_T_target and base2gripper = inv(base_T_flange)
    (eye-in-hand; as in benchmarks/accuracy_vs_opencv.py), returning base2world = inv(Y) and
    gripper2cam = inv(X); the poses as lists of contiguous 3x3 / 3x1 arrays (built before timing, as a
    user holding those arrays would).
Note that handeye.calibrate also returns residuals and observability; OpenCV returns only R and t.

Inputs: a seeded synthetic eye-in-hand rig. X = flange_T_camera has a random rotation and a 0.1 m
translation; robot poses base_T_flange lie in a 0.5 m cube with rotations of up to 60 deg about random
axes around a tool-down orientation; camera_T_target follows from the closure
base_T_flange @ X @ camera_T_target = base_T_target (= Y) and is perturbed by a rotation vector and a
translation with N(0, 1 mrad) and N(0, 1 mm) components. Before any timing every method's X (and the
robot-world methods' Y) must be within 1 deg and 10 mm of the truth, else the script aborts (a fast
wrong answer is not reported).

Protocol: each (N, method) case is warmed up, then its repetitions per block are chosen so one block
lasts about 20 ms. Blocks are interleaved: every round runs one block of every case, in a fresh
(seeded) random order, until the time budget is spent, so machine noise is spread over all cases.
Each block is timed with time.perf_counter_ns with the garbage collector off (as timeit does); the
reported figure is the median over blocks of the time per call, with the interquartile range.

Report: a table of the times (one row per method, one column per N), and a table of ratios, OpenCV's
median time over handeye's, for every method both libraries have (tsai_lenz/TSAI, park_martin/PARK,
horaud_dornaika/HORAUD, andreff/ANDREFF, daniilidis/DANIILIDIS, shah/SHAH, li/LI), and of OpenCV's
fastest hand-eye method and its DANIILIDIS over handeye daniilidis, and of OpenCV's fastest over the
default (handeye robust: the robust pipeline, the refinement with its covariance, the checks); then the
target lines; then where the default's time goes, stage by stage, as the core times itself.
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import time
from pathlib import Path

import cv2
import handeye
import numpy as np
from handeye.progress import Progress

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine  # noqa: E402
from _common import replace_section as _replace_section

SIZES = (5, 10, 30, 100)
OPENCV_METHODS = {
    "TSAI": cv2.CALIB_HAND_EYE_TSAI,
    "PARK": cv2.CALIB_HAND_EYE_PARK,
    "HORAUD": cv2.CALIB_HAND_EYE_HORAUD,
    "ANDREFF": cv2.CALIB_HAND_EYE_ANDREFF,
    "DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
OPENCV_ROBOT_WORLD = {
    "SHAH": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
    "LI": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI,
}
# handeye method -> the OpenCV method of the same name
SAME_METHOD = {
    "tsai_lenz": "TSAI", "park_martin": "PARK", "horaud_dornaika": "HORAUD", "andreff": "ANDREFF",
    "daniilidis": "DANIILIDIS", "shah": "SHAH", "li": "LI",
}
ROBOT_WORLD = ("shah", "li")
BLOCK_NS = 20_000_000  # target duration of one measurement block
BUDGET_S, QUICK_BUDGET_S = 150.0, 8.0  # time budget of the interleaved rounds
MAX_ROT_DEG, MAX_TRANS_MM = 1.0, 10.0  # sanity limits against the true X
TARGET_N, TARGET_RATIO = 10, 50.0
DEFAULT_TARGETS = {10: 3.0, 100: 10.0}  # the default against OpenCV's fastest (issue 15)
PROFILE_RUNS, QUICK_PROFILE_RUNS = 300, 30  # per N, for the per-stage profile of the default
# Stages of the default as the core reports them (handeye._core._profile_calibrate), in order;
# indented ones are part of the one above.
STAGES = (("checks", 0), ("motions", 0), ("observability", 0), ("robust pipeline", 0), ("selection", 1),
          ("ransac", 1), ("final solve", 1), ("refinement", 0), ("covariance", 1), ("diagnostics", 0))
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
    """(base_T_flange, camera_T_target, X_true, Y_true = base_T_target) for n poses."""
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
    return robot, camera, X, base_T_target


def split(poses):
    """Lists of contiguous 3x3 rotations and 3x1 translations, as OpenCV takes them."""
    return ([np.ascontiguousarray(T[:3, :3]) for T in poses],
            [np.ascontiguousarray(T[:3, 3:4]) for T in poses])


def make_cases(seed: int):
    """One (N, label, zero-argument callable, X_true, Y_true) per case; inputs prepared here.

    The callable returns what the library returns; as_matrices turns it into (X, Y or None).
    """
    cases = []
    for n in SIZES:
        robot, camera, X_true, Y_true = make_rig(n, seed)
        for name in handeye.METHODS:
            if name in ROBOT_WORLD:
                def run(name=name, robot=robot, camera=camera):
                    cal = handeye.calibrate(robot, camera, setup="eye_in_hand", method=name, pairs="all")
                    return cal.X, cal.Y
            else:
                def run(name=name, robot=robot, camera=camera):
                    return handeye.calibrate(robot, camera, setup="eye_in_hand", method=name, pairs="all").X
            cases.append((n, f"handeye {name}", run, X_true, Y_true))
        g2b, t2c = split(robot), split(camera)
        b2g = split(np.array([np.linalg.inv(T) for T in robot]))  # base2gripper = inv(base_T_flange)
        for name, flag in OPENCV_METHODS.items():
            def run(flag=flag, a=g2b, c=t2c):
                return cv2.calibrateHandEye(*a, *c, method=flag)
            cases.append((n, f"OpenCV {name}", run, X_true, Y_true))
        for name, flag in OPENCV_ROBOT_WORLD.items():
            def run(flag=flag, w2c=t2c, b=b2g):  # world2cam = camera_T_target
                return cv2.calibrateRobotWorldHandEye(*w2c, *b, method=flag)
            cases.append((n, f"OpenCV {name}", run, X_true, Y_true))
    return cases


def as_matrices(result):
    """(X, Y or None) from a case's result."""
    if isinstance(result, np.ndarray):  # handeye X
        return result, None
    if len(result) == 2 and np.shape(result[0]) == (4, 4):  # handeye (X, Y)
        return result
    if len(result) == 2:  # calibrateHandEye: R_cam2gripper, t_cam2gripper
        return transform(result[0], np.asarray(result[1]).ravel()), None
    R_b2w, t_b2w, R_g2c, t_g2c = result  # calibrateRobotWorldHandEye
    return (np.linalg.inv(transform(R_g2c, np.asarray(t_g2c).ravel())),
            np.linalg.inv(transform(R_b2w, np.asarray(t_b2w).ravel())))


def check_sanity(cases) -> dict:
    errors, bad = {}, []
    for n, label, run, X_true, Y_true in cases:
        X, Y = as_matrices(run())
        found = {"X": handeye.transform_difference(X, X_true)}
        if Y is not None:
            found["Y"] = handeye.transform_difference(Y, Y_true)
        elif label.split()[1] in ROBOT_WORLD + tuple(OPENCV_ROBOT_WORLD):
            bad.append(f"  N={n} {label}: returned no Y")
        errors[f"{n}/{label}"] = found
        for which, (rot_deg, trans_mm) in found.items():
            if not (rot_deg <= MAX_ROT_DEG and trans_mm <= MAX_TRANS_MM):
                bad.append(f"  N={n} {label}: {rot_deg:.4g} deg, {trans_mm:.4g} mm from the true {which}")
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
    reps = [choose_reps(case[2]) for case in cases]
    per_call = [[] for _ in cases]
    rng = np.random.default_rng(seed)
    t_start = time.perf_counter()
    t_end = t_start + budget_s
    rounds = 0
    with Progress(max(1, round(budget_s)), "speed_vs_opencv: timing, seconds of the budget") as bar:
        while rounds < min_rounds or time.perf_counter() < t_end:
            for k in rng.permutation(len(cases)):
                per_call[k].append(time_block(cases[k][2], reps[k]) / reps[k] / 1000.0)  # µs
            rounds += 1
            bar.update(min(bar.total, int(time.perf_counter() - t_start)) - bar.done)
    return reps, per_call, rounds


# ---------------------------------------------------------------- report

def ratio_cell(r: float) -> str:
    return f"{r:.1f}x" if r >= 1 else f"{r:.2f}x"


def report(info: dict, labels, stats, rounds: int, quick: bool):
    """Markdown text and the ratio at TARGET_N (OpenCV's fastest hand-eye method / handeye daniilidis)."""
    hand_eye = [f"OpenCV {name}" for name in OPENCV_METHODS if f"OpenCV {name}" in labels]
    sizes = " | ".join(f"N = {n} ({n * (n - 1) // 2} motions)" for n in SIZES)
    lines = [
        f"Machine: {info['cpu']}, {info['cores']} cores, {info['os']}  ",
        f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}, "
        f"handeye {info['handeye']}; {info['date']}  ",
        f"Median µs per call (interquartile range) over {rounds} interleaved blocks of ~20 ms each"
        f"{' (--quick)' if quick else ''}; all pairs, eye-in-hand, seeded synthetic rig. OpenCV TSAI ... "
        "DANIILIDIS are cv2.calibrateHandEye, SHAH and LI cv2.calibrateRobotWorldHandEye.",
        "",
        "| method | " + sizes + " |",
        "|---|" + "---:|" * len(SIZES),
    ]
    for label in labels:
        lines.append(f"| {label} | " + " | ".join(f"{stats[(n, label)][0]:.1f} ({stats[(n, label)][1]:.1f})"
                                                  for n in SIZES) + " |")
    lines += [
        "",
        "Speed-up, OpenCV's median time over handeye's (above 1: handeye is faster), for the methods both "
        "have:",
        "",
        "| handeye / OpenCV | " + sizes + " |",
        "|---|" + "---:|" * len(SIZES),
    ]
    for name, ocv in SAME_METHOD.items():
        if f"handeye {name}" in labels and f"OpenCV {ocv}" in labels:
            speedups = [stats[(n, f"OpenCV {ocv}")][0] / stats[(n, f"handeye {name}")][0] for n in SIZES]
            lines.append(f"| {name} / {ocv} | " + " | ".join(ratio_cell(r) for r in speedups) + " |")
    target_ratio, cells = None, []
    for n in SIZES:
        fastest = min(hand_eye, key=lambda label: stats[(n, label)][0])
        ratio = stats[(n, fastest)][0] / stats[(n, "handeye daniilidis")][0]
        cells.append(f"{ratio_cell(ratio)} ({fastest.split()[1]})")
        if n == TARGET_N:
            target_ratio = (ratio, fastest)
    lines.append("| daniilidis / fastest of calibrateHandEye | " + " | ".join(cells) + " |")
    default_ratios = {}
    default_cells = []
    for n in SIZES:
        fastest_n = min(hand_eye, key=lambda label: stats[(n, label)][0])
        default_ratios[n] = (stats[(n, fastest_n)][0] / stats[(n, "handeye robust")][0], fastest_n)
        default_cells.append(f"{ratio_cell(default_ratios[n][0])} ({fastest_n.split()[1]})")
    lines.append("| default (robust) / fastest of calibrateHandEye | " + " | ".join(default_cells) + " |")
    ratio, fastest = target_ratio
    met = "MET" if ratio >= TARGET_RATIO else "NOT MET"
    lines += ["", f"Target \"handeye daniilidis at least {TARGET_RATIO:g}x faster than OpenCV's fastest "
                  f"method at N = {TARGET_N}\" (the fastest of cv2.calibrateHandEye's methods, which solve "
                  f"the same A X = X B): {met} (measured {ratio:.1f}x against {fastest})."]
    for n, want in DEFAULT_TARGETS.items():
        got, against = default_ratios[n]
        lines.append(f"Target \"the default (robust pipeline, refinement, covariance, checks) at least {want:g}x "
                     f"faster than OpenCV's fastest method at N = {n}\": {'MET' if got >= want else 'NOT MET'} "
                     f"(measured {ratio_cell(got)} against {against})."
                     )
    return "\n".join(lines), ratio


def profile_default(seed: int, runs: int):
    """Median µs per stage of the default at each N (the core's own clock, stage by stage), over
    `runs` calls per N, interleaved over N; "final solve" is the robust pipeline less its selection
    and RANSAC."""
    inputs = {n: make_rig(n, seed)[:2] for n in SIZES}
    samples = {n: {} for n in SIZES}
    for _ in range(runs):
        for n in SIZES:
            got = dict(handeye._core._profile_calibrate(*inputs[n], "eye_in_hand"))
            got["final solve"] = got.get("robust pipeline", 0.0) - got.get("selection", 0.0) - got.get("ransac", 0.0)
            for name, seconds in got.items():
                samples[n].setdefault(name, []).append(seconds * 1e6)
    return {n: {name: float(np.median(v)) for name, v in by.items()} for n, by in samples.items()}


def profile_report(profile, stats, runs: int) -> str:
    sizes = " | ".join(f"N = {n}" for n in SIZES)
    lines = [
        "",
        f"Where the default's time goes: median µs per stage over {runs} calls per N of the default "
        "(`handeye._core._profile_calibrate`, the core timing its own stages; indented stages are part of the "
        "one above). \"Python call\" is the default's median from the table above: the core plus reading the "
        "arrays and building the result.",
        "",
        "| stage | " + sizes + " |",
        "|---|" + "---:|" * len(SIZES),
    ]
    for name, depth in STAGES:
        label = ("&nbsp;&nbsp;" * 2 * depth) + name
        lines.append(f"| {label} | " + " | ".join(f"{profile[n].get(name, 0.0):.1f}" for n in SIZES) + " |")
    lines.append("| core total | " + " | ".join(f"{profile[n]['total']:.1f}" for n in SIZES) + " |")
    lines.append("| Python call | " + " | ".join(f"{stats[(n, 'handeye robust')][0]:.1f}" for n in SIZES) + " |")
    return "\n".join(lines)


def replace_section(path: Path, body: str, create: bool) -> bool:
    """Put body between the markers of path; create the file if allowed. False if not done."""
    return _replace_section(path, START, END, body, "Speed versus OpenCV", create)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help="about 15 s instead of about 3 min")
    parser.add_argument("--write-docs", action="store_true",
                        help="replace the marked section in docs/results.md and README.md")
    parser.add_argument("--json", metavar="PATH", help="dump the raw numbers to PATH")
    parser.add_argument("--seed", type=int, default=2024, help="seed of the synthetic rig (default 2024)")
    args = parser.parse_args(argv)
    if "daniilidis" not in handeye.METHODS:
        sys.exit("ABORT: handeye.METHODS has no 'daniilidis'")

    cases = make_cases(args.seed)
    errors = check_sanity(cases)
    reps, per_call, rounds = measure(cases, QUICK_BUDGET_S if args.quick else BUDGET_S, args.seed)
    stats = {}
    for (n, label, *_), samples in zip(cases, per_call):
        q25, q50, q75 = np.percentile(samples, [25, 50, 75])
        stats[(n, label)] = (float(q50), float(q75 - q25))
    labels = list(dict.fromkeys(label for _, label, *_ in cases))
    info = machine()
    text, ratio = report(info, labels, stats, rounds, args.quick)
    runs = QUICK_PROFILE_RUNS if args.quick else PROFILE_RUNS
    profile = profile_default(args.seed, runs)
    text += "\n" + profile_report(profile, stats, runs)
    print(text)

    if args.json:
        raw = {
            "machine": info, "seed": args.seed, "quick": args.quick, "rounds": rounds,
            "block_target_ns": BLOCK_NS, f"ratio_opencv_fastest_over_handeye_daniilidis_at_N{TARGET_N}": ratio,
            "default_profile_us": {str(n): profile[n] for n in SIZES},
            "cases": [{"n": n, "motions": n * (n - 1) // 2, "method": label, "reps_per_block": r,
                       "median_us": stats[(n, label)][0], "iqr_us": stats[(n, label)][1],
                       "error_deg_mm": errors[f"{n}/{label}"], "per_call_us": samples}
                      for (n, label, *_), r, samples in zip(cases, reps, per_call)],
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
