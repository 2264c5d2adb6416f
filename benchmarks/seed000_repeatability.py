"""Seed 000 (Zhang, Zhang, Yang 2017), "DVRK experiments" (Figs. 5-6, Table 2), on the real recordings
of ../shared/datasets: (a) repeatability of X over disjoint 5-pose subsets, (b) the projection of the
robot poses through X and Y onto the camera poses, compared with the measured ones (Table 2's form).

    python benchmarks/seed000_repeatability.py [--quick] [--write-docs]

What the paper says (A) and what had to be assumed (*):
  A  (Fig. 5) "Eight data sets have been acquired, and in each data set, the robot manipulator was
     randomly placed at 5 different orientations and positions to generate 5 pairs of A and B";
     X from each is plotted (Euler angles, translation) and judged by its consistency.
  *  A data set = 5 pose pairs (base_T_flange, camera_T_target) drawn without replacement from one
     recording (seeded permutation, disjoint subsets, 8 of them or as many as fit); each method forms
     its motions from them as it does by default (handeye and OpenCV: all 10 pairs; the paper's "5
     pairs of A and B" from 5 poses cannot be consecutive motions, which would give 4).
  *  Spread = sample standard deviation over the subsets: of the geodesic angle of each R_X from
     their chordal mean, and of the distance of each t_X from their mean (sqrt(sum d^2 / (n - 1))).
  A  (Table 2, Fig. 6) the robot poses are "converted ... into the camera system using the estimated
     X" and compared with the camera poses: per roll, pitch, yaw (rad) and x, y, z (mm), the RMS,
     "(Mean, SD)" and the correlation coefficient of measured against predicted.
  *  The prediction needs Y too (the target in the base, eye-in-hand; on the flange, eye-to-hand),
     which the paper does not mention. X and Y come from all poses of the recording: X from the
     method, Y = the chordal mean (rotation) and mean (translation) of M_i X C_i given that X, the
     same rule for every method (the hand-eye methods here return no Y). Predicted camera_T_target_i
     = X^-1 M_i^-1 Y with M_i = base_T_flange (eye-in-hand) or its inverse (eye-to-hand). The poses
     are in-sample (the paper took new poses; the recordings have no second set).
  *  Roll, pitch, yaw of camera_T_target's rotation R = Rz(yaw) Ry(pitch) Rx(roll) (extrinsic x-y-z,
     scipy as_euler("ZYX") = (yaw, pitch, roll)); the paper names the angles only (its simulation
     says "ZYX convention"). Each angle series is unwrapped about the circular mean of the measured
     one (angles near +-pi would otherwise jump); differences are measured - predicted, wrapped
     to (-pi, pi]. RMS = sqrt(mean(d^2)), mean and sample SD of d, Pearson correlation of the
     measured and predicted series. The paper's Table 2 cannot use these definitions: several of
     its RMS values are smaller than |mean| (printed beside, with sqrt(mean^2 + SD^2)).
  *  The paper's "traditional optimization" = SQP on eq. (8), benchmarks/sqp_baseline.py, in the
     paper's parametrisation (5)-(7), from the identity (its default; the paper states no start).
OpenCV gets base_T_flange as gripper2base (eye-in-hand) or its inverse (eye-to-hand) and
camera_T_target as target2cam, and returns X (cam2gripper = flange_T_camera, or cam2base =
base_T_camera); the script checks this against handeye on every recording before measuring.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
import warnings
from pathlib import Path

import cv2
import handeye
import handeye.opencv
import numpy as np
from handeye.chain import chordal_mean
from handeye.progress import progress
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATASETS, RECORDINGS, load_recording, machine, replace_section  # noqa: E402
from sqp_baseline import cost, solve_sqp  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = RECORDINGS
SUBSET_SIZE, SUBSETS = 5, 8
COMPONENTS = ("roll", "pitch", "yaw", "x", "y", "z")
# Seed 000 Table 2: component -> (optimization (RMS, mean, SD, r), ours (RMS, mean, SD, r)); rad, mm.
PAPER_TABLE2 = {
    "roll": ((0.0226, -0.0198, 0.0686, 0.9885), (0.0176, -0.0073, 0.0550, 0.9914)),
    "pitch": ((0.0323, 0.0795, 0.0641, 0.9861), (0.0231, 0.0463, 0.0564, 0.9902)),
    "yaw": ((0.0195, -0.0196, 0.0583, 0.9948), (0.0182, -0.0131, 0.0560, 0.9952)),
    "x": ((1.2161, -2.3400, 3.0459, 0.9550), (0.9663, -1.6659, 2.5573, 0.9663)),
    "y": ((0.7859, 0.3183, 2.4621, 0.9804), (0.7773, -0.7218, 2.3468, 0.9821)),
    "z": ((0.6594, -1.5204, 1.4232, 0.9960), (0.5828, -1.1235, 1.4580, 0.9956)),
}


def robot_side(robot: np.ndarray, setup: str) -> np.ndarray:
    """M_i of M_i X C_i = Y: base_T_flange eye-in-hand, flange_T_base eye-to-hand (also OpenCV's gripper2base)."""
    return robot if setup == "eye_in_hand" else np.linalg.inv(robot)


def all_pair_motions(robot, camera, setup):
    """handeye's motions for pairs="all": A = inv(M_i) M_j, B = C_i inv(C_j), i < j."""
    m = robot_side(robot, setup)
    pairs = list(itertools.combinations(range(len(robot)), 2))
    return (np.array([np.linalg.inv(m[i]) @ m[j] for i, j in pairs]),
            np.array([camera[i] @ np.linalg.inv(camera[j]) for i, j in pairs]))


def opencv_x(robot, camera, setup, method) -> np.ndarray:
    m = robot_side(robot, setup)
    r, t = cv2.calibrateHandEye(list(m[:, :3, :3]), list(m[:, :3, 3:]), list(camera[:, :3, :3]),
                                list(camera[:, :3, 3:]), method=method)
    x = np.eye(4)
    x[:3, :3], x[:3, 3] = r, np.asarray(t).ravel()
    if not np.all(np.isfinite(x)):
        raise ValueError("OpenCV returned NaN")
    return x


class SlsqpFailure(RuntimeError):
    """SLSQP reported failure (its message is the text)."""


def sqp_x(robot, camera, setup, start: str = "identity") -> np.ndarray:
    """SQP on eq. (8) in the (5)-(7) parametrisation, from the identity or from handeye daniilidis's X."""
    a, b = all_pair_motions(robot, camera, setup)
    x0 = None if start == "identity" else handeye.solve_axxb(a, b, method="daniilidis").X
    res = solve_sqp(a, b, x0=x0, parametrisation="matrix")
    if not res.success:
        raise SlsqpFailure(f"SLSQP {res.message.lower()}")
    return res.x


def local_minimum(robot, camera, setup, x) -> bool:
    """True when eq. (8) at x exceeds its value at handeye daniilidis's X by more than 1%: x is then
    not eq. (8)'s global minimum."""
    a, b = all_pair_motions(robot, camera, setup)
    return cost(a, b, x) > 1.01 * cost(a, b, handeye.solve_axxb(a, b, method="daniilidis").X) + 1e-12


# (key, label, function of (robot_poses, camera_poses, setup) returning X)
METHODS = [
    ("default", f"handeye default ({handeye.DEFAULT_METHOD})", lambda r, c, s: handeye.calibrate(r, c, setup=s).X),
    ("daniilidis", "handeye daniilidis", lambda r, c, s: handeye.calibrate(r, c, setup=s, method="daniilidis").X),
    ("zhang", "handeye zhang", lambda r, c, s: handeye.calibrate(r, c, setup=s, method="zhang").X),
    ("cv_tsai", "OpenCV TSAI", lambda r, c, s: opencv_x(r, c, s, cv2.CALIB_HAND_EYE_TSAI)),
    ("cv_park", "OpenCV PARK", lambda r, c, s: opencv_x(r, c, s, cv2.CALIB_HAND_EYE_PARK)),
    ("cv_daniilidis", "OpenCV DANIILIDIS", lambda r, c, s: opencv_x(r, c, s, cv2.CALIB_HAND_EYE_DANIILIDIS)),
    ("sqp", "SQP (5)-(7) on eq. (8), from the identity", sqp_x),
    ("sqp_warm", "SQP (5)-(7) on eq. (8), from handeye daniilidis", lambda r, c, s: sqp_x(r, c, s, "daniilidis")),
]
LABELS = {k: label for k, label, _ in METHODS}
REFUSALS = (handeye.HandEyeError, cv2.error, ValueError, SlsqpFailure)


def load(folder: str):
    loaded = load_recording(folder)
    if loaded is None:
        raise FileNotFoundError(DATASETS / folder / "converted.json")
    return loaded


def subsets(n: int, seed: int, size: int = SUBSET_SIZE, count: int = SUBSETS) -> list:
    """min(count, n // size) disjoint sorted index sets of `size` poses, from a seeded permutation."""
    order = np.random.default_rng(seed).permutation(n)
    return [np.sort(order[k * size:(k + 1) * size]) for k in range(min(count, n // size))]


def solve(fn, robot, camera, setup):
    """(X or None, what refused or None, the categories of the warnings raised)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            x = fn(robot, camera, setup)
        except REFUSALS as exc:
            why = str(exc) if isinstance(exc, SlsqpFailure) else type(exc).__name__
            return None, why, [w.category.__name__ for w in caught]
    return x, None, [w.category.__name__ for w in caught]


def spread(xs: np.ndarray) -> dict:
    """Sample SD over the estimates of the rotation angle from their chordal mean (deg) and of the
    translation's distance from its mean (mm), the largest of each, and the mean transform."""
    mean = chordal_mean(xs)
    d = np.array([handeye.transform_difference(x, mean) for x in xs])
    dof = max(len(xs) - 1, 1)
    return {"deg": float(np.sqrt((d[:, 0] ** 2).sum() / dof)), "mm": float(np.sqrt((d[:, 1] ** 2).sum() / dof)),
            "max_deg": float(d[:, 0].max()), "max_mm": float(d[:, 1].max()), "mean": mean}


def repeatability(robot, camera, setup, sets: list, methods=METHODS) -> dict:
    """Per method: the X of each subset that it solved, refusals and warnings by kind, the number of
    SQP answers at a local minimum of eq. (8) (kept in the spread), and the spread."""
    out = {}
    for key, _, fn in methods:
        xs, refused, warned, minima = [], {}, {}, 0
        for idx in sets:
            x, why, caught = solve(fn, robot[idx], camera[idx], setup)
            for w in caught:
                warned[w] = warned.get(w, 0) + 1
            if x is None:
                refused[why] = refused.get(why, 0) + 1
            else:
                xs.append(x)
                minima += key.startswith("sqp") and local_minimum(robot[idx], camera[idx], setup, x)
        out[key] = {"xs": np.array(xs), "refused": refused, "warned": warned, "minima": int(minima),
                    "spread": spread(np.array(xs)) if len(xs) >= 2 else None}
    return out


def target_pose(robot, camera, setup, x) -> np.ndarray:
    """Y given X: chordal mean rotation and mean translation of M_i X C_i."""
    return chordal_mean(robot_side(robot, setup) @ x @ camera)


def predicted_camera_poses(robot, setup, x, y) -> np.ndarray:
    """camera_T_target_i = X^-1 M_i^-1 Y."""
    return np.linalg.inv(x) @ np.linalg.inv(robot_side(robot, setup)) @ y


def components(poses: np.ndarray) -> np.ndarray:
    """(N, 6): roll, pitch, yaw (rad; R = Rz(yaw) Ry(pitch) Rx(roll)) and x, y, z (mm)."""
    yaw_pitch_roll = Rotation.from_matrix(poses[:, :3, :3]).as_euler("ZYX")
    return np.column_stack([yaw_pitch_roll[:, ::-1], poses[:, :3, 3] * 1000.0])


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def projection(robot, camera, setup, x) -> dict:
    """compare() of the measured camera poses with those X and Y (from the same poses) predict."""
    return compare(camera, predicted_camera_poses(robot, setup, x, target_pose(robot, camera, setup, x)))


def compare(measured_poses: np.ndarray, predicted_poses: np.ndarray) -> dict:
    """Per component: RMS, mean, SD of measured - predicted, and the correlation of the two series."""
    measured, predicted = components(measured_poses), components(predicted_poses)
    out = {}
    for k, name in enumerate(COMPONENTS):
        m, p = measured[:, k], predicted[:, k]
        if k < 3:  # unwrap both about the measured series' circular mean
            ref = np.angle(np.exp(1j * m).mean())
            m, p = ref + wrap(m - ref), ref + wrap(p - ref)
            d = wrap(m - p)
        else:
            d = m - p
        r = np.corrcoef(m, p)[0, 1] if m.std() > 0 and p.std() > 0 else np.nan
        out[name] = (float(np.sqrt(np.mean(d ** 2))), float(d.mean()), float(d.std(ddof=1)), float(r))
    return out


def opencv_agreement(robot, camera, setup) -> dict:
    """Largest (deg, mm) between OpenCV and handeye on all poses: DANIILIDIS against
    handeye.calibrate(method="daniilidis"); TSAI and PARK against handeye.opencv's port."""
    m = robot_side(robot, setup)
    out = {"DANIILIDIS": handeye.transform_difference(
        opencv_x(robot, camera, setup, cv2.CALIB_HAND_EYE_DANIILIDIS),
        handeye.calibrate(robot, camera, setup=setup, method="daniilidis").X)}
    for name, const in (("TSAI", cv2.CALIB_HAND_EYE_TSAI), ("PARK", cv2.CALIB_HAND_EYE_PARK)):
        r, t = handeye.opencv.calibrate_hand_eye(m[:, :3, :3], m[:, :3, 3], camera[:, :3, :3], camera[:, :3, 3],
                                                 method=const)
        port = np.eye(4)
        port[:3, :3], port[:3, 3] = r, t.ravel()
        out[name] = handeye.transform_difference(opencv_x(robot, camera, setup, const), port)
    return out


def fmt_spread(rec: dict, n_sets: int) -> str:
    s = rec["spread"]
    solved = len(rec["xs"])
    refused = ", ".join(f"{v} {k}" for k, v in sorted(rec["refused"].items())) or "none"
    if rec["minima"]:
        refused += f"; {rec['minima']} of the solved at a local minimum of eq. (8)"
    warned = ", ".join(f"{v} {k}" for k, v in sorted(rec["warned"].items())) or "none"
    cells = (f"{s['deg']:.3f} ({s['max_deg']:.3f}) | {s['mm']:.2f} ({s['max_mm']:.2f})" if s is not None
             else "— | —")
    return f"{solved} / {n_sets} | {refused} | {warned} | {cells}"


def spread_table(rep: dict, n_sets: int, full: dict) -> str:
    lines = ["| method | solved | refused | warnings | rotation spread, deg (largest) | translation spread, mm "
             "(largest) | mean of the subsets vs X from all poses |", "|---|---:|---|---:|---|---|---|"]
    for key, label, _ in METHODS:
        rec = rep[key]
        vs = "—"
        if rec["spread"] is not None and full.get(key) is not None:
            deg, mm = handeye.transform_difference(rec["spread"]["mean"], full[key])
            vs = f"{deg:.3f} deg / {mm:.2f} mm"
        lines.append(f"| {label} | {fmt_spread(rec, n_sets)} | {vs} |")
    return "\n".join(lines)


def cell(v, angle: bool, d_mm: int = 2) -> str:
    d = 4 if angle else d_mm
    return f"{v[0]:.{d}f} ({v[1]:+.{d}f} ± {v[2]:.{d}f}) r={v[3]:.4f}"


def projection_table(proj: dict) -> str:
    lines = ["| method | " + " | ".join(f"{c} ({'rad' if k < 3 else 'mm'})" for k, c in enumerate(COMPONENTS)) + " |",
             "|---|" + "---|" * len(COMPONENTS)]
    for key, label, _ in METHODS:
        p = proj.get(key)
        if p is None:
            lines.append(f"| {label} | " + " | ".join("—" for _ in COMPONENTS) + " |")
            continue
        lines.append(f"| {label} | " + " | ".join(cell(p[c], k < 3) for k, c in enumerate(COMPONENTS)) + " |")
    return "\n".join(lines)


def paper_table() -> str:
    lines = ["| paper (DVRK) | " + " | ".join(f"{c} ({'rad' if k < 3 else 'mm'})" for k, c in enumerate(COMPONENTS))
             + " |", "|---|" + "---|" * len(COMPONENTS)]
    for j, label in enumerate(("paper: optimization calibration", "paper: our (two-step) calibration")):
        lines.append(f"| {label} | " + " | ".join(cell(PAPER_TABLE2[c][j], k < 3, 4) for k, c in enumerate(COMPONENTS))
                     + " |")
    for j, label in enumerate(("sqrt(mean^2 + SD^2), optimization", "sqrt(mean^2 + SD^2), two-step")):
        lines.append(f"| {label} | " + " | ".join(
            f"{np.hypot(PAPER_TABLE2[c][j][1], PAPER_TABLE2[c][j][2]):.4f}"
            for k, c in enumerate(COMPONENTS)) + " |")
    return "\n".join(lines)


def paper_inconsistency() -> tuple:
    """(cells of Table 2 whose RMS is below |mean|, cells below sqrt(mean^2 + SD^2), all cells)."""
    cells = [v for pair in PAPER_TABLE2.values() for v in pair]
    return (sum(v[0] < abs(v[1]) for v in cells), sum(v[0] < np.hypot(v[1], v[2]) for v in cells), len(cells))


def reading(results: list) -> str:
    """A few sentences from the measured numbers: who spreads least, refusals, zhang against daniilidis."""
    out = []
    for r in results:
        rep, full, folder = r["rep"], r["full"], r["folder"]
        ok = {k: v["spread"] for k, v in rep.items() if v["spread"] is not None}
        best = {u: min(v[u] for v in ok.values()) for u in ("deg", "mm")}
        # every method within 0.5% of the smallest spread (handeye's and OpenCV's Daniilidis tie)
        names = {u: ", ".join(LABELS[k] for k, v in ok.items() if v[u] <= best[u] * 1.005) for u in best}
        refused = sum(sum(v["refused"].values()) for k, v in rep.items() if not k.startswith(("sqp", "cv")))
        d = handeye.transform_difference(full["zhang"], full["daniilidis"])
        ratio = ok["zhang"]["deg"] / ok["daniilidis"]["deg"] if "zhang" in ok and "daniilidis" in ok else np.nan
        out.append(
            f"`{folder}`: the smallest spread in rotation is {best['deg']:.3f} deg ({names['deg']}), in "
            f"translation {best['mm']:.2f} mm ({names['mm']}); the handeye methods refused "
            f"{refused} of {3 * r['n_sets']} subset calibrations; handeye zhang's spread in rotation is "
            f"{ratio:.2f}x daniilidis's and its X from all poses is {d[0]:.3f} deg / {d[1]:.2f} mm from "
            f"daniilidis's (motion residual RMS {r['residuals']['zhang'][0]:.3f} deg / "
            f"{r['residuals']['zhang'][1]:.2f} mm against {r['residuals']['daniilidis'][0]:.3f} deg / "
            f"{r['residuals']['daniilidis'][1]:.2f} mm).")
    below_mean, below_hypot, cells = paper_inconsistency()
    out.append(f"Means of measured - predicted are near 0 here because Y is fitted to the same poses. In the "
               f"paper's Table 2, {below_mean} of its {cells} RMS values are below |mean| and {below_hypot} below "
               "sqrt(mean^2 + SD^2), so its RMS is not the root mean square of the differences its mean and SD "
               "describe (perhaps of other data, or normalised); only the form of the table is reproduced.")
    return "\n\n".join(out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="the first recording only, 4 subsets")
    parser.add_argument("--seed", type=int, default=2017)
    parser.add_argument("--write-docs", action="store_true", help="write the section of docs/results.md")
    args = parser.parse_args()
    started = time.perf_counter()
    folders = FOLDERS[:1] if args.quick else FOLDERS
    sections, notes, checks, results = [], [], [], []
    for folder in folders:
        if not (DATASETS / folder / "converted.json").exists():
            print(f"seed000_repeatability: {folder} not found, skipped", file=sys.stderr)
            notes.append(f"`{folder}` not found, skipped.")
            continue
        robot, camera, setup = load(folder)
        n = len(robot)
        agree = opencv_agreement(robot, camera, setup)
        worst = max(agree.values(), key=lambda v: v[0] + v[1])
        if worst[0] > 1e-3 or worst[1] > 1e-2:
            sys.exit(f"seed000_repeatability: OpenCV and handeye disagree on {folder} ({agree}); conventions?")
        checks.append(f"`{folder}`: " + ", ".join(f"{k} {v[0]:.1e} deg / {v[1]:.1e} mm" for k, v in agree.items()))
        sets = subsets(n, args.seed, count=4 if args.quick else SUBSETS)
        rep = repeatability(robot, camera, setup, sets,
                            progress(METHODS, label=f"seed000_repeatability: {folder}: {n} poses, {len(sets)} "
                                     "subsets, repeatability per method"))
        full, proj, full_refused = {}, {}, []
        for key, label, fn in progress(METHODS, label=f"seed000_repeatability: {folder}: all poses, projection"):
            x, why, _ = solve(fn, robot, camera, setup)
            full[key] = x
            if x is None:
                full_refused.append(f"{label} ({why})")
            else:
                proj[key] = projection(robot, camera, setup, x)
                if key.startswith("sqp") and local_minimum(robot, camera, setup, x):
                    full_refused.append(f"{label} ended at a local minimum of eq. (8)")
        residuals = {k: (c.residuals.rotation_deg_rms, c.residuals.translation_mm_rms) for k, c in
                     ((m, handeye.calibrate(robot, camera, setup=setup, method=m)) for m in ("zhang", "daniilidis"))}
        results.append({"folder": folder, "rep": rep, "full": full, "n_sets": len(sets), "residuals": residuals})
        fewer = "" if len(sets) == SUBSETS else (
            f" Only {len(sets)} disjoint subsets of {SUBSET_SIZE} fit in {n} poses"
            + (" (--quick: 4)." if args.quick else ", not the paper's 8."))
        sections.append(
            f"**`{folder}`** ({setup}, {n} poses; {len(sets)} disjoint subsets of {SUBSET_SIZE} poses, "
            f"{len(sets) * SUBSET_SIZE} poses used).{fewer}\n\n"
            "(a) Repeatability over the subsets (refused: the method raised or, for OpenCV and SQP, returned NaN "
            "or reported failure; warnings: Python warnings such as WeakDataWarning, summed over the "
            "subsets):\n\n" + spread_table(rep, len(sets), full)
            + f"\n\n(b) Projection of all {n} robot poses through X and Y from all poses onto the measured camera "
            "poses; per component RMS (mean ± SD) of measured - predicted and r = correlation of measured and "
            "predicted"
            + (f"; on all poses: {'; '.join(full_refused)}" if full_refused else "")
            + ":\n\n" + projection_table(proj))
    info = machine()
    command = "python benchmarks/seed000_repeatability.py" + (" --quick" if args.quick else "")
    body = "\n\n".join([
        f"Measured {info['date']} on {info['cpu']} ({info['cores']} cores), Python {info['python']}, numpy "
        f"{info['numpy']}, OpenCV {info['opencv']}, handeye {info['handeye']}; `{command}` (seed {args.seed}), "
        f"{time.perf_counter() - started:.0f} s. The paper's Fig. 5 (8 calibrations from 5 poses each) and "
        "Table 2 (robot poses projected into the camera frame) on the real recordings of `../shared/datasets` "
        "(no ground truth; the DVRK data are not public). Every assumption: the docstring of "
        "`benchmarks/seed000_repeatability.py`. In short: spread = sample SD over the subsets of the angle from "
        "the chordal mean rotation and of the distance from the mean translation; Y = the mean of M_i X C_i "
        "given X, the same rule for every method; roll, pitch, yaw of camera_T_target with "
        "R = Rz(yaw) Ry(pitch) Rx(roll); SQP from the identity (the paper's unstated start, as in Table 1) and "
        "from handeye daniilidis's X.",
        "OpenCV conventions checked on all poses of every recording (largest rotation / translation "
        "difference; DANIILIDIS against handeye daniilidis, TSAI and PARK against `handeye.opencv`'s port): "
        + "; ".join(checks) + ".",
        *notes,
        *sections,
        "**Reading** (numbers from this run):\n\n" + reading(results),
        "The paper's Table 2 (DVRK, a different robot and camera: for the form only), typed from the paper, with "
        "sqrt(mean^2 + SD^2), which the RMS of the same differences would have to equal:\n\n" + paper_table(),
    ])
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- seed000_repeatability:start -->",
                        "<!-- seed000_repeatability:end -->", body,
                        "Seed 000 DVRK-style repeatability and projection on the real recordings", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
