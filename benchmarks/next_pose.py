"""Next best pose: how many robot poses each way of choosing them needs for a given error of X, in
simulation against the truth (handeye.suggest_poses, docs/next_pose.md).

Per trial, a seeded cell (handeye.sim.Cell: anisotropic camera noise 0.05/0.02 deg and 0.2/1.0 mm
across/along the optical axis, robot noise 0.02 deg and 0.2 mm) and a pool of candidate robot poses
around its start pose (handeye.candidate_poses: rotations about the flange axes by angles uniform
up to the range, shifts up to +-10 cm). Every strategy's poses are measured by the same cell and
calibrated with the default handeye.calibrate; the error of X is against the truth.

- random k: the first k of a random order of the pool;
- guided k: the first 3 of that random order, then one pose at a time chosen by
  handeye.suggest_poses from the poses measured so far (until they determine X, the next random
  pose);
- axes k: the same 3, then one pose at a time that best spreads the rotation axes alone: the pose
  maximising the smallest eigenvalue of the axis scatter sum(v v^T) of all robot motions, v the
  vector part of the motion's quaternion (sin(angle/2) times the axis, the scatter behind
  Calibration.observability's axis spread): large rotations about every axis, with no noise model
  and no uncertainty;
- easy_handeye 17: easy_handeye's fixed pattern around the start pose (+-25 and +-12.5 deg about
  each flange axis, five shifts), handeye.easy_handeye_poses;
- best 6 (reference): the six +-25 deg poses of that pattern, the symmetric design a planner would
  aim for in this region.

OpenCV's cv2.calibrateHandEye (TSAI) is run on the same guided, random and easy_handeye poses too:
the choice of poses helps any solver. Medians over trials; targets of issue 17: 6 guided poses reach
the error of 12 random ones; 8 guided beat easy_handeye's 17; spreading the axes alone needs 8 for
the 12-random error, not 6.

    python benchmarks/next_pose.py [--trials N] [--quick] [--write-docs]
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import cv2
import handeye
import numpy as np
from _common import machine, replace_section
from handeye.progress import progress

ROOT = Path(__file__).resolve().parent.parent
STRATEGIES = ["random 6", "random 12", "guided 6", "guided 8", "axes 6", "axes 8", "easy_handeye 17", "best 6"]
#: Pools: (name, rotation range deg, translation range mm, pivot on the target).
POOLS = [("+-25 deg, +-10 cm about the flange (easy_handeye's region)", 25.0, 100.0, False),
         ("+-45 deg, +-10 cm about the target", 45.0, 100.0, True)]
#: Camera noise: (name, keyword arguments of handeye.sim.Cell). The isotropic one has the same mean
#: variance as the realistic one in rotation and translation; it is the case the refinement's noise
#: model below 12 poses (one rotation and one translation variance) describes exactly.
NOISE = [("realistic: 0.05/0.02 deg, 0.2/1.0 mm across/along the optical axis", {}),
         ("isotropic: 0.042 deg, 0.61 mm", {"camera_noise_deg": (0.042, 0.042), "camera_noise_mm": (0.61, 0.61)})]
POOL_SIZE = 300
START = 3


def error(x, truth):
    return handeye.transform_difference(x, truth)


def calibrate(robot, camera, setup):
    try:
        return handeye.calibrate(robot, camera, setup=setup).X
    except handeye.HandEyeError:
        return None


def opencv(robot, camera, setup):
    """cv2.calibrateHandEye (TSAI) on the same poses (gripper2base = base_T_flange, or its inverse
    eye-to-hand; target2cam = camera_T_target)."""
    g = robot if setup == "eye_in_hand" else np.linalg.inv(robot)
    r, t = cv2.calibrateHandEye(list(g[:, :3, :3]), list(g[:, :3, 3]), list(camera[:, :3, :3]),
                                list(camera[:, :3, 3]), method=cv2.CALIB_HAND_EYE_TSAI)
    x = np.eye(4)
    x[:3, :3], x[:3, 3] = r, np.ravel(t)
    return x if np.all(np.isfinite(x)) else None


def axis_spread(robot, setup):
    """Smallest eigenvalue of sum(v v^T) over the robot motions A_ij = inv(M_i) M_j of each stack of
    poses (C, N, 4, 4) (M = base_T_flange eye-in-hand, its inverse eye-to-hand), v the vector part of
    A_ij's quaternion: sin(angle/2) times the unit axis."""
    g = robot if setup == "eye_in_hand" else np.linalg.inv(robot)
    n = g.shape[1]
    i, j = np.triu_indices(n, 1)
    rel = np.linalg.inv(g[:, i]) @ g[:, j]  # (C, M, 4, 4)
    r = rel[..., :3, :3]
    v = np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], axis=-1)
    angle = np.arccos(np.clip((np.trace(r, axis1=-2, axis2=-1) - 1) / 2, -1, 1))
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    unit = np.where(norm > 1e-12, v / np.maximum(norm, 1e-12), 0.0)
    q = unit * np.sin(angle / 2)[..., None]
    scatter = np.einsum("cmi,cmj->cij", q, q)
    return np.linalg.eigvalsh(scatter)[:, 0]


def trial(seed, setup, pool_spec, noise):
    _, rotation, translation, about_target = pool_spec
    cell = handeye.sim.Cell(seed, setup, **noise)
    start = cell.start()
    pivot = None
    if about_target:
        view = cell.camera_T_target(start)
        pivot = handeye.plan.target_pivot(setup, cell.X, view) if setup == "eye_in_hand" else cell.Y[:3, 3]
    pool = handeye.candidate_poses(start, rotation_deg=rotation, translation_mm=translation, count=POOL_SIZE,
                                   seed=seed, pivot=pivot)
    order = np.random.default_rng(seed).permutation(POOL_SIZE)
    measured = {}

    def measure(i):
        if i not in measured:
            measured[i] = cell.measure(pool[i])
        return measured[i]

    def arrays(indices):
        pairs = [measure(i) for i in indices]
        return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])

    picks = {"random 6": list(order[:6]), "random 12": list(order[:12])}
    guided = list(order[:START])
    while len(guided) < 8:
        robot, camera = arrays(guided)
        try:
            guided.append(int(handeye.suggest_poses(robot, camera, pool, setup=setup).indices[0]))
        except handeye.HandEyeError:
            guided.append(int(next(i for i in order if i not in guided)))
        if len(guided) == 6:
            picks["guided 6"] = list(guided)
    picks["guided 8"] = guided
    axes = list(order[:START])
    while len(axes) < 8:
        stacks = np.stack([pool[axes + [j]] for j in range(POOL_SIZE)])
        score = axis_spread(stacks, setup)
        score[axes] = -np.inf
        axes.append(int(np.argmax(score)))
        if len(axes) == 6:
            picks["axes 6"] = list(axes)
    picks["axes 8"] = axes
    out, out_cv = {}, {}
    for name, indices in picks.items():
        robot, camera = arrays(indices)
        x = calibrate(robot, camera, setup)
        out[name] = error(x, cell.X) if x is not None else (np.nan, np.nan)
        if name in ("random 12", "guided 6", "guided 8"):
            xc = opencv(robot, camera, setup)
            out_cv[name] = error(xc, cell.X) if xc is not None else (np.nan, np.nan)
    easy = handeye.easy_handeye_poses(start)
    pairs = [cell.measure(p) for p in easy]
    robot, camera = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
    for name, sel in (("easy_handeye 17", slice(None)), ("best 6", slice(0, 6))):
        x = calibrate(robot[sel], camera[sel], setup)
        out[name] = error(x, cell.X) if x is not None else (np.nan, np.nan)
    xc = opencv(robot, camera, setup)
    out_cv["easy_handeye 17"] = error(xc, cell.X) if xc is not None else (np.nan, np.nan)
    return out, out_cv


def summarise(results):
    """{strategy: (median rot, median trans, p90 rot, p90 trans, refused)}."""
    table = {}
    for name in results[0]:
        v = np.array([r[name] for r in results], dtype=float)
        ok = np.all(np.isfinite(v), axis=1)
        w = v[ok] if ok.any() else np.full((1, 2), np.nan)
        table[name] = (*np.median(w, axis=0), *np.percentile(w, 90, axis=0), int(np.sum(~ok)))
    return table


def verdicts(t):
    def le(a, b):
        return t[a][0] <= t[b][0] and t[a][1] <= t[b][1]
    return [
        ("6 guided poses reach the error of 12 random ones (rotation and translation medians)",
         le("guided 6", "random 12")),
        ("8 guided poses beat easy_handeye's 17-pose pattern", le("guided 8", "easy_handeye 17")),
        ("spreading the rotation axes alone does not reach the 12-random error with 6 poses",
         not le("axes 6", "random 12")),
        ("... and does with 8", le("axes 8", "random 12")),
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=None, help="trials per setup and pool (default 150)")
    parser.add_argument("--quick", action="store_true", help="30 trials per setup and pool")
    parser.add_argument("--write-docs", action="store_true")
    args = parser.parse_args()
    trials = args.trials or (30 if args.quick else 150)
    setups = ("eye_in_hand", "eye_to_hand")
    configs = [(n, p) for n in range(len(NOISE)) for p in range(len(POOLS))]
    jobs = [(c, s, t) for c in configs for s in setups for t in range(trials)]
    results = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        for (n, p), s, t in progress(jobs, label="next_pose"):
            seed = 10_000 * (p + 1) + 1000 * setups.index(s) + t  # the same rigs and pools for both noises
            results.setdefault((n, p, s), []).append(trial(seed, s, POOLS[p], NOISE[n][1]))
    info = machine()
    lines = [
        f"Measured {info['date']}, handeye {info['handeye']}, OpenCV {info['opencv']}; "
        f"`python benchmarks/next_pose.py{' --quick' if args.quick else ''}"
        f"{f' --trials {args.trials}' if args.trials else ''}`, {trials} seeded trials per setup and pool, "
        f"pools of {POOL_SIZE} candidates, guided and axes runs start from {START} random pool poses. Error of X "
        "against the truth, median (90th percentile) over trials, calibrated with the default handeye.calibrate; "
        "the OpenCV columns are cv2.calibrateHandEye (TSAI) on the same poses.",
        "",
    ]
    summary = []
    for n, p in configs:
        for s in setups:
            t = summarise([r[0] for r in results[(n, p, s)]])
            cv = summarise([r[1] for r in results[(n, p, s)]])
            summary.append((NOISE[n][0].split(":")[0], POOLS[p][0].split(" (")[0], s, verdicts(t)))
            lines += [f"**{s}, camera noise {NOISE[n][0]}, pool {POOLS[p][0]}**", "",
                      "| poses | rotation deg | translation mm | refused | OpenCV TSAI rotation deg | "
                      "OpenCV TSAI translation mm |", "|---|---:|---:|---:|---:|---:|"]
            for name in STRATEGIES:
                m = t[name]
                c = cv.get(name)
                cv_cells = (f"{c[0]:.4f} ({c[2]:.4f}) | {c[1]:.3f} ({c[3]:.3f})" if c else "|")
                lines.append(f"| {name} | {m[0]:.4f} ({m[2]:.4f}) | {m[1]:.3f} ({m[3]:.3f}) | {m[4]} | {cv_cells} |")
            lines.append("")
    lines += ["Targets (MET / NOT MET per configuration):", "",
              "| camera noise | pool | setup | 6 guided <= 12 random | 8 guided < easy_handeye 17 | "
              "axes 6 > 12 random | axes 8 <= 12 random |", "|---|---|---|---|---|---|---|"]
    for noise, pool, s, v in summary:
        lines.append(f"| {noise} | {pool} | {s} | " + " | ".join("MET" if ok else "NOT MET" for _, ok in v) + " |")
    body = "\n".join(lines).rstrip()
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- next_pose:start -->", "<!-- next_pose:end -->", body,
                        "Next best pose: guided against random, axis spreading and easy_handeye", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
