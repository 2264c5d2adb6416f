"""Monte-Carlo check of the refinement's uncertainty (the default `calibrate`): for several
rig geometries and noise levels, one fixed rig is measured many times with fresh noise; the sigma
the refinement reports for each of X's six components (rotation about x, y, z in X's frame;
translation x, y, z) is compared with the empirical spread of its estimates around the true X.
A ratio of 1 means the reported error bar is right; the target is 0.8 to 1.25.

Noise: camera poses get a rotation perturbation on the left (camera frame) and a translation
perturbation, N(0, sigma^2) per axis; "robot noise" adds a fifth of that to the robot poses (the
refinement models it through each pose's lever arm). The reported sigma includes the small-sample
widening for noise estimated from the residuals (docs/methods.md), so ratios slightly above 1 are
expected with few poses.

    python benchmarks/covariance_validation.py [--quick] [--write-docs]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import handeye
import numpy as np
from _common import machine, replace_section
from handeye.progress import progress
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parent.parent


def pose(rot: Rotation, t) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rot.as_matrix()
    m[:3, 3] = t
    return m


def perturb(m: np.ndarray, rng, sr: float, st: float) -> np.ndarray:
    out = m.copy()
    out[:3, :3] = Rotation.from_rotvec(rng.normal(0, sr, 3)).as_matrix() @ m[:3, :3]
    out[:3, 3] += rng.normal(0, st, 3)
    return out


def rig(kind: str, n: int, setup: str, rng):
    """Robot poses and exact camera poses for a true X (and target pose)."""
    x = pose(Rotation.random(random_state=rng), rng.normal(0, 0.1, 3))
    fixed = pose(Rotation.random(random_state=rng), rng.normal(0, 0.5, 3))
    if kind == "random":
        robot = [pose(Rotation.random(random_state=rng), rng.normal(0, 0.3, 3)) for _ in range(n)]
    else:  # narrow: rotations within about 30 deg of one orientation, as on a real cell
        base = Rotation.random(random_state=rng)
        robot = [pose(base * Rotation.from_rotvec(rng.normal(0, 0.3, 3)), rng.normal(0, 0.2, 3)) for _ in range(n)]
    robot = np.array(robot)
    flange = robot if setup == "eye_in_hand" else np.linalg.inv(robot)
    camera = np.array([np.linalg.inv(x) @ np.linalg.inv(f) @ fixed for f in flange])
    return robot, camera, x


def errors_of(x_est: np.ndarray, x_true: np.ndarray) -> np.ndarray:
    """Rotation of X_true^-1 X_est as a rotation vector (X's frame), then the translation error."""
    d = np.linalg.inv(x_true) @ x_est
    return np.concatenate([Rotation.from_matrix(d[:3, :3]).as_rotvec(), x_est[:3, 3] - x_true[:3, 3]])


def cell(kind, n, setup, noise, robot_noise, trials, seed):
    rng = np.random.default_rng(seed)
    robot, camera, x = rig(kind, n, setup, rng)
    errs, sigmas = [], []
    for _ in range(trials):
        cam = np.array([perturb(c, rng, noise, noise) for c in camera])
        rob = np.array([perturb(r, rng, noise / 5, noise / 5) for r in robot]) if robot_noise else robot
        cal = handeye.calibrate(rob, cam, setup=setup, refine=True)
        errs.append(errors_of(cal.X, x))
        sigmas.append(np.sqrt(np.diag(cal.covariance)))
    empirical = np.sqrt(np.mean(np.square(errs), axis=0))
    predicted = np.sqrt(np.mean(np.square(sigmas), axis=0))
    return predicted / empirical


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="60 trials per cell instead of 300")
    parser.add_argument("--write-docs", action="store_true")
    args = parser.parse_args()
    trials = 60 if args.quick else 300
    rows = []
    cases = [
        ("random", 10, "eye_in_hand"), ("random", 30, "eye_in_hand"), ("narrow", 20, "eye_in_hand"),
        ("random", 15, "eye_to_hand"), ("narrow", 20, "eye_to_hand"),
    ]
    grid = [(kind, n, setup, noise, robot_noise) for kind, n, setup in cases
            for noise in (2.5e-4, 1e-3, 4e-3) for robot_noise in (False, True)]
    for seed, (kind, n, setup, noise, robot_noise) in enumerate(progress(grid, label="covariance_validation"), 1):
        ratio = cell(kind, n, setup, noise, robot_noise, trials, seed)
        ok = bool(np.all((ratio >= 0.8) & (ratio <= 1.25)))
        rows.append((kind, n, setup, noise, robot_noise, ratio, ok))
        print(kind, n, setup, noise, robot_noise, np.round(ratio, 3), "ok" if ok else "OUTSIDE", flush=True)
    info = machine()
    lines = [
        f"Measured {info['date']}, handeye {info['handeye']}; `python benchmarks/covariance_validation.py"
        f"{' --quick' if args.quick else ''}`, {trials} noise draws per row on one fixed rig. Ratio of the "
        "reported sigma (RMS over draws) to the empirical RMS error, per component of X: rotation about x, y, z "
        "(X's frame), translation x, y, z. Target 0.8 to 1.25.",
        "",
        "| rig | poses | setup | camera noise (mrad, mm) | robot noise | rot x | rot y | rot z | t x | t y | t z | |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for kind, n, setup, noise, robot_noise, ratio, ok in rows:
        cells = " | ".join(f"{r:.2f}" for r in ratio)
        lines.append(f"| {kind} | {n} | {setup} | {noise * 1e3:g} | {'1/5 of camera' if robot_noise else 'none'} | "
                     f"{cells} | {'within' if ok else 'OUTSIDE'} |")
    inside = sum(r[-1] for r in rows)
    lines += ["", f"{inside} of {len(rows)} rows have every component within 0.8 to 1.25."]
    body = "\n".join(lines)
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- covariance_validation:start -->",
                        "<!-- covariance_validation:end -->", body,
                        "Refinement: reported uncertainty against Monte-Carlo spread", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
