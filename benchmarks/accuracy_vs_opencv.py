"""Accuracy of handeye.calibrate versus OpenCV on OpenCV's own hand-eye test protocol, identical inputs.

Run (from the repository root, with the package importable):

    python benchmarks/accuracy_vs_opencv.py                # 1000 trials per setup
    python benchmarks/accuracy_vs_opencv.py --quick        # 100 trials
    python benchmarks/accuracy_vs_opencv.py --write-docs   # and replace its section of docs/results.md

Protocol, copied from OpenCV's modules/calib3d/test/test_calibration_hand_eye.cpp (generatePose,
simulateDataEyeInHand, simulateDataEyeToHand; read at opencv/opencv commit 33e245c5):
  * generatePose: rvec = theta * axis with axis ~ U(-1, 1)^3 NOT normalised (so the angle is
    |theta| |axis|, up to sqrt(3) times the nominal range), theta ~ U(min, max) with a random sign,
    translation components ~ U(min, max) each with a random sign, R = Rodrigues(rvec).
  * eye-in-hand: X = cam2gripper = flange_T_camera from (10..50 deg, 0.05..0.5 m); target2base =
    base_T_target from (5..85 deg, 0.5..3.5 m); 10 poses gripper2base = base_T_flange from
    (5..45 deg, 0.5..1.5 m); target2cam = inv(X) inv(base_T_flange) base_T_target.
  * eye-to-hand: X = cam2base = base_T_camera from (10..50 deg, 0.5..3.5 m); target2gripper =
    flange_T_target from (5..85 deg, 0.05..0.5 m); the same 10 robot poses; target2cam =
    inv(X) base_T_flange flange_T_target.
  * noise, per pose: camera_T_target gets N(0, 0.002 rad) added to each component of its Rodrigues
    vector and N(0, 5 mm) to each translation component; the robot pose gets N(0, 0.001 rad) and
    N(0, 1 mm) the same way -- on gripper2base = base_T_flange for eye-in-hand, on its inverse
    base2gripper (what OpenCV is given) for eye-to-hand, exactly as OpenCV's test does.
Deviations, all deliberate:
  * OpenCV's eye-in-hand simulation perturbs a copy of the robot pose that it then discards, so its
    eye-in-hand test has no robot noise at all; here the robot noise is applied, as the test
    intends (--literal drops it, as OpenCV's test does: noise-free eye-in-hand robot poses).
  * numpy's seeded PCG64 instead of cv::RNG (same distributions, not the same numbers); every trial
    has its own stream, np.random.default_rng([seed, setup, trial]).
  * 1000 trials per setup instead of 100; errors are the geodesic angle of R_est^T R_true (deg) and
    |t_est - t_true| (mm) instead of the norm of the Rodrigues-vector difference.
  * OpenCV's test passes target2cam rotations as Rodrigues vectors; both libraries get 3x3
    matrices here. OpenCV's robot-world test uses only a recorded data set; the robot-world methods
    are run on the same simulated rigs as the hand-eye methods.

Identical inputs: per trial, every method of both libraries is run on the same arrays. handeye gets
base_T_flange and camera_T_target with setup=...; OpenCV gets them as lists of 3x3/3x1 float64
arrays, robot poses inverted where its convention asks: calibrateHandEye takes base_T_flange
(eye-in-hand) or inv(base_T_flange) (eye-to-hand, returning cam2base = base_T_camera);
calibrateRobotWorldHandEye takes world2cam = camera_T_target and base2gripper = inv(base_T_flange)
(eye-in-hand) or base_T_flange (eye-to-hand: "world" = target, "base" = flange, "gripper" = base) and
returns base2world = inv(Y) and gripper2cam = inv(X), with Y = base_T_target (eye-in-hand) or
flange_T_target (eye-to-hand), handeye's Calibration.Y. Before measuring, every method of both
libraries must recover X (and Y) within 1e-9 rad and 1e-9 m on noise-free rigs, else the script
aborts.

Report: per (setup, method), the median and 95th percentile of the rotation and translation errors
of X over the trials that did not fail, handeye beside OpenCV's same method with the ratio
handeye/OpenCV; verdict "ok" if all four ratios are <= 1.10 and handeye fails no more often than
OpenCV, else "WORSE". A failure is an exception or a non-finite result. A second table does the same
for Y of the robot-world methods. Methods not yet in handeye.METHODS are skipped (OpenCV's figures
are still shown, as the target).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

import handeye

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section  # noqa: E402

N_POSES = 10
CAMERA_NOISE = (0.002, 0.005)  # rad per Rodrigues component, m per translation component
ROBOT_NOISE = (0.001, 0.001)
# (handeye method, OpenCV method or None)
HAND_EYE = [
    ("tsai_lenz", "TSAI"), ("park_martin", "PARK"), ("horaud_dornaika", "HORAUD"),
    ("andreff", "ANDREFF"), ("daniilidis", "DANIILIDIS"),
    ("chou_kamel", None), ("zhang", None), ("zhang_closed_form", None), ("andreff_scale", None),
]
ROBOT_WORLD = [("shah", "SHAH"), ("li", "LI")]
EXACT_TRIALS, EXACT_TOL = 20, 1e-9  # noise-free check: rad and m
RATIO_LIMIT = 1.10
ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- accuracy_vs_opencv:start -->", "<!-- accuracy_vs_opencv:end -->"


# ---------------------------------------------------------------- OpenCV's simulation

def transform(R, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T


def inv(T: np.ndarray) -> np.ndarray:
    return transform(T[:3, :3].T, -T[:3, :3].T @ T[:3, 3])


def generate_pose(rng, theta_deg, t_range) -> np.ndarray:
    """OpenCV's generatePose with random_sign=true."""
    axis = rng.uniform(-1.0, 1.0, 3)
    theta = np.radians(rng.uniform(*theta_deg)) * np.copysign(1.0, rng.uniform(-1.0, 1.0))
    t = rng.uniform(*t_range, 3) * np.copysign(1.0, rng.uniform(-1.0, 1.0, 3))
    return transform(cv2.Rodrigues(theta * axis)[0], t)


def perturb(rng, T, sigma_rad, sigma_m) -> np.ndarray:
    """OpenCV's noise: Gaussian on the Rodrigues vector's components and on the translation's."""
    rvec = cv2.Rodrigues(T[:3, :3])[0].ravel() + rng.normal(0.0, sigma_rad, 3)
    return transform(cv2.Rodrigues(rvec)[0], T[:3, 3] + rng.normal(0.0, sigma_m, 3))


def simulate(rng, setup: str, noise: bool, robot_noise: bool = True):
    """(base_T_flange (N,4,4), camera_T_target (N,4,4), X, Y) as in OpenCV's simulateData*."""
    if setup == "eye_in_hand":
        X = generate_pose(rng, (10, 50), (0.05, 0.5))  # cam2gripper
        Y = generate_pose(rng, (5, 85), (0.5, 3.5))  # target2base
    else:
        X = generate_pose(rng, (10, 50), (0.5, 3.5))  # cam2base
        Y = generate_pose(rng, (5, 85), (0.05, 0.5))  # target2gripper
    robot, camera = np.empty((N_POSES, 4, 4)), np.empty((N_POSES, 4, 4))
    for i in range(N_POSES):
        flange = generate_pose(rng, (5, 45), (0.5, 1.5))  # gripper2base
        if setup == "eye_in_hand":
            cam = inv(X) @ inv(flange) @ Y
        else:
            cam = inv(X) @ flange @ Y
        if noise:
            cam = perturb(rng, cam, *CAMERA_NOISE)
            if setup == "eye_in_hand":
                noisy = perturb(rng, flange, *ROBOT_NOISE)
                flange = noisy if robot_noise else flange  # OpenCV's test discards `noisy`
            else:
                flange = inv(perturb(rng, inv(flange), *ROBOT_NOISE))  # noise on base2gripper
        robot[i], camera[i] = flange, cam
    return robot, camera, X, Y


# ---------------------------------------------------------------- the two libraries

def split(poses):
    return ([np.ascontiguousarray(T[:3, :3]) for T in poses],
            [np.ascontiguousarray(T[:3, 3:4]) for T in poses])


def opencv_inputs(setup: str, robot, camera) -> dict:
    """The lists OpenCV is given, built once per trial from the arrays handeye gets."""
    inverted = [inv(T) for T in robot]
    return {
        "gripper2base": split(robot if setup == "eye_in_hand" else inverted),  # calibrateHandEye
        "base2gripper": split(inverted if setup == "eye_in_hand" else robot),  # calibrateRobotWorldHandEye
        "target2cam": split(camera),
    }


def cases(setup: str):
    """[(lib, handeye name, OpenCV name, run)], run(robot, camera, opencv_inputs) -> (X, Y or None)."""
    out = []
    for name, ocv in HAND_EYE + ROBOT_WORLD:
        robot_world = (name, ocv) in ROBOT_WORLD
        if name in handeye.METHODS:
            def run(robot, camera, cv_in, name=name, robot_world=robot_world):
                if robot_world:
                    cal = handeye.calibrate(robot, camera, setup=setup, method=name)
                    return cal.X, cal.Y
                return handeye.calibrate(robot, camera, setup=setup, method=name, pairs="all").X, None
            out.append(("handeye", name, ocv, run))
        if ocv is not None and not robot_world:
            def run(robot, camera, cv_in, flag=getattr(cv2, f"CALIB_HAND_EYE_{ocv}")):
                R, t = cv2.calibrateHandEye(*cv_in["gripper2base"], *cv_in["target2cam"], method=flag)
                return transform(R, t), None
            out.append(("OpenCV", name, ocv, run))
        elif ocv is not None:
            def run(robot, camera, cv_in, flag=getattr(cv2, f"CALIB_ROBOT_WORLD_HAND_EYE_{ocv}")):
                R_b2w, t_b2w, R_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(
                    *cv_in["target2cam"], *cv_in["base2gripper"], method=flag)
                return inv(transform(R_g2c, t_g2c)), inv(transform(R_b2w, t_b2w))
            out.append(("OpenCV", name, ocv, run))
    return out


def error(T_est, T_true):
    """(geodesic angle of R_est^T R_true in deg, |t_est - t_true| in mm); accurate at small angles."""
    T_est = np.asarray(T_est, dtype=float)
    if T_est.shape != (4, 4) or not np.all(np.isfinite(T_est)):
        return np.nan, np.nan
    R = T_est[:3, :3].T @ T_true[:3, :3]
    s = np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2
    angle = np.degrees(np.arctan2(s, (np.trace(R) - 1) / 2))
    return angle, 1000 * np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])


def run_trial(setup, all_cases, robot, camera, X, Y):
    """{(lib, name): ((X rot, X trans), (Y rot, Y trans))}; NaN for a failure."""
    cv_in = opencv_inputs(setup, robot, camera)
    out = {}
    for lib, name, _, run in all_cases:
        try:
            X_est, Y_est = run(robot, camera, cv_in)
            out[(lib, name)] = (error(X_est, X), error(Y_est, Y) if Y_est is not None else (np.nan, np.nan))
        except Exception:  # noqa: BLE001 -- a failure is counted, whatever it is
            out[(lib, name)] = ((np.nan, np.nan), (np.nan, np.nan))
    return out


def check_exact(seed: int) -> None:
    """Every method of both libraries recovers X (and Y) on noise-free rigs, else abort."""
    bad = []
    for s, setup in enumerate(handeye.SETUPS):
        worst = {}  # (lib, name) -> [rad, m], NaN (a failure) counts as infinite
        all_cases = cases(setup)
        for trial in range(EXACT_TRIALS):
            robot, camera, X, Y = simulate(np.random.default_rng([seed, s, trial, 0]), setup, noise=False)
            for (lib, name), errs in run_trial(setup, all_cases, robot, camera, X, Y).items():
                errs = np.nan_to_num(np.array(errs if name in dict(ROBOT_WORLD) else errs[:1]), nan=np.inf)
                here = [np.radians(errs[:, 0].max()), errs[:, 1].max() / 1000]
                worst[(lib, name)] = np.maximum(worst.get((lib, name), here), here)
        labels = {(lib, name): f"{lib} {name if lib == 'handeye' else ocv}"
                  for lib, name, ocv, _ in all_cases}
        for key, (rot, trans) in worst.items():
            line = f"{setup} {labels[key]}: worst {rot:.1e} rad, {trans:.1e} m"
            print("exact data, " + line)
            if not (rot <= EXACT_TOL and trans <= EXACT_TOL):
                bad.append("  " + line)
    if bad:
        sys.exit(f"ABORT: on noise-free data (OpenCV's protocol, {EXACT_TRIALS} rigs per setup) these do not "
                 f"recover the truth within {EXACT_TOL:g} rad / m (inf = an exception or a non-finite "
                 "result); "
                 "a convention is mapped wrongly or a method is broken:\n" + "\n".join(bad))


# ---------------------------------------------------------------- report

def stats(samples: np.ndarray):
    """(failures, rot median, rot p95, trans median, trans p95) of (trials, 2) errors, NaN = failure."""
    ok = samples[~np.isnan(samples).any(axis=1)]
    if len(ok) == 0:
        return len(samples), np.nan, np.nan, np.nan, np.nan
    (r50, t50), (r95, t95) = np.percentile(ok, [50, 95], axis=0)
    return len(samples) - len(ok), r50, r95, t50, t95


def table(rows, which: int) -> list:
    """Markdown lines; rows = [(setup, name, ocv, handeye samples or None, OpenCV samples or None)]."""
    lines = [
        "| setup | handeye | OpenCV | rotation median (deg) | rotation p95 (deg) | translation median (mm) "
        "| translation p95 (mm) | failures | verdict |",
        "|---|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for setup, name, ocv, ours, theirs in rows:
        a = stats(ours[:, which]) if ours is not None else None
        b = stats(theirs[:, which]) if theirs is not None else None
        if a is None:
            cells = [f"pending / {v:.4g}" for v in b[1:]]
            fails, verdict, label = f"- / {b[0]}", "pending", f"{name} (not yet)"
        elif b is None:
            cells = [f"{v:.4g}" for v in a[1:]]
            fails, verdict, label = f"{a[0]}", "-", name
        else:
            ratios = [x / y for x, y in zip(a[1:], b[1:])]
            cells = [f"{x:.4g} / {y:.4g} ({r:.2f})" for x, y, r in zip(a[1:], b[1:], ratios)]
            good = all(r <= RATIO_LIMIT for r in ratios) and a[0] <= b[0]  # NaN compares False
            fails, verdict, label = f"{a[0]} / {b[0]}", "ok" if good else "**WORSE**", name
        lines.append(f"| {setup} | {label} | {ocv or '-'} | " + " | ".join(cells)
                     + f" | {fails} | {verdict} |")
    return lines


def report(info, results, args, seconds: float, missing, unknown) -> str:
    rows_x, rows_y = [], []
    for setup in handeye.SETUPS:
        for name, ocv in HAND_EYE + ROBOT_WORLD:
            ours = results.get((setup, "handeye", name))
            theirs = results.get((setup, "OpenCV", name))
            if ours is None and theirs is None:
                continue
            rows_x.append((setup, name, ocv, ours, theirs))
            if (name, ocv) in ROBOT_WORLD:
                rows_y.append((setup, name, ocv, ours, theirs))
    lines = [
        f"Machine: {info['cpu']}, {info['cores']} cores, {info['os']}  ",
        f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}, "
        f"handeye {info['handeye']}; {info['date']}  ",
        f"{args.trials} trials per setup{' (--quick)' if args.quick else ''}, seed {args.seed}, "
        f"{seconds:.0f} s; "
        f"OpenCV's test protocol (modules/calib3d/test/test_calibration_hand_eye.cpp): {N_POSES} poses, "
        "noise N(0, 2 mrad) / N(0, 5 mm) per component on camera poses and N(0, 1 mrad) / N(0, 1 mm) "
        "on robot poses"
        + (" (eye-in-hand robot poses noise-free, as OpenCV's test literally does: --literal)"
           if args.literal else "")
        + "; all pairs; errors against the true X.  ",
        "Cells: handeye / OpenCV (ratio handeye/OpenCV) over the trials that did not fail; "
        "failures = exceptions or non-finite results (handeye / OpenCV); "
        f"verdict ok if every ratio <= {RATIO_LIMIT:.2f} and handeye fails "
        "no more often, else WORSE.",
        "",
        "X (flange_T_camera for eye_in_hand, base_T_camera for eye_to_hand):",
        "",
        *table(rows_x, 0),
    ]
    if rows_y:
        lines += ["", "Y of the robot-world methods (base_T_target for eye_in_hand, "
                      "flange_T_target for eye_to_hand):", "", *table(rows_y, 1)]
    if missing:
        lines += ["", "Not yet in handeye.METHODS (skipped): " + ", ".join(missing) + "."]
    if unknown:
        lines += ["", "In handeye.METHODS but unknown to this script (not measured): "
                  + ", ".join(unknown) + "."]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--trials", type=int, default=1000, help="trials per setup (default 1000)")
    parser.add_argument("--quick", action="store_true", help="100 trials per setup")
    parser.add_argument("--seed", type=int, default=2024, help="seed (default 2024)")
    parser.add_argument("--literal", action="store_true",
                        help="no robot noise for eye-in-hand, as OpenCV's test (which discards it) does")
    parser.add_argument("--write-docs", action="store_true",
                        help="replace the marked section in docs/results.md")
    args = parser.parse_args(argv)
    if args.quick:
        args.trials = 100

    known = [name for name, _ in HAND_EYE + ROBOT_WORLD]
    missing = [name for name in known if name not in handeye.METHODS]
    unknown = [name for name in handeye.METHODS if name not in known]
    for name in missing:
        print(f"Note: handeye has no method {name!r} yet; skipped (OpenCV's counterpart, if any, still run).")
    for name in unknown:
        print(f"Note: handeye method {name!r} is not in this script's lists; not measured.")

    check_exact(args.seed)
    t0 = time.perf_counter()
    results = {}
    for s, setup in enumerate(handeye.SETUPS):
        all_cases = cases(setup)
        per_case = {(lib, name): np.empty((args.trials, 2, 2)) for lib, name, _, _ in all_cases}
        for trial in range(args.trials):
            rng = np.random.default_rng([args.seed, s, trial])
            robot, camera, X, Y = simulate(rng, setup, noise=True, robot_noise=not args.literal)
            for key, errs in run_trial(setup, all_cases, robot, camera, X, Y).items():
                per_case[key][trial] = errs
        for (lib, name), samples in per_case.items():
            results[(setup, lib, name)] = samples
    seconds = time.perf_counter() - t0

    text = report(machine(), results, args, seconds, missing, unknown)
    print()
    print(text)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", START, END, text, "Accuracy versus OpenCV", create=True)
        print(f"\nUpdated {ROOT / 'docs' / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
