"""Robust calibration (handeye method="robust") against OpenCV and KinHEC on identical inputs.

Run (from the repository root, with the package importable):

    python benchmarks/robust_vs_peers.py               # full run, about 8 minutes
    python benchmarks/robust_vs_peers.py --quick       # smoke run, well under a minute
    python benchmarks/robust_vs_peers.py --write-docs  # and replace its section of docs/results.md

Input: handeye.sim.continuous_sequence, a seeded smooth endoscope-like eye-in-hand recording whose
robot poses at the sharpest turns of the path carry 3 deg / 10 mm errors (the outliers; seed 001,
Schmidt et al. 2003), with camera noise N(0, 0.5 mrad) / N(0, 0.5 mm) and robot noise
N(0, 0.2 mrad) / N(0, 0.2 mm) per axis.

What runs, all on the same poses of one sequence:
  * handeye robust: handeye.calibrate(robot, camera, setup="eye_in_hand", method="robust")
    (pre-selection, movement-pair selection, RANSAC, final daniilidis solve), all poses given;
  * handeye daniilidis: the plain solver on all N(N-1)/2 motions (pairs="all"), no outlier handling;
  * OpenCV TSAI and DANIILIDIS: cv2.calibrateHandEye(R_gripper2base, t_gripper2base, R_target2cam,
    t_target2cam) with gripper2base = base_T_flange and target2cam = camera_T_target, returning
    cam2gripper = flange_T_camera (OpenCV forms all pairs itself and has no outlier handling);
  * KinHEC: kinhec.solvers.ransac_axxb(A, B, rng) with its defaults (park_martin on 3 motions,
    200 iterations, inliers within 1 deg and 10 mm, Huber refinement) and a seeded
    np.random.default_rng, on motions A_ij = inv(base_T_flange_i) base_T_flange_j,
    B_ij = camera_T_target_i inv(camera_T_target_j) (A X = X B in metres). Its refinement runs in
    Python per motion (about 3 ms per 1000 motions per function evaluation), so all pairs take
    seconds to tens of seconds at 100 frames and are out of reach at 1000: KinHEC gets a seeded
    random subset of 500 pairs i < j (200 in --quick) at both sizes; at 100 frames the timing table
    also has KinHEC on all pairs (full run only).
Inputs of each library (OpenCV's lists of 3x3/3x1 arrays, KinHEC's motions) are built before
timing; handeye and OpenCV form their motions inside the timed call.

Before measuring, every method must recover X within 1e-6 deg and 1e-6 mm on a noise-free,
outlier-free sequence, else the script aborts (this also settles KinHEC's motion convention).

Timing: each method's best time over up to MAX_REPEATS calls (fewer once TIME_BUDGET_S is spent;
the count is shown), garbage collector off, on 100 and 1000 frames with 20% outliers; ratios are
peer time / handeye robust time. Targets: handeye robust under 20 ms at 100 frames, under 1 s at
1000 frames.

Accuracy: for 0%, 20%, 40%, 50% and 60% outlier poses, TRIALS sequences (seeds seed + trial; the same seeds
for every fraction, so only the outliers differ), median and 90th percentile of the rotation (deg)
and translation (mm) error of X against the true X; ratio of every median to handeye robust's at the
same fraction; handeye robust's median at 40% and at 50% over its median at 0% (target at most 1.5x);
handeye robust's answers whose true error lies outside the 3-sigma region of the covariance it reports
(target at 60%: none); and the poses handeye robust flagged (~cal.pose_inliers) against the simulated
outliers.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

import cv2
import handeye
import kinhec
import numpy as np
from handeye.progress import Progress, progress
from kinhec.solvers import ransac_axxb
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section  # noqa: E402

SIZES = (100, 1000)
FRACTIONS = (0.0, 0.2, 0.4, 0.5, 0.6)
TIMING_FRACTION = 0.2
TRIALS = {100: 20, 1000: 3}  # accuracy trials per outlier fraction (full run)
QUICK_TRIALS = {100: 5, 1000: 0}
MAX_REPEATS, TIME_BUDGET_S = 20, 3.0
QUICK_MAX_REPEATS, QUICK_TIME_BUDGET_S = 5, 0.5
KINHEC_PAIRS, QUICK_KINHEC_PAIRS = 500, 200  # random pairs for KinHEC (its Python refinement is slow)
TARGET_MS = {100: 20.0, 1000: 1000.0}
TARGET_OUTLIER_RATIO = 1.5  # handeye robust median at 40% and at 50% / at 0%
RATIO_FRACTIONS = (0.4, 0.5)
CHI2_3SIGMA = float(chi2.ppf(chi2.cdf(9.0, 1), 6))  # 6-dof region with the probability of |z| <= 3 (20.06)
EXACT_DEG, EXACT_MM = 1e-6, 1e-6
ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- robust_vs_peers:start -->", "<!-- robust_vs_peers:end -->"
HEADING = "Robust calibration against OpenCV and KinHEC"

ROBUST, PLAIN = "handeye robust", "handeye daniilidis"
#: handeye's default given only the poses that are truly good: what perfect outlier handling achieves.
ORACLE = "handeye robust on the good poses only (oracle)"
OPENCV = {"OpenCV TSAI": cv2.CALIB_HAND_EYE_TSAI, "OpenCV DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS}
KINHEC = "KinHEC ransac_axxb ({} random pairs)"  # .format(pairs)
KINHEC_ALL = "KinHEC ransac_axxb (all pairs)"


def methods(pairs: int) -> tuple:
    """The accuracy rows."""
    return (ROBUST, ORACLE, PLAIN, *OPENCV, KINHEC.format(pairs))


# ---------------------------------------------------------------- inputs of each library

def sequence(seed: int, frames: int, outlier_fraction: float, noise: bool = True):
    kwargs = {} if noise else {"camera_noise_deg_mm": (0.0, 0.0), "robot_noise_deg_mm": (0.0, 0.0)}
    return handeye.sim.continuous_sequence(seed, "eye_in_hand", frames=frames,
                                           outlier_fraction=outlier_fraction, **kwargs)


def transform(R, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T


def split(poses):
    """Lists of contiguous 3x3 rotations and 3x1 translations, as OpenCV takes them."""
    return ([np.ascontiguousarray(T[:3, :3]) for T in poses],
            [np.ascontiguousarray(T[:3, 3:4]) for T in poses])


def kinhec_motions(robot, camera, rng, cap):
    """KinHEC's (A, B) for pairs i < j: all of them, or a seeded random subset of cap pairs."""
    i, j = np.triu_indices(len(robot), 1)
    if cap is not None and len(i) > cap:
        keep = np.sort(rng.choice(len(i), size=cap, replace=False))
        i, j = i[keep], j[keep]
    A = np.linalg.inv(robot[i]) @ robot[j]  # flange_i -> flange_j
    B = camera[i] @ np.linalg.inv(camera[j])  # camera_i -> camera_j, so A X = X B
    return A, B


def runners(robot, camera, seed: int, pairs: int, with_all_pairs: bool = False):
    """{label: zero-argument callable returning X = flange_T_camera}; every input built here."""
    g2b, t2c = split(robot), split(camera)
    motions = kinhec_motions(robot, camera, np.random.default_rng([seed, 1]), pairs)
    out = {
        ROBUST: lambda: handeye.calibrate(robot, camera, setup="eye_in_hand", method="robust"),
        PLAIN: lambda: handeye.calibrate(robot, camera, setup="eye_in_hand", method="daniilidis",
                                         pairs="all"),
    }
    for label, flag in OPENCV.items():
        out[label] = lambda flag=flag: transform(*cv2.calibrateHandEye(*g2b, *t2c, method=flag))
    # KinHEC's RANSAC gets a fresh generator with the same seed on every call, so repeats are identical
    out[KINHEC.format(pairs)] = lambda: ransac_axxb(*motions, np.random.default_rng([seed, 2]))[0]
    if with_all_pairs:
        everything = kinhec_motions(robot, camera, None, None)
        out[KINHEC_ALL] = lambda: ransac_axxb(*everything, np.random.default_rng([seed, 2]))[0]
    return out


def as_x(result) -> np.ndarray:
    return result.X if isinstance(result, handeye.Calibration) else result


def error(X_est, X_true):
    """(rotation deg, translation mm) against the truth; NaN for a non-finite result."""
    X_est = np.asarray(X_est, dtype=float)
    if X_est.shape != (4, 4) or not np.all(np.isfinite(X_est)):
        return np.nan, np.nan
    return handeye.transform_difference(X_est, X_true)


def outside_3_sigma(cal, X_true) -> bool:
    """Whether the true error lies outside the 3-sigma region of cal's 6x6 covariance (rotation vector of
    R_est^T R_true, then t_true - t_est; docs/methods.md, refinement): e^T C^-1 e > CHI2_3SIGMA."""
    C = cal.covariance
    if C is None:
        return True
    X_est = cal.X
    e = np.concatenate([Rotation.from_matrix(X_est[:3, :3].T @ X_true[:3, :3]).as_rotvec(),
                        X_true[:3, 3] - X_est[:3, 3]])
    lam, U = np.linalg.eigh(C)
    proj = U.T @ e
    if np.any(lam <= 1e-12 * max(lam.max(), 0.0)):
        return True
    return float(np.sum(proj**2 / lam)) > CHI2_3SIGMA


def check_exact(seed: int, pairs: int) -> list:
    """Every method recovers X on noise-free, outlier-free data (so KinHEC's motions are the right way
    round); returns the report lines, aborts otherwise."""
    seq = sequence(seed, 100, 0.0, noise=False)
    lines, bad = [], []
    for label, run in runners(seq.robot_poses, seq.camera_poses, seed, pairs).items():
        try:
            rot, trans = error(as_x(run()), seq.X)
        except Exception as exc:  # noqa: BLE001 -- any failure aborts
            rot, trans = np.inf, np.inf
            print(f"{label}: {type(exc).__name__}: {exc}")
        line = f"exact data (100 frames): {label}: {rot:.1e} deg, {trans:.1e} mm"
        lines.append(line)
        if not (rot <= EXACT_DEG and trans <= EXACT_MM):
            bad.append("  " + line)
    if bad:
        sys.exit(f"ABORT: not within {EXACT_DEG:g} deg / {EXACT_MM:g} mm of the truth on noise-free "
                 "data; a convention is mapped wrongly:\n" + "\n".join(bad))
    return lines


# ---------------------------------------------------------------- timing

def best_ms(run, max_repeats: int, budget_s: float):
    """(best ms, calls): up to max_repeats calls, stopping early once budget_s is spent."""
    times, start = [], time.perf_counter()
    while len(times) < max_repeats and (not times or time.perf_counter() - start < budget_s):
        gc.disable()
        try:
            t0 = time.perf_counter()
            run()
            times.append(1000.0 * (time.perf_counter() - t0))
        finally:
            gc.enable()
    return min(times), len(times)


def measure_speed(args):
    """{(frames, label): (best ms, calls)}; labels missing from a size were not run."""
    repeats = QUICK_MAX_REPEATS if args.quick else MAX_REPEATS
    budget = QUICK_TIME_BUDGET_S if args.quick else TIME_BUDGET_S
    found = {}
    for n in SIZES:
        seq = sequence(args.seed, n, TIMING_FRACTION)
        timed = runners(seq.robot_poses, seq.camera_poses, args.seed, args.kinhec_pairs,
                        with_all_pairs=(n == 100 and not args.quick))
        for label, run in progress(timed.items(), label=f"robust_vs_peers: timing {n} frames"):
            if n == 1000 and args.quick and label in OPENCV:
                continue  # about 10 s per call at 1000 frames: not in a smoke run
            found[(n, label)] = best_ms(run, repeats, budget)
            print(f"  timed {n} frames {label}: {found[(n, label)][0]:.1f} ms", flush=True)
    return found


# ---------------------------------------------------------------- accuracy

def measure_accuracy(args):
    """({(frames, fraction, label): (trials, 2) errors}, {(frames, fraction): flag counts})."""
    trials = QUICK_TRIALS if args.quick else TRIALS
    errors, flags = {}, {}
    bar = Progress(sum(trials[n] for n in SIZES) * len(FRACTIONS), "robust_vs_peers: accuracy trials")
    for n in SIZES:
        for fraction in FRACTIONS:
            if trials[n] == 0:
                continue
            per_label = {label: np.full((trials[n], 2), np.nan) for label in methods(args.kinhec_pairs)}
            counts = np.zeros(6, dtype=int)  # bad flagged, bad, good flagged, good, outside 3 sigma, answered
            for trial in range(trials[n]):
                seed = args.seed + trial
                seq = sequence(seed, n, fraction)
                for label, run in runners(seq.robot_poses, seq.camera_poses, seed, args.kinhec_pairs).items():
                    try:
                        result = run()
                    except Exception:  # noqa: BLE001 -- a failure is counted, whatever it is
                        continue
                    per_label[label][trial] = error(as_x(result), seq.X)
                    if label == ROBUST:
                        flagged = ~np.asarray(result.pose_inliers, dtype=bool)
                        counts += [np.sum(flagged & seq.outliers), np.sum(seq.outliers),
                                   np.sum(flagged & ~seq.outliers), np.sum(~seq.outliers),
                                   outside_3_sigma(result, seq.X), 1]
                good = ~np.asarray(seq.outliers, dtype=bool)
                try:
                    oracle = handeye.calibrate(seq.robot_poses[good], seq.camera_poses[good], setup="eye_in_hand")
                    per_label[ORACLE][trial] = error(oracle.X, seq.X)
                except Exception:  # noqa: BLE001 -- a failure is counted, whatever it is
                    pass
                bar.update()
            for label, samples in per_label.items():
                errors[(n, fraction, label)] = samples
            flags[(n, fraction)] = counts
            print(f"  accuracy {n} frames, {fraction:.0%} outliers: {trials[n]} trials done", flush=True)
    bar.close()
    return errors, flags


def stats(samples: np.ndarray):
    """(failures, rot median, rot p90, trans median, trans p90) over the trials that did not fail."""
    ok = samples[~np.isnan(samples).any(axis=1)]
    if len(ok) == 0:
        return len(samples), np.nan, np.nan, np.nan, np.nan
    (r50, t50), (r90, t90) = np.percentile(ok, [50, 90], axis=0)
    return len(samples) - len(ok), r50, r90, t50, t90


# ---------------------------------------------------------------- report

def ratio_cell(r: float) -> str:
    return "-" if not np.isfinite(r) else f"{r:.1f}x" if r >= 1 else f"{r:.2f}x"


def time_cell(ms: float) -> str:
    return f"{ms:.1f} ms" if ms < 1000 else f"{ms / 1000:.2f} s"


def speed_lines(speed, args) -> list:
    labels = [ROBUST, PLAIN, *OPENCV, KINHEC_ALL, KINHEC.format(args.kinhec_pairs)]
    sizes = " | ".join(f"{n} frames ({n * (n - 1) // 2} motions)" for n in SIZES)
    lines = [
        f"Best time per call (calls made) on one sequence with {TIMING_FRACTION:.0%} outlier poses, seed "
        f"{args.seed}; peer / handeye robust in brackets (above 1: handeye robust is faster). "
        f"KinHEC gets {args.kinhec_pairs} seeded random pairs, or all pairs where it says so; "
        "\"not run\": too slow for this run.",
        "",
        "| method | " + sizes + " |",
        "|---|" + "---:|" * len(SIZES),
    ]
    for label in labels:
        cells = []
        for n in SIZES:
            if (n, label) not in speed:
                cells.append("not run")
                continue
            ms, calls = speed[(n, label)]
            cell = f"{time_cell(ms)} ({calls})"
            if label != ROBUST:
                cell += f" [{ratio_cell(ms / speed[(n, ROBUST)][0])}]"
            cells.append(cell)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    met = [f"{time_cell(TARGET_MS[n])} at {n} frames: {time_cell(speed[(n, ROBUST)][0])}, "
           f"{'MET' if speed[(n, ROBUST)][0] < TARGET_MS[n] else 'NOT MET'}" for n in SIZES]
    lines += ["", "Targets for handeye robust, under " + "; under ".join(met) + "."]
    return lines


def accuracy_lines(errors, flags, args) -> list:
    trials = QUICK_TRIALS if args.quick else TRIALS
    lines = []
    for n in SIZES:
        if trials[n] == 0:
            lines += ["", f"{n} frames: accuracy not run (--quick)."]
            continue
        lines += [
            "",
            f"{n} frames, {trials[n]} sequences per outlier fraction (seeds {args.seed} to "
            f"{args.seed + trials[n] - 1}); errors of X against the truth; [median / handeye robust's "
            "median at the same fraction]:",
            "",
            "| outliers | method | rotation median (deg) | rotation p90 (deg) | translation median (mm) "
            "| translation p90 (mm) | failures |",
            "|---:|---|---:|---:|---:|---:|---:|",
        ]
        for fraction in FRACTIONS:
            ours = stats(errors[(n, fraction, ROBUST)])
            for label in methods(args.kinhec_pairs):
                fails, r50, r90, t50, t90 = stats(errors[(n, fraction, label)])
                r_cell, t_cell = f"{r50:.4g}", f"{t50:.4g}"
                if label != ROBUST:
                    r_cell += f" [{ratio_cell(r50 / ours[1])}]"
                    t_cell += f" [{ratio_cell(t50 / ours[3])}]"
                lines.append(f"| {fraction:.0%} | {label} | {r_cell} | {r90:.4g} | {t_cell} | {t90:.4g} "
                             f"| {fails} |")
        zero = stats(errors[(n, 0.0, ROBUST)])
        for fraction in RATIO_FRACTIONS:
            worst, oracle = stats(errors[(n, fraction, ROBUST)]), stats(errors[(n, fraction, ORACLE)])
            r_ratio, t_ratio = worst[1] / zero[1], worst[3] / zero[3]
            good = r_ratio <= TARGET_OUTLIER_RATIO and t_ratio <= TARGET_OUTLIER_RATIO
            lines += ["", f"handeye robust, median at {fraction:.0%} outliers over its median at 0%: "
                      f"rotation {r_ratio:.2f}x, translation {t_ratio:.2f}x (target at most "
                      f"{TARGET_OUTLIER_RATIO}x: {'MET' if good else 'NOT MET'}). The outliers are the poses at the "
                      "sharpest turns, the most informative ones, so losing them costs accuracy whatever finds them: "
                      f"at {fraction:.0%} the robust median over the oracle's (the same default on the truly "
                      f"good poses only) is rotation {worst[1] / oracle[1]:.2f}x, translation "
                      f"{worst[3] / oracle[3]:.2f}x."]
        wrong = [f"{fraction:.0%}: {flags[(n, fraction)][4]} of {flags[(n, fraction)][5]}" for fraction in FRACTIONS]
        top = flags[(n, max(FRACTIONS))]
        lines.append(f"handeye robust, answers whose true error lies outside the 3-sigma region of the covariance it "
                     f"reports (e^T C^-1 e > {CHI2_3SIGMA:.2f}, 6 dof; confident wrong answers): " + "; ".join(wrong)
                     + f" (target at {max(FRACTIONS):.0%}: none, {'MET' if top[4] == 0 else 'NOT MET'}).")
        parts = []
        for fraction in FRACTIONS:
            hit, bad, wrong, good_poses = flags[(n, fraction)][:4]
            parts.append(f"{fraction:.0%}: {hit} of {bad} outlier poses flagged correctly, "
                         f"{wrong} of {good_poses} good poses flagged wrongly")
        lines.append("handeye robust, poses flagged (~pose_inliers) over all sequences: "
                     + "; ".join(parts) + ".")
    return lines


def report(info, speed, errors, flags, args, seconds: float) -> str:
    lines = [
        f"Machine: {info['cpu']}, {info['cores']} cores, {info['os']}  ",
        f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}, "
        f"handeye {info['handeye']}, KinHEC {kinhec.__version__}; {info['date']}  ",
        f"benchmarks/robust_vs_peers.py{' --quick' if args.quick else ''}, {seconds:.0f} s. Input: "
        "handeye.sim.continuous_sequence (eye-in-hand, smooth endoscope-like path; outliers are robot "
        "poses at the sharpest turns with 3 deg / 10 mm errors). handeye robust = calibrate(method="
        "\"robust\"); handeye daniilidis = plain solver on all pairs; OpenCV = cv2.calibrateHandEye (all "
        "pairs, no outlier handling); KinHEC = kinhec.solvers.ransac_axxb with its defaults (park_martin, "
        f"200 iterations, 1 deg / 10 mm inlier thresholds, Huber refinement) on {args.kinhec_pairs} seeded "
        "random pairs i < j (its Python refinement makes all pairs too slow). Every method recovered X "
        f"within {EXACT_DEG:g} deg / {EXACT_MM:g} mm on noise-free data first.",
        "",
        "Speed:",
        "",
        *speed_lines(speed, args),
        "",
        "Accuracy:",
        *accuracy_lines(errors, flags, args),
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--quick", action="store_true",
                        help="5 sequences at 100 frames only, fewer timing calls, no OpenCV at 1000 frames, "
                             f"{QUICK_KINHEC_PAIRS} instead of {KINHEC_PAIRS} pairs for KinHEC")
    parser.add_argument("--seed", type=int, default=2024, help="seed (default 2024)")
    parser.add_argument("--write-docs", action="store_true",
                        help="replace the marked section in docs/results.md")
    args = parser.parse_args(argv)

    args.kinhec_pairs = QUICK_KINHEC_PAIRS if args.quick else KINHEC_PAIRS

    t0 = time.perf_counter()
    exact = check_exact(args.seed, args.kinhec_pairs)
    print("\n".join(exact))
    print("timing ...")
    speed = measure_speed(args)
    print("accuracy ...")
    errors, flags = measure_accuracy(args)
    text = report(machine(), speed, errors, flags, args, time.perf_counter() - t0)
    print()
    print(text)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", START, END, text, HEADING, create=True)
        print(f"\nUpdated {ROOT / 'docs' / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
