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

Notes under the tables give the evidence for the differences, all computed in the same run: per
trial, how often handeye's error is the larger one in each WORSE row (a few outliers or systematic);
whether the project method, fed OpenCV's own formulation, reproduces OpenCV's answer (motions formed
as inv(T_j) T_i; TSAI's motion filter; ANDREFF's joint solve = andreff_scale; the robot-world equation
written the other way round); and, unless --literal, the WORSE eye-in-hand rows re-run on the same
seeds without robot noise, as OpenCV's own test runs them.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import handeye
import numpy as np
from handeye.progress import progress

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
            flag_value = getattr(cv2, f"CALIB_HAND_EYE_{ocv}")

            def run(robot, camera, cv_in, flag=flag_value):
                R, t = cv2.calibrateHandEye(*cv_in["gripper2base"], *cv_in["target2cam"], method=flag)
                return transform(R, t), None
            out.append(("OpenCV", name, ocv, run))
        elif ocv is not None:
            flag_value = getattr(cv2, f"CALIB_ROBOT_WORLD_HAND_EYE_{ocv}")

            def run(robot, camera, cv_in, flag=flag_value):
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


def run_trial(setup, all_cases, robot, camera, X, Y, estimates=None):
    """{(lib, name): ((X rot, X trans), (Y rot, Y trans))}; NaN for a failure.

    If estimates is a dict, it receives {(lib, name): (X_est, Y_est or None)} of the methods that ran.
    """
    cv_in = opencv_inputs(setup, robot, camera)
    out = {}
    for lib, name, _, run in all_cases:
        try:
            X_est, Y_est = run(robot, camera, cv_in)
            out[(lib, name)] = (error(X_est, X), error(Y_est, Y) if Y_est is not None else (np.nan, np.nan))
            if estimates is not None:
                estimates[(lib, name)] = (X_est, Y_est)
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


# ---------------------------------------------------------------- evidence for the notes

# sin(theta/2) band of the motions that OpenCV 5.x's TSAI keeps (robot and camera rotation both inside),
# inferred from its outputs: opencv/opencv PR #24897 ("Fix handeye") made TSAI leave out motions of small
# and of near-180-deg rotation. The notes report how often this rule reproduces OpenCV's TSAI.
TSAI_KEEP = (0.15, 0.85)


def opencv_motions(cv_in):
    """calibrateHandEye's motions, i < j: A = inv(Hg_j) Hg_i, B = Hc_j inv(Hc_i) (handeye's: i, j swapped)."""
    Hg = [transform(R, t) for R, t in zip(*cv_in["gripper2base"])]
    Hc = [transform(R, t) for R, t in zip(*cv_in["target2cam"])]
    pairs = [(i, j) for i in range(len(Hg)) for j in range(i + 1, len(Hg))]
    return np.array([inv(Hg[j]) @ Hg[i] for i, j in pairs]), np.array([Hc[j] @ inv(Hc[i]) for i, j in pairs])


def sin_half_angle(T: np.ndarray) -> np.ndarray:
    """sin(theta/2) of the rotations of (k, 4, 4) transforms."""
    c = np.clip((np.trace(T[:, :3, :3], axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
    return np.sqrt((1 - c) / 2)


def probe_trial(setup, robot, camera, est, X, Y):
    """({key: (deg, mm)}, {name: ((X rot, X trans), (Y rot, Y trans))}) for one trial.

    The first holds per-trial differences that test why handeye and OpenCV differ: est holds this
    trial's estimates (run_trial's); a key is missing when a method it needs is missing or failed, and
    (inf, inf) when the probe's own solve failed. The second holds the errors against the truth of
    handeye's robot-world methods given the equation in OpenCV's orientation (NaN for a failure).
    """
    cv_in = opencv_inputs(setup, robot, camera)
    A, B = opencv_motions(cv_in)
    out = {}

    def probe(key, solve, ref_key, which=0):
        ref = est.get(ref_key)
        if ref is None or ref[which] is None:
            return
        try:
            out[key] = error(solve(), ref[which])
        except Exception:  # noqa: BLE001
            out[key] = (np.inf, np.inf)

    def axxb(name, keep=slice(None)):
        return lambda: handeye.solve_axxb(A[keep], B[keep], method=name).X

    methods = set(handeye.METHODS)
    if "tsai_lenz" in methods:
        s = np.stack([sin_half_angle(A), sin_half_angle(B)])
        keep = (s.min(axis=0) >= TSAI_KEEP[0]) & (s.max(axis=0) <= TSAI_KEEP[1])
        probe("tsai_lenz filtered", axxb("tsai_lenz", keep), ("OpenCV", "tsai_lenz"))
    for name in ("tsai_lenz", "park_martin", "horaud_dornaika", "daniilidis", "andreff"):
        if name in methods and ("handeye", name) in est:
            probe(f"{name} own", lambda name=name: est[("handeye", name)][0], ("OpenCV", name))
    for name in ("park_martin", "horaud_dornaika", "daniilidis"):
        if name in methods:
            probe(f"{name} on OpenCV's motions", axxb(name), ("OpenCV", name))
    if "andreff_scale" in methods:
        probe("andreff_scale on OpenCV's motions", axxb("andreff_scale"), ("OpenCV", "andreff"))
    for name, _ in ROBOT_WORLD:
        if name in methods and ("handeye", name) in est:
            for which, label in ((0, "X"), (1, "Y")):
                probe(f"{name} own {label}", lambda name=name, w=which: est[("handeye", name)][w],
                      ("OpenCV", name), which)
    flipped_errors = {}  # kept for the report's signature; handeye now uses OpenCV's orientation itself
    return out, flipped_errors


# ---------------------------------------------------------------- report

def stats(samples: np.ndarray):
    """(failures, rot median, rot p95, trans median, trans p95) of (trials, 2) errors, NaN = failure."""
    ok = samples[~np.isnan(samples).any(axis=1)]
    if len(ok) == 0:
        return len(samples), np.nan, np.nan, np.nan, np.nan
    (r50, t50), (r95, t95) = np.percentile(ok, [50, 95], axis=0)
    return len(samples) - len(ok), r50, r95, t50, t95


def compare(ours: np.ndarray, theirs: np.ndarray, which: int):
    """(handeye stats, OpenCV stats, the four ratios handeye/OpenCV, verdict ok?) of X (0) or Y (1)."""
    a, b = stats(ours[:, which]), stats(theirs[:, which])
    ratios = [x / y for x, y in zip(a[1:], b[1:])]
    good = all(r <= RATIO_LIMIT for r in ratios) and a[0] <= b[0]  # NaN compares False
    return a, b, ratios, good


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
            _, _, ratios, good = compare(ours, theirs, which)
            cells = [f"{x:.4g} / {y:.4g} ({r:.2f})" for x, y, r in zip(a[1:], b[1:], ratios)]
            fails, verdict, label = f"{a[0]} / {b[0]}", "ok" if good else "**WORSE**", name
        lines.append(f"| {setup} | {label} | {ocv or '-'} | " + " | ".join(cells)
                     + f" | {fails} | {verdict} |")
    return lines


MATCH_DEG, MATCH_MM = 1e-6, 1e-6  # "reproduces": within these of OpenCV's answer
QUANTITY, UNIT = ("rotation", "translation"), ("deg", "mm")


def ratio_text(ratios) -> str:
    return "(" + ", ".join(f"{r:.2f}" for r in ratios) + ")"


def paired(ours: np.ndarray, theirs: np.ndarray, which: int, j: int):
    """(share of trials where handeye's error is larger, median per-trial difference) of one quantity."""
    x, y = ours[:, which, j], theirs[:, which, j]
    ok = ~(np.isnan(x) | np.isnan(y))
    d = x[ok] - y[ok]
    return float(np.mean(d > 0)), float(np.median(d))


def probe_summary(probe_data, key, setups=None):
    """(trials reproduced, trials probed, worst deg, worst mm, median deg, median mm) over setups, or None."""
    arrays = [probe_data[s][key] for s in (setups or handeye.SETUPS) if key in probe_data.get(s, {})]
    if not arrays:
        return None
    a = np.concatenate(arrays)
    hit = int(np.sum((a[:, 0] <= MATCH_DEG) & (a[:, 1] <= MATCH_MM)))
    return (hit, len(a), float(a[:, 0].max()), float(a[:, 1].max()), float(np.median(a[:, 0])),
            float(np.median(a[:, 1])))


def worst_text(summary) -> str:
    return f"worst {summary[2]:.2g} deg, {summary[3]:.2g} mm"


def median_text(summary) -> str:
    return f"median difference {summary[4]:.2g} deg, {summary[5]:.2g} mm"


def notes(results, probe_data, literal, flipped, args) -> list:
    """The Notes paragraph: why handeye and OpenCV differ, every number measured in this run."""
    out = []
    rows = [(setup, name, ocv, which) for setup in handeye.SETUPS for name, ocv in HAND_EYE + ROBOT_WORLD
            for which in ((0, 1) if (name, ocv) in ROBOT_WORLD else (0,))
            if ocv and (setup, "handeye", name) in results and (setup, "OpenCV", name) in results]
    pair = lambda r: (results[(r[0], "handeye", r[1])], results[(r[0], "OpenCV", r[1])])  # noqa: E731
    worse = [r for r in rows if not compare(*pair(r), r[3])[3]]
    label = lambda setup, name, which: f"{setup} {name} {'XY'[which]}"  # noqa: E731

    parts = []
    for setup, name, _ocv, which in worse:
        ours, theirs = pair((setup, name))
        ratios = compare(ours, theirs, which)[2]
        for j in (0, 1):
            if max(ratios[2 * j], ratios[2 * j + 1]) > RATIO_LIMIT:
                share, med = paired(ours, theirs, which, j)
                parts.append(f"{label(setup, name, which)} {QUANTITY[j]} {100 * share:.0f}% "
                             f"(median {med:+.3g} {UNIT[j]})")
    if parts:
        out.append("- Per trial, where a WORSE ratio exceeds 1.10, share of trials in which handeye's error "
                   "is the larger one (median per-trial difference): " + "; ".join(parts) + ".")

    t, t_own = probe_summary(probe_data, "tsai_lenz filtered"), probe_summary(probe_data, "tsai_lenz own")
    if t and t_own:
        lo, hi = TSAI_KEEP
        band = f"{np.degrees(2 * np.arcsin(lo)):.1f} to {np.degrees(2 * np.arcsin(hi)):.1f} deg"
        out.append(
            "- tsai_lenz / TSAI: OpenCV 5.x's TSAI leaves motions out (opencv/opencv PR #24897). Keeping "
            f"only those whose robot and camera rotations both have sin(theta/2) in [{lo:g}, {hi:g}] "
            f"({band}; the rule inferred here), tsai_lenz on OpenCV's motions gives TSAI's X in {t[0]} of "
            f"{t[1]} trials ({worst_text(t)}). handeye's tsai_lenz keeps every motion "
            f"({median_text(t_own)}).")

    probed = [(n, probe_summary(probe_data, f"{n} on OpenCV's motions"),
               probe_summary(probe_data, f"{n} own"))
              for n in ("park_martin", "horaud_dornaika", "daniilidis")]
    probed = [(n, a, b) for n, a, b in probed if a and b]
    same = [(n, a, b) for n, a, b in probed if a[0] == a[1]]
    if same:
        on_cv = [a for _, a, _ in same]
        own = [b for _, _, b in same]
        out.append(
            "- " + ", ".join(n for n, _, _ in same) + ": on OpenCV's motions (inv(T_j) T_i where handeye "
            f"forms inv(T_i) T_j) they give OpenCV's X in every trial (worst {max(a[2] for a in on_cv):.2g} "
            f"deg, {max(a[3] for a in on_cv):.2g} mm). On their own motions only the translation least "
            f"squares moves (rotation within {max(b[2] for b in own):.2g} deg; translation median "
            f"{max(b[5] for b in own):.2g} mm, worst {max(b[3] for b in own):.2g} mm): it is not invariant "
            "under inverting the motions.")
    for n, a, _ in probed:
        if a[0] < a[1]:
            out.append(f"- {n}: even on OpenCV's motions it gives {dict(HAND_EYE)[n]}'s X in only {a[0]} of "
                       f"{a[1]} trials ({median_text(a)}): not the same computation as OpenCV's.")

    a_own = probe_summary(probe_data, "andreff own")
    a_s = probe_summary(probe_data, "andreff_scale on OpenCV's motions")
    keys = [("handeye", "andreff"), ("OpenCV", "andreff"), ("handeye", "andreff_scale")]
    per_setup = []
    for setup in handeye.SETUPS:
        ours, theirs, scaled = (results.get((setup, lib, name)) for lib, name in keys)
        if ours is not None and theirs is not None and scaled is not None:
            r_o, r_s = compare(ours, theirs, 0)[2], compare(scaled, theirs, 0)[2]
            per_setup.append(f"{setup} andreff {ratio_text(r_o)}, andreff_scale {ratio_text(r_s)}")
    if a_own and a_s and per_setup:
        out.append(
            "- andreff / ANDREFF: both solve the joint 12-unknown Kronecker system and project its rotation "
            "block; handeye weighs the rotation rows and the translation rows each by its own residual noise "
            "and refits the translation with the projected rotation (OpenCV solves in the caller's units, "
            f"docs/methods.md): handeye's andreff gives ANDREFF's X in {a_own[0]} of {a_own[1]} trials "
            f"({median_text(a_own)}; andreff_scale on OpenCV's motions: {a_s[0]} of {a_s[1]}). Ratios to "
            "ANDREFF (rotation median, p95, translation median, p95): " + "; ".join(per_setup) + ".")

    found = []
    for name, ocv in ROBOT_WORLD:
        x, y = probe_summary(probe_data, f"{name} own X"), probe_summary(probe_data, f"{name} own Y")
        if x and y:
            if x[0] == y[0] == x[1]:
                found.append(f"{name} gives {ocv}'s X and Y in every trial (worst {max(x[2], y[2]):.2g} deg, "
                             f"{max(x[3], y[3]):.2g} mm)")
            else:
                found.append(f"{name} gives {ocv}'s X and Y in {min(x[0], y[0])} of {x[1]} trials (median "
                             f"difference {max(x[4], y[4]):.2g} deg, {max(x[5], y[5]):.2g} mm)")
    if found:
        out.append(
            "- Robot-world: handeye hands its solvers the equation in OpenCV's orientation "
            "(camera_T_target[i] inv(Y) = inv(X) inv(M_i)), since the least squares are not invariant to "
            "how it is written; per trial, " + "; ".join(found) + ".")

    if literal:
        parts = []
        for setup, name, _ocv, which in worse:
            if setup == "eye_in_hand" and ("handeye", name) in literal and ("OpenCV", name) in literal:
                _, _, ratios, good = compare(literal[("handeye", name)], literal[("OpenCV", name)], which)
                parts.append(f"{name} {'XY'[which]} {ratio_text(ratios)} {'ok' if good else 'WORSE'}")
        if parts:
            out.append(
                "- Eye-in-hand robot noise, which OpenCV's own test discards: without it (--literal, "
                f"{len(next(iter(literal.values())))} trials, same seeds) the eye-in-hand rows WORSE above "
                "read " + "; ".join(parts) + ".")
    if out:
        out = ["Notes (every figure measured in this run):", "", *out]
    return out


def report(info, results, args, seconds: float, missing, unknown, probe_data=None, literal=None,
           flipped=None) -> str:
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
    note_lines = notes(results, probe_data or {}, literal, flipped or {}, args)
    if note_lines:
        lines += ["", *note_lines]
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
    results, probe_data, flipped_results = {}, {}, {}
    for s, setup in enumerate(handeye.SETUPS):
        all_cases = cases(setup)
        per_case = {(lib, name): np.empty((args.trials, 2, 2)) for lib, name, _, _ in all_cases}
        per_probe = {}
        for trial in progress(range(args.trials), label=f"accuracy_vs_opencv: {setup}"):
            rng = np.random.default_rng([args.seed, s, trial])
            robot, camera, X, Y = simulate(rng, setup, noise=True, robot_noise=not args.literal)
            estimates = {}
            for key, errs in run_trial(setup, all_cases, robot, camera, X, Y, estimates).items():
                per_case[key][trial] = errs
            diffs, flipped = probe_trial(setup, robot, camera, estimates, X, Y)
            for key, diff in diffs.items():
                per_probe.setdefault(key, []).append(diff)
            for name, errs in flipped.items():
                key = (setup, "handeye", name)
                flipped_results.setdefault(key, np.full((args.trials, 2, 2), np.nan))[trial] = errs
        for (lib, name), samples in per_case.items():
            results[(setup, lib, name)] = samples
        probe_data[setup] = {key: np.array(v) for key, v in per_probe.items()}
    literal = None
    if not args.literal:  # the same eye-in-hand trials without robot noise, as OpenCV's test runs them
        s, setup = handeye.SETUPS.index("eye_in_hand"), "eye_in_hand"
        all_cases = cases(setup)
        literal = {(lib, name): np.empty((args.trials, 2, 2)) for lib, name, _, _ in all_cases}
        for trial in progress(range(args.trials), label="accuracy_vs_opencv: eye_in_hand without robot noise"):
            rng = np.random.default_rng([args.seed, s, trial])
            robot, camera, X, Y = simulate(rng, setup, noise=True, robot_noise=False)
            for key, errs in run_trial(setup, all_cases, robot, camera, X, Y).items():
                literal[key][trial] = errs
    seconds = time.perf_counter() - t0

    text = report(machine(), results, args, seconds, missing, unknown, probe_data, literal, flipped_results)
    print()
    print(text)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", START, END, text, "Accuracy versus OpenCV", create=True)
        print(f"\nUpdated {ROOT / 'docs' / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
