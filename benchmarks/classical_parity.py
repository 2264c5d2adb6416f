"""Classical parity: every handeye classical solver against OpenCV's same method, on a family of rigs.

Run (from the repository root, with the package importable):

    python benchmarks/classical_parity.py                # 300 trials per rig
    python benchmarks/classical_parity.py --quick        # 40 trials per rig
    python benchmarks/classical_parity.py --write-docs   # and replace its section of docs/results.md

benchmarks/accuracy_vs_opencv.py measures on OpenCV's own test protocol only. Here the same comparison
runs on a family of rigs around the one of issue 13 ("base": 10 poses, robot rotations of +-45 deg about
random axes, translations of +-0.3 m, X 0.1 m, the target 0.5 m from the camera, camera noise 2 mrad /
5 mm, robot noise 1 mrad / 1 mm), varying one thing at a time (rotation range, translation range, the
hand offset, the camera-target distance, the noise ratios, the number of poses), two combinations of
rotation and translation ranges, and OpenCV's own protocol; every rig in both setups.

Rig generation (generate()), per trial, all from np.random.default_rng([seed, crc32(rig name), trial]):
  * the hand offset H: flange_T_camera (eye-in-hand) or flange_T_target (eye-to-hand), a uniformly
    random rotation and a translation of length `offset` in a uniformly random direction;
  * the nominal flange F0 = base_T_flange: a uniformly random rotation at (0.6, 0, 0.4) m;
  * the nominal camera_T_target C0: a uniformly random rotation, the target `distance` in front of the
    camera (0, 0, distance); eye-in-hand Y = base_T_target = F0 H C0, eye-to-hand X = base_T_camera =
    F0 H inv(C0) and Y = H;
  * robot poses base_T_flange[i] = [Exp(angle n) R_F0, t_F0 + u]: n a uniformly random unit axis, angle
    ~ U(-rotation, rotation), u ~ U(-translation, translation)^3; the camera poses follow exactly
    (eye-in-hand camera_T_target = inv(X) inv(F) Y, eye-to-hand inv(X) F Y);
  * noise: camera_T_target[i] <- [Exp(w) R, t + e], w ~ N(0, s_rot^2 I), e ~ N(0, s_t^2 I) (per
    component, in the camera frame), base_T_flange[i] likewise with the robot's noise (base frame).
  The "opencv protocol" rigs are accuracy_vs_opencv.simulate (OpenCV's test generator, robot noise on).

Identical inputs: per trial both libraries get the same pose lists. handeye: calibrate(base_T_flange,
camera_T_target, setup=..., method=..., pairs="all"). OpenCV: calibrateHandEye(gripper2base =
base_T_flange (eye-in-hand) or inv(base_T_flange) (eye-to-hand), target2cam = camera_T_target);
calibrateRobotWorldHandEye(world2cam = camera_T_target, base2gripper = inv(base_T_flange) (eye-in-hand)
or base_T_flange (eye-to-hand)), as accuracy_vs_opencv.py maps them. Both form every pair i < j of
poses; handeye's motion is A = inv(T_i) T_j, OpenCV's the inverse motion inv(T_j) T_i (OpenCV 5.1's TSAI
then leaves out the motions whose robot or camera rotation has 2 sin(theta/2) outside [0.3, 1.7]).
Before measuring, every method of both libraries must recover X (and Y) within 1e-6 rad and 1e-6 m on
noise-free versions of every rig, else the script aborts.

Pairs compared: tsai_lenz/TSAI, park_martin/PARK, horaud_dornaika/HORAUD, andreff/ANDREFF,
daniilidis/DANIILIDIS, chou_kamel/HORAUD (OpenCV has no Chou-Kamel; HORAUD is the same quaternion
least squares plus the scalar equation, then the same translation step), shah/SHAH and li/LI (X and Y).

Report: per rig and solver the medians and 95th percentiles of the rotation (deg, geodesic) and
translation (mm) errors against the truth, and the ratios handeye/OpenCV; per solver the worst median
ratio over the family and whether the target (median ratio <= 1.10 in rotation and in translation on
every rig, and no more failures than OpenCV) holds; the worst 95th-percentile ratio beside it. A failure
is an exception, a non-finite result, or OpenCV's TSAI returning its initial identity (it keeps fewer
than two motions).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
import zlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import cv2
import handeye
import numpy as np
from handeye.progress import progress

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section  # noqa: E402
from accuracy_vs_opencv import error, inv, opencv_inputs, simulate, transform  # noqa: E402

cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)  # TSAI's refusals are counted as failures
ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- classical_parity:start -->", "<!-- classical_parity:end -->"
RATIO_LIMIT = 1.10
EXACT_TRIALS, EXACT_TOL = 2, 1e-6  # noise-free check per rig: rad and m
#: (handeye method, OpenCV method, robot-world?)
PAIRS = [
    ("tsai_lenz", "TSAI", False), ("park_martin", "PARK", False), ("horaud_dornaika", "HORAUD", False),
    ("andreff", "ANDREFF", False), ("daniilidis", "DANIILIDIS", False), ("chou_kamel", "HORAUD", False),
    ("shah", "SHAH", True), ("li", "LI", True),
]
#: Methods that differ from OpenCV's only by the direction of the motions (direction_probe).
DIRECTION_ONLY = [("park_martin", "PARK"), ("horaud_dornaika", "HORAUD"), ("daniilidis", "DANIILIDIS")]
MATCH = 1e-6  # "gives OpenCV's X": within this many deg and mm


@dataclass(frozen=True)
class Rig:
    """One rig of the family; lengths in metres, noise per component (rad, m)."""

    name: str
    setup: str = "eye_in_hand"
    poses: int = 10
    rotation_deg: float = 45.0
    translation_m: float = 0.3
    offset_m: float = 0.1
    distance_m: float = 0.5
    camera_noise: Tuple[float, float] = (0.002, 0.005)
    robot_noise: Tuple[float, float] = (0.001, 0.001)
    opencv_protocol: bool = False

    def describe(self) -> str:
        if self.opencv_protocol:
            return "OpenCV's test protocol (benchmarks/accuracy_vs_opencv.py)"
        return (f"{self.poses} poses, rotations +-{self.rotation_deg:g} deg, translations +-{self.translation_m:g} m, "
                f"offset {self.offset_m:g} m, distance {self.distance_m:g} m, camera noise "
                f"{1e3 * self.camera_noise[0]:g} mrad / {1e3 * self.camera_noise[1]:g} mm, robot noise "
                f"{1e3 * self.robot_noise[0]:g} mrad / {1e3 * self.robot_noise[1]:g} mm")


BASE = Rig("base")
#: The family, one variation of the base rig at a time (plus two combinations and OpenCV's protocol).
VARIATIONS = [
    BASE,
    Rig("opencv protocol", opencv_protocol=True),
    replace(BASE, name="rotation 10 deg", rotation_deg=10.0),
    replace(BASE, name="rotation 90 deg", rotation_deg=90.0),
    replace(BASE, name="translation 0.05 m", translation_m=0.05),
    replace(BASE, name="translation 1 m", translation_m=1.0),
    replace(BASE, name="rotation 10 deg, translation 1 m", rotation_deg=10.0, translation_m=1.0),
    replace(BASE, name="rotation 90 deg, translation 0.05 m", rotation_deg=90.0, translation_m=0.05),
    replace(BASE, name="offset 0.02 m", offset_m=0.02),
    replace(BASE, name="offset 0.5 m", offset_m=0.5),
    replace(BASE, name="distance 0.3 m", distance_m=0.3),
    replace(BASE, name="distance 2 m", distance_m=2.0),
    replace(BASE, name="camera noise only", robot_noise=(1e-4, 1e-4)),
    replace(BASE, name="robot noise dominant", camera_noise=(2e-4, 5e-4), robot_noise=(0.002, 0.002)),
    replace(BASE, name="rotation noise dominant", camera_noise=(0.005, 5e-4), robot_noise=(0.002, 2e-4)),
    replace(BASE, name="translation noise dominant", camera_noise=(2e-4, 0.01), robot_noise=(1e-4, 0.002)),
    replace(BASE, name="5 poses", poses=5),
    replace(BASE, name="30 poses", poses=30),
]
RIGS = [replace(rig, setup=setup) for setup in handeye.SETUPS for rig in VARIATIONS]


# ---------------------------------------------------------------- the rigs

def exp_so3(w: np.ndarray) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(w, dtype=np.float64).reshape(3, 1))[0]


def random_rotation(rng) -> np.ndarray:
    """Uniformly distributed on SO(3) (a normalised Gaussian quaternion)."""
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def random_unit(rng) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def perturb(rng, T: np.ndarray, noise: Tuple[float, float]) -> np.ndarray:
    """[Exp(w) R, t + e] with w, e Gaussian per component (noise = (rad, m))."""
    return transform(exp_so3(rng.normal(0.0, noise[0], 3)) @ T[:3, :3], T[:3, 3] + rng.normal(0.0, noise[1], 3))


def generate(rig: Rig, rng, noise: bool = True):
    """(base_T_flange (N,4,4), camera_T_target (N,4,4), X, Y) of one trial (module docstring)."""
    if rig.opencv_protocol:
        return simulate(rng, rig.setup, noise=noise)
    hand = transform(random_rotation(rng), rig.offset_m * random_unit(rng))
    flange0 = transform(random_rotation(rng), np.array([0.6, 0.0, 0.4]))
    camera0 = transform(random_rotation(rng), np.array([0.0, 0.0, rig.distance_m]))
    if rig.setup == "eye_in_hand":
        X, Y = hand, flange0 @ hand @ camera0
    else:
        X, Y = flange0 @ hand @ inv(camera0), hand
    robot, camera = np.empty((rig.poses, 4, 4)), np.empty((rig.poses, 4, 4))
    for i in range(rig.poses):
        turn = exp_so3(random_unit(rng) * np.radians(rng.uniform(-rig.rotation_deg, rig.rotation_deg)))
        shift = rng.uniform(-rig.translation_m, rig.translation_m, 3)
        flange = transform(turn @ flange0[:3, :3], flange0[:3, 3] + shift)
        cam = inv(X) @ inv(flange) @ Y if rig.setup == "eye_in_hand" else inv(X) @ flange @ Y
        if noise:
            cam, flange = perturb(rng, cam, rig.camera_noise), perturb(rng, flange, rig.robot_noise)
        robot[i], camera[i] = flange, cam
    return robot, camera, X, Y


def rig_seed(seed: int, rig: Rig, trial: int, extra: int = 1) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(f"{rig.setup} {rig.name}".encode()), trial, extra])


# ---------------------------------------------------------------- the two libraries

def run_handeye(name: str, robot_world: bool, rig: Rig, robot, camera, check: bool = True):
    """(X, Y or None) of handeye's method on the poses (check=False: without the convention and unit
    checks, as OpenCV has none)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)  # advice; the study measures it
        cal = handeye.calibrate(robot, camera, setup=rig.setup, method=name, pairs="all", check=check)
    return cal.X, (cal.Y if robot_world else None)


def run_opencv(ocv: str, robot_world: bool, cv_in: dict):
    """(X, Y or None) of OpenCV's method on the same poses (accuracy_vs_opencv.opencv_inputs)."""
    if robot_world:
        R_b2w, t_b2w, R_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(
            *cv_in["target2cam"], *cv_in["base2gripper"], method=getattr(cv2, f"CALIB_ROBOT_WORLD_HAND_EYE_{ocv}"))
        return inv(transform(R_g2c, t_g2c)), inv(transform(R_b2w, t_b2w))
    R, t = cv2.calibrateHandEye(*cv_in["gripper2base"], *cv_in["target2cam"],
                                method=getattr(cv2, f"CALIB_HAND_EYE_{ocv}"))
    X = transform(R, t)
    if np.array_equal(X, np.eye(4)):  # OpenCV's initial value: its TSAI kept fewer than two motions
        raise RuntimeError("OpenCV returned its initial identity")
    return X, None


def errors_of(run, args: tuple, truth_x, truth_y, estimates: Optional[dict] = None, key=None) -> np.ndarray:
    """[[X rot deg, X trans mm], [Y rot, Y trans]] of run(*args); NaN for a failure or no Y. The estimate of X
    goes to estimates[key] if given."""
    out = np.full((2, 2), np.nan)
    try:
        X, Y = run(*args)
    except Exception:  # noqa: BLE001 -- a failure is counted, whatever it is
        return out
    out[0] = error(X, truth_x)
    if Y is not None:
        out[1] = error(Y, truth_y)
    if estimates is not None:
        estimates[key] = X
    return out


def run_trial(rig: Rig, robot, camera, X, Y, estimates: Optional[dict] = None) -> Dict[Tuple[str, str], np.ndarray]:
    """{(library, handeye name): errors_of(...)} for every pair of PAIRS; estimates (if given) receives
    {(library, handeye name): X estimate} of the runs that did not fail."""
    cv_in = opencv_inputs(rig.setup, robot, camera)
    out, opencv_done, opencv_x = {}, {}, {}
    for name, ocv, robot_world in PAIRS:
        out[("handeye", name)] = errors_of(run_handeye, (name, robot_world, rig, robot, camera), X, Y,
                                           estimates, ("handeye", name))
        if ocv not in opencv_done:  # HORAUD serves two rows; run it once
            opencv_done[ocv] = errors_of(run_opencv, (ocv, robot_world, cv_in), X, Y, opencv_x, ocv)
        out[("OpenCV", name)] = opencv_done[ocv]
        if estimates is not None and ocv in opencv_x:
            estimates[("OpenCV", name)] = opencv_x[ocv]
    return out


def direction_probe(rig: Rig, robot, camera, estimates: dict) -> Dict[str, bool]:
    """{name: handeye's method on the poses in reverse order gives OpenCV's X} for DIRECTION_ONLY (reversed,
    handeye's motions inv(T_i) T_j are OpenCV's inv(T_j) T_i); estimates are run_trial's."""
    out = {}
    for name, _ in DIRECTION_ONLY:
        theirs = estimates.get(("OpenCV", name))
        try:
            ours = run_handeye(name, False, rig, robot[::-1].copy(), camera[::-1].copy())[0]
        except Exception:  # noqa: BLE001
            ours = None
        out[name] = ours is not None and theirs is not None and max(handeye.transform_difference(ours, theirs)) <= MATCH
    return out


def check_exact(seed: int) -> List[str]:
    """Every method of both libraries recovers X (and Y) on noise-free versions of every rig, else abort;
    OpenCV's refusals (an exception or its initial identity) are not counted as misses but returned,
    as "setup rig: OpenCV METHOD", sorted."""
    bad, refused = [], set()
    for rig in RIGS:
        for trial in range(EXACT_TRIALS):
            robot, camera, X, Y = generate(rig, rig_seed(seed, rig, trial, extra=0), noise=False)
            for (lib, name), errs in run_trial(rig, robot, camera, X, Y).items():
                robot_world = dict((n, w) for n, _, w in PAIRS)[name]
                errs = errs if robot_world else errs[:1]
                if lib == "OpenCV" and np.isnan(errs).all():  # a refusal is counted in the trials, not here
                    refused.add(f"{rig.setup} {rig.name}: OpenCV {dict((n, o) for n, o, _ in PAIRS)[name]}")
                    continue
                errs = np.nan_to_num(errs, nan=np.inf)
                rot, trans = np.radians(errs[:, 0].max()), errs[:, 1].max() / 1000
                if not (rot <= EXACT_TOL and trans <= EXACT_TOL):
                    bad.append(f"  {rig.setup} {rig.name}, trial {trial}, {lib} {name}: {rot:.1e} rad, {trans:.1e} m")
    for line in sorted(refused):
        print(f"exact data, {line} fails (exception or its initial identity)")
    if bad:
        sys.exit(f"ABORT: on noise-free rigs these do not recover the truth within {EXACT_TOL:g} rad / m "
                 "(inf = a failure); a convention is mapped wrongly or a method is broken:\n" + "\n".join(bad))
    print(f"exact data: every method of both libraries recovers X (and Y) within {EXACT_TOL:g} rad / m on "
          f"{EXACT_TRIALS} noise-free trials of each of the {len(RIGS)} rigs")
    return sorted(refused)


# ---------------------------------------------------------------- statistics and report

def stats(samples: np.ndarray):
    """(failures, rot median, rot p95, trans median, trans p95) of (trials, 2) errors, NaN = failure."""
    ok = samples[~np.isnan(samples).any(axis=1)]
    if len(ok) == 0:
        return len(samples), np.nan, np.nan, np.nan, np.nan
    (r50, t50), (r95, t95) = np.percentile(ok, [50, 95], axis=0)
    return len(samples) - len(ok), r50, r95, t50, t95


@dataclass
class Row:
    """One (rig, solver, X or Y) comparison."""

    rig: Rig
    name: str
    ocv: str
    which: str  # "X" or "Y"
    ours: tuple  # stats()
    theirs: tuple

    @property
    def ratios(self) -> Tuple[float, float, float, float]:
        """handeye/OpenCV of rotation median, rotation p95, translation median, translation p95."""
        return tuple(a / b for a, b in zip(self.ours[1:], self.theirs[1:]))

    @property
    def opencv_failed(self) -> bool:
        """OpenCV failed in every trial (and handeye did not): no ratio, handeye is the better."""
        return self.theirs[0] > self.ours[0] and not np.isfinite(self.theirs[1])

    @property
    def median_ok(self) -> bool:
        if self.opencv_failed:
            return True
        r = self.ratios
        return r[0] <= RATIO_LIMIT and r[2] <= RATIO_LIMIT and self.ours[0] <= self.theirs[0]  # NaN is False


def collect(results: Dict[Rig, Dict[Tuple[str, str], np.ndarray]]) -> List[Row]:
    rows = []
    for rig, per in results.items():
        for name, ocv, robot_world in PAIRS:
            for k, which in enumerate("XY" if robot_world else "X"):
                rows.append(Row(rig, name, ocv, which, stats(per[("handeye", name)][:, k]),
                                stats(per[("OpenCV", name)][:, k])))
    return rows


def fmt(v: float) -> str:
    return f"{v:.3g}" if np.isfinite(v) else "nan"


def detail_table(rows: List[Row]) -> List[str]:
    lines = ["| setup | rig | handeye | OpenCV | rotation median (deg) | rotation p95 (deg) | translation median (mm) "
             "| translation p95 (mm) | failures |", "|---|---|---|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        cells = [f"{fmt(a)} / {fmt(b)} ({q:.2f})" for a, b, q in zip(r.ours[1:], r.theirs[1:], r.ratios)]
        label = r.name if r.which == "X" else f"{r.name} (Y)"
        lines.append(f"| {r.rig.setup} | {r.rig.name} | {label} | {r.ocv} | " + " | ".join(cells)
                     + f" | {r.ours[0]} / {r.theirs[0]} |")
    return lines


def ratio_matrix(rows: List[Row]) -> List[str]:
    """Rigs down, solvers across; cells: median ratio rotation / translation, bold above the limit."""
    columns = [(name, which) for name, _, rw in PAIRS for which in ("XY" if rw else "X")]
    head = [name if which == "X" else f"{name} Y" for name, which in columns]
    lines = ["| setup | rig | " + " | ".join(head) + " |", "|---|---|" + "---:|" * len(columns)]
    by_key = {(r.rig, r.name, r.which): r for r in rows}
    for rig in RIGS:
        cells = []
        for name, which in columns:
            r = by_key.get((rig, name, which))
            if r is None:
                cells.append("-")
                continue
            text = "OpenCV fails" if r.opencv_failed else f"{r.ratios[0]:.2f} / {r.ratios[2]:.2f}"
            cells.append(text if r.median_ok else f"**{text}**")
        lines.append(f"| {rig.setup} | {rig.name} | " + " | ".join(cells) + " |")
    return lines


def summary_table(rows: List[Row]) -> List[str]:
    lines = ["| handeye | OpenCV | worst rotation median ratio (rig) | worst translation median ratio (rig) "
             "| worst p95 ratio, rotation / translation | failures (handeye / OpenCV) | target |",
             "|---|---|---|---|---|---:|---|"]
    for name, ocv, robot_world in PAIRS:
        for which in ("XY" if robot_world else "X"):
            mine = [r for r in rows if r.name == name and r.which == which]
            compared = [r for r in mine if not r.opencv_failed]
            if not compared:
                continue
            rot = max(compared, key=lambda r: np.nan_to_num(r.ratios[0], nan=np.inf))
            trans = max(compared, key=lambda r: np.nan_to_num(r.ratios[2], nan=np.inf))
            p95 = (max(r.ratios[1] for r in compared), max(r.ratios[3] for r in compared))
            fails = (sum(r.ours[0] for r in mine), sum(r.theirs[0] for r in mine))
            holds = all(r.median_ok for r in mine)
            label = name if which == "X" else f"{name} (Y)"
            lines.append(f"| {label} | {ocv} | {rot.ratios[0]:.2f} ({rot.rig.setup}, {rot.rig.name}) | "
                         f"{trans.ratios[2]:.2f} ({trans.rig.setup}, {trans.rig.name}) | {p95[0]:.2f} / {p95[1]:.2f} | "
                         f"{fails[0]} / {fails[1]} | {'holds' if holds else '**missed**'} |")
    return lines


def ratio_range(rows: List[Row], names, k: int) -> Tuple[float, float]:
    """(lowest, highest) ratio k (0 rotation median, 2 translation median) of X over rows of the named solvers."""
    values = [r.ratios[k] for r in rows if r.name in names and r.which == "X" and not r.opencv_failed]
    return min(values), max(values)


def notes(rows: List[Row], probes: Dict[str, List[bool]]) -> List[str]:
    """What each solver does differently from OpenCV's, every figure from this run."""
    out = ["Notes (every figure measured in this run):", ""]
    same = [f"{name} {sum(v)} of {len(v)}" for name, v in probes.items()]
    first = [n for n, _ in DIRECTION_ONLY]
    lo, hi = ratio_range(rows, first[:2], 2)
    out.append(
        "- Motions: both libraries form every pair i < j of the poses they are given, handeye A = inv(T_i) T_j, "
        "OpenCV the inverse motion inv(T_j) T_i. Given the poses in reverse order (which turns one direction into "
        f"the other), handeye gives OpenCV's X within {MATCH:g} deg / {MATCH:g} mm in " + ", ".join(same) + " trials. "
        "The direction moves only the translation least squares of the rotation-first methods (not daniilidis, "
        "whose system is invariant); with the poses drawn independently, reversing their order does not change "
        "their distribution, so neither direction is the more accurate, and the translation ratios of "
        f"{' and '.join(first[:2])} ({lo:.2f} to {hi:.2f} over the family) are sampling spread of that kind.")
    tsai = [r for r in rows if r.name == "tsai_lenz"]
    failed = sum(r.theirs[0] for r in tsai)
    where = sorted({f"{r.rig.setup} {r.rig.name}" for r in tsai if r.theirs[0] > 0})
    out.append(
        "- tsai_lenz / TSAI: OpenCV 5.1's TSAI leaves out every motion whose robot or camera rotation has "
        "2 sin(theta/2) outside [0.3, 1.7] (about 17 to 116 deg); handeye keeps them all. OpenCV's TSAI failed in "
        f"{failed} trials (fewer than two motions left; it returns its initial identity)"
        + (f", on {'; '.join(where)}" if where else "") + ".")
    lo_r, hi_r = ratio_range(rows, ["chou_kamel"], 0)
    out.append(
        "- chou_kamel / HORAUD: OpenCV has no Chou-Kamel; HORAUD is the nearest, its per-motion matrix "
        "L(q_A) - R(q_B) being chou_kamel's antisymmetric one with a_0 - b_0 (zero for a congruent pair) on its "
        f"diagonal, and the same translation step. Rotation ratios {lo_r:.2f} to {hi_r:.2f}.")
    lo_r, hi_r = ratio_range(rows, ["andreff"], 0)
    lo_t, hi_t = ratio_range(rows, ["andreff"], 2)
    out.append(
        "- andreff / ANDREFF: the same joint Kronecker system, weighted differently. OpenCV solves it in the "
        "caller's units; handeye weighs the rotation rows and the translation rows each by the inverse of its "
        "own residual noise (per degree of freedom, re-weighted until the weight settles), then refits the "
        f"translation with the projected rotation. Ratios over the family: rotation {lo_r:.2f} to {hi_r:.2f}, "
        f"translation {lo_t:.2f} to {hi_t:.2f}.")
    out.append(
        "- shah / SHAH, li / LI: the same computation on the same absolute poses (handeye hands them the "
        "equation in OpenCV's orientation); the ratios are 1.00 to rounding.")
    return out


def report(info: dict, rows: List[Row], args, seconds: float, probes: Dict[str, List[bool]]) -> str:
    lines = [
        f"Machine: {info['cpu']}, {info['cores']} cores, {info['os']}  ",
        f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}, handeye {info['handeye']}; "
        f"{info['date']}  ",
        f"`python benchmarks/classical_parity.py{' --quick' if args.quick else ''}`: {args.trials} trials per rig, "
        f"seed {args.seed}, {len(RIGS)} rigs, {seconds:.0f} s. Both libraries get the same poses and form every pair "
        "i < j (handeye inv(T_i) T_j, OpenCV the inverse motion); errors of X (and Y) against the truth. "
        f"Target: on every rig, median ratio handeye/OpenCV <= {RATIO_LIMIT:.2f} in rotation and in translation "
        "and no more failures than OpenCV.",
        "",
        f"Base rig: {BASE.describe()}. Each other rig changes what its name says (noise rigs, camera / robot: "
        + "; ".join(f"{r.name} {1e3 * r.camera_noise[0]:g} mrad {1e3 * r.camera_noise[1]:g} mm / "
                    f"{1e3 * r.robot_noise[0]:g} mrad {1e3 * r.robot_noise[1]:g} mm"
                    for r in VARIATIONS if "noise" in r.name) + ").",
        "",
        "Per solver, over the family:",
        "",
        *summary_table(rows),
        "",
        "Median ratios handeye/OpenCV, rotation / translation (bold: above the target):",
        "",
        *ratio_matrix(rows),
        "",
        *notes(rows, probes),
        "",
        "The base rig and OpenCV's protocol in full (handeye / OpenCV (ratio)):",
        "",
        *detail_table([r for r in rows if r.rig.name in (BASE.name, "opencv protocol")]),
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--trials", type=int, default=300, help="trials per rig (default 300)")
    parser.add_argument("--quick", action="store_true", help="40 trials per rig")
    parser.add_argument("--seed", type=int, default=2024, help="seed (default 2024)")
    parser.add_argument("--rigs", default=None, help="only rigs whose name contains this text")
    parser.add_argument("--write-docs", action="store_true", help="replace the marked section in docs/results.md")
    args = parser.parse_args(argv)
    if args.quick:
        args.trials = 40
    if args.rigs and args.write_docs:
        parser.error("--write-docs needs the whole family (no --rigs)")

    check_exact(args.seed)
    chosen = [rig for rig in RIGS if not args.rigs or args.rigs in rig.name]
    t0 = time.perf_counter()
    results, probes = {}, {}
    for rig in progress(chosen, label="classical_parity: rigs"):
        per = {}
        for trial in range(args.trials):
            robot, camera, X, Y = generate(rig, rig_seed(args.seed, rig, trial))
            estimates = {}
            for key, errs in run_trial(rig, robot, camera, X, Y, estimates).items():
                per.setdefault(key, np.empty((args.trials, 2, 2)))[trial] = errs
            for name, same in direction_probe(rig, robot, camera, estimates).items():
                probes.setdefault(name, []).append(same)
        results[rig] = per
    seconds = time.perf_counter() - t0
    rows = collect(results)
    print("\n".join(detail_table(rows)))
    print()
    text = report(machine(), rows, args, seconds, probes)
    print(text)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", START, END, text, "Classical solvers against OpenCV on a family "
                        "of rigs", create=True)
        print(f"\nUpdated {ROOT / 'docs' / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
