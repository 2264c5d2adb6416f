"""Next best pose: how many robot poses each way of choosing them needs for a given error of X, in
simulation against the truth (handeye.suggest_poses, docs/next_pose.md).

Per trial, a seeded cell (handeye.sim.Cell: anisotropic camera noise 0.05/0.02 deg and 0.2/1.0 mm
across/along the optical axis, robot noise 0.02 deg and 0.2 mm) and a pool of candidate robot poses
around its start pose (handeye.candidate_poses: rotations about the flange axes by angles uniform
up to the range, shifts up to +-10 cm). Every strategy's poses are measured by the same cell and
calibrated with the default handeye.calibrate; the error of X is against the truth.

- random k: the first k of a random order of the pool;
- guided k: the first pose of that random order (where the robot starts), then one pose at a
  time chosen by handeye.suggest_poses from the poses measured so far (which spreads the robot's
  rotation axes until the poses determine X, handeye.plan.spread_suggestion, and then picks by
  the information about X);
- axes k: the same first pose, then one pose at a time by the rotation-axis spread alone
  (handeye.plan.spread_suggestion throughout: the eigenvalues, smallest first, of the scatter
  sum(v v^T) of all robot motions, v the vector part of the motion's quaternion, sin(angle/2)
  times the axis): large rotations about every axis, with no noise model and no uncertainty;
- easy_handeye 17: easy_handeye's fixed pattern around the start pose (+-25 and +-12.5 deg about
  each flange axis, five shifts), handeye.easy_handeye_poses;
- easy_handeye 6 (reference): the six +-25 deg poses of that pattern, the symmetric design of
  its region;
- guided k (typical noise): the same with planning_noise="typical": the planner predicts the
  covariance of calibrate's estimator (one rotation and one translation variance below 12 poses
  while the data do not reject that shape) under typical anisotropic pose noise (the sandwich,
  crates/handeye/src/plan/mod.rs), instead of taking the calibration's noise model as the poses'
  noise (the default, the inverse information);
- oracle 1+5 and oracle 6 (references, they need the truth): the 6 poses whose predicted errors of
  X come closest to those of the same trial's random 12 in both rotation and translation (the
  smallest larger ratio of mean squared errors), predicted with the true X, Y and noise for the
  weights calibrate takes (see `oracle`), searched by a Fedorov exchange: 5 added to the same first
  pose (what any planner under this protocol could reach), and 6 anywhere in the pool (what any
  choice of 6 from the pool could);
- oracle 1+7 (reference): the same search for 8 poses (7 added to the first) against easy_handeye's
  17 of the same trial instead of random 12.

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
from handeye.rotations import rotation_matrix

ROOT = Path(__file__).resolve().parent.parent
STRATEGIES = ["random 6", "random 12", "guided 6", "guided 8", "guided 6 (typical noise)",
              "guided 8 (typical noise)", "axes 6", "axes 8", "easy_handeye 17", "easy_handeye 6", "oracle 1+5",
              "oracle 6", "oracle 1+7"]
#: Pools: (name, rotation range deg, translation range mm, pivot on the target).
POOLS = [("+-25 deg, +-10 cm about the flange (easy_handeye's region)", 25.0, 100.0, False),
         ("+-45 deg, +-10 cm about the target", 45.0, 100.0, True)]
#: Camera noise: (name, keyword arguments of handeye.sim.Cell). The isotropic one has the same mean
#: variance as the realistic one in rotation and translation; it is the case the refinement's noise
#: model below 12 poses (one rotation and one translation variance) describes exactly.
NOISE = [("realistic: 0.05/0.02 deg, 0.2/1.0 mm across/along the optical axis", {}),
         ("isotropic: 0.042 deg, 0.61 mm", {"camera_noise_deg": (0.042, 0.042), "camera_noise_mm": (0.61, 0.61)})]
POOL_SIZE = 300
START = 1  # poses of the random order every guided and axes run starts from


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


def _inverse(t):
    out = np.zeros_like(t)
    rt = np.swapaxes(t[..., :3, :3], -1, -2)
    out[..., :3, :3], out[..., 3, 3] = rt, 1.0
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, t[..., :3, 3])
    return out


def _exp(w):
    return rotation_matrix(np.asarray(w, dtype=float))


def _residual(m, c, x, y):
    """The refinement's pose residual (log(R_C R_C'^T), t_C - t_C'), C' = X^-1 M^-1 Y, batched."""
    p = _inverse(x) @ _inverse(m) @ y
    r = c[..., :3, :3] @ np.swapaxes(p[..., :3, :3], -1, -2)
    angle = np.arccos(np.clip((np.trace(r, axis1=-2, axis2=-1) - 1) / 2, -1, 1))
    v = np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], -1)
    scale = np.where(angle < 1e-12, 0.5, angle / (2 * np.sin(np.maximum(angle, 1e-12))))
    return np.concatenate([v * scale[..., None], c[..., :3, 3] - p[..., :3, 3]], -1)


def _perturbed(t, d):
    """t with R <- R exp(d[:3]), t <- t + d[3:] (the refinement's parameters)."""
    out = np.array(t, dtype=float, copy=True)
    out[..., :3, :3] = out[..., :3, :3] @ _exp(d[:3])
    out[..., :3, 3] += d[3:]
    return out


def true_terms(cell, setup, poses):
    """(J (M, 6, 12), S (M, 6, 6)): each robot pose's Jacobian of the residual over (X, Y) at the
    truth and the true covariance of its residual (the cell's camera noise in the camera frame, its
    robot noise in the flange frame through the chain), by central differences."""
    chain = (lambda b: b) if setup == "eye_in_hand" else _inverse
    m = chain(poses)
    c = _inverse(cell.X) @ _inverse(m) @ cell.Y
    h = 1e-6
    jac, robot = np.zeros((len(poses), 6, 12)), np.zeros((len(poses), 6, 6))
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        jac[:, :, k] = (_residual(m, c, _perturbed(cell.X, d), cell.Y)
                        - _residual(m, c, _perturbed(cell.X, -d), cell.Y)) / (2 * h)
        jac[:, :, 6 + k] = (_residual(m, c, cell.X, _perturbed(cell.Y, d))
                            - _residual(m, c, cell.X, _perturbed(cell.Y, -d))) / (2 * h)
        robot[:, :, k] = (_residual(chain(_perturbed(poses, d)), c, cell.X, cell.Y)
                          - _residual(chain(_perturbed(poses, -d)), c, cell.X, cell.Y)) / (2 * h)
    tilt, roll, across, depth = cell.camera_noise
    r_rot, r_t = cell.robot_noise
    camera = np.diag(np.square([tilt, tilt, roll, across, across, depth]))
    s = camera + robot @ np.diag(np.square([r_rot] * 3 + [r_t] * 3)) @ np.swapaxes(robot, -1, -2)
    return jac, s


#: Fewest poses for which calibrate considers the per-axis camera noise below 12 (MIN_SHAPE in
#: crates/handeye/src/refine/lm.rs).
SHAPE_POSES = 8


def oracle(cell, setup, pool, start, k, keep, reference, choices=None):
    """Indices of k pool poses, beginning with `start` (its first `keep` kept), minimising the
    larger of the ratios of X's predicted mean squared rotation and translation errors (traces of
    the covariance blocks) to those of the `reference` poses (random 12): the set that comes
    closest to their error in both. Predicted with the truth for the weights calibrate takes below
    12 poses, under the true noise (the sandwich): from SHAPE_POSES poses under anisotropic camera
    noise its per-axis model (which it takes where the data reject the simple shape: one
    variance per group, tilts, roll, lateral and depth translation, here the true noise's mean
    per group), else its simple one (one rotation and one translation variance, the true
    noise's mean per kind); at 12 the reference gets the per-axis model, taken as the true
    weights. Greedy, then a Fedorov exchange (each free pose in turn swapped for the pool pose
    that lowers the criterion most, until none does). With `choices`, only the first that many
    poses of `pool` may be chosen (the reference may lie beyond them)."""
    jac, s = true_terms(cell, setup, pool)
    tilt, roll, across, depth = cell.camera_noise
    diag = np.diagonal(s, axis1=1, axis2=2)
    anisotropic = (tilt != roll or across != depth) and k >= SHAPE_POSES
    groups = ([0, 1], [2], [3, 4], [5]) if anisotropic else ([0, 1, 2], [3, 4, 5])
    weight = np.zeros(6)
    for g in groups:
        weight[g] = 1 / diag[:, g].mean()
    wj = np.diag(weight) @ jac
    a_terms = np.swapaxes(jac, -1, -2) @ wj
    b_terms = np.swapaxes(wj, -1, -2) @ s @ wj
    info = np.swapaxes(jac, -1, -2) @ np.linalg.solve(s, jac)
    ref = np.linalg.inv(info[list(reference)].sum(axis=0))
    ref_rot, ref_trans = np.trace(ref[:3, :3]), np.trace(ref[3:6, 3:6])

    def scores(fixed):
        a = a_terms[list(fixed)].sum(axis=0) + a_terms
        # A ridge relative to the information's size: with one or two poses fixed it is singular
        # (the greedy start), and the exchange that follows settles the choice.
        ai = np.linalg.inv(a + 1e-12 * np.trace(a, axis1=1, axis2=2)[:, None, None] * np.eye(12))
        cov = ai @ (b_terms[list(fixed)].sum(axis=0) + b_terms) @ ai
        rot = np.trace(cov[:, :3, :3], axis1=1, axis2=2) / ref_rot
        trans = np.trace(cov[:, 3:6, 3:6], axis1=1, axis2=2) / ref_trans
        value = np.maximum(rot, trans)
        value[~np.isfinite(value) | (rot <= 0) | (trans <= 0)] = np.inf
        value[list(fixed)] = np.inf
        if choices is not None:
            value[choices:] = np.inf
        return value

    chosen = list(start)
    while len(chosen) < k:
        chosen.append(int(np.argmin(scores(chosen))))
    for _ in range(10):
        changed = False
        for pos in range(keep, k):
            rest = chosen[:pos] + chosen[pos + 1:]
            value = scores(rest)
            best = int(np.argmin(value))
            if best != chosen[pos] and value[best] < value[chosen[pos]] - 1e-9:
                chosen[pos], changed = best, True
        if not changed:
            break
    return chosen, float(np.sqrt(scores(chosen[:-1])[chosen[-1]]))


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
    for planning, label in (("calibration", ""), ("typical", " (typical noise)")):
        guided = list(order[:START])
        while len(guided) < 8:
            robot, camera = arrays(guided)
            try:
                guided.append(int(handeye.suggest_poses(robot, camera, pool, setup=setup,
                                                        planning_noise=planning).indices[0]))
            except handeye.HandEyeError:
                guided.append(int(next(i for i in order if i not in guided)))
            if len(guided) == 6:
                picks[f"guided 6{label}"] = list(guided)
        picks[f"guided 8{label}"] = guided
    axes = list(order[:START])
    while len(axes) < 8:
        allowed = np.ones(POOL_SIZE, bool)
        allowed[axes] = False
        spread = handeye.plan.spread_suggestion(pool[axes], pool[allowed], setup=setup)
        axes.append(int(np.flatnonzero(allowed)[spread.indices[0]]))
        if len(axes) == 6:
            picks["axes 6"] = list(axes)
    picks["axes 8"] = axes
    picks["oracle 1+5"], bound_start = oracle(cell, setup, pool, list(order[:START]), 6, START, order[:12])
    picks["oracle 6"], bound_free = oracle(cell, setup, pool, list(order[:START]), 6, 0, order[:12])
    # The truth's best 7 added to the same first pose against easy_handeye's 17 (target 2's second
    # half): the easy_handeye poses appended to the pool as the reference, never chosen.
    easy = handeye.easy_handeye_poses(start)
    extended = np.concatenate([pool, easy])
    picks["oracle 1+7"], bound_easy = oracle(cell, setup, extended, list(order[:START]), 8, START,
                                             range(POOL_SIZE, POOL_SIZE + len(easy)), choices=POOL_SIZE)
    out, out_cv = {}, {}
    for name, indices in picks.items():
        robot, camera = arrays(indices)
        x = calibrate(robot, camera, setup)
        out[name] = error(x, cell.X) if x is not None else (np.nan, np.nan)
        if name in ("random 12", "guided 6", "guided 8"):
            xc = opencv(robot, camera, setup)
            out_cv[name] = error(xc, cell.X) if xc is not None else (np.nan, np.nan)
    pairs = [cell.measure(p) for p in easy]
    robot, camera = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
    for name, sel in (("easy_handeye 17", slice(None)), ("easy_handeye 6", slice(0, 6))):
        x = calibrate(robot[sel], camera[sel], setup)
        out[name] = error(x, cell.X) if x is not None else (np.nan, np.nan)
    xc = opencv(robot, camera, setup)
    out_cv["easy_handeye 17"] = error(xc, cell.X) if xc is not None else (np.nan, np.nan)
    return out, out_cv, (bound_start, bound_free, bound_easy)


def summarise(results):
    """{strategy: (median rot, median trans, p90 rot, p90 trans, refused)}."""
    table = {}
    for name in results[0]:
        v = np.array([r[name] for r in results], dtype=float)
        ok = np.all(np.isfinite(v), axis=1)
        w = v[ok] if ok.any() else np.full((1, 2), np.nan)
        table[name] = (*np.median(w, axis=0), *np.percentile(w, 90, axis=0), int(np.sum(~ok)))
    return table


def worse_ratio(t, a, b):
    """The larger of the rotation and translation median ratios of strategy a over strategy b."""
    return max(t[a][0] / t[b][0], t[a][1] / t[b][1])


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
        ("the truth's best 5 added to the same first pose reach the 12-random error", le("oracle 1+5", "random 12")),
        ("the truth's best 6 of the pool reach the 12-random error", le("oracle 6", "random 12")),
        ("the truth's best 7 added to the same first pose beat easy_handeye's 17", le("oracle 1+7", "easy_handeye 17")),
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
        f"pools of {POOL_SIZE} candidates, guided and axes runs start from the first pose of a random order of "
        "the pool. Error of X against the truth, median (90th percentile) over trials, calibrated with the "
        "default handeye.calibrate; the OpenCV columns are cv2.calibrateHandEye (TSAI) on the same poses.",
        "",
    ]
    summary = []
    for n, p in configs:
        for s in setups:
            t = summarise([r[0] for r in results[(n, p, s)]])
            cv = summarise([r[1] for r in results[(n, p, s)]])
            ratios = [worse_ratio(t, a, "random 12") for a in ("guided 6", "axes 6")]
            summary.append((NOISE[n][0].split(":")[0], POOLS[p][0].split(" (")[0], s, verdicts(t), ratios))
            bounds = np.median(np.array([r[2] for r in results[(n, p, s)]]), axis=0)
            lines += [f"**{s}, camera noise {NOISE[n][0]}, pool {POOLS[p][0]}**", "",
                      "| poses | rotation deg | translation mm | refused | OpenCV TSAI rotation deg | "
                      "OpenCV TSAI translation mm |", "|---|---:|---:|---:|---:|---:|"]
            for name in STRATEGIES:
                m = t[name]
                c = cv.get(name)
                cv_cells = (f"{c[0]:.4f} ({c[2]:.4f}) | {c[1]:.3f} ({c[3]:.3f})" if c else "|")
                lines.append(f"| {name} | {m[0]:.4f} ({m[2]:.4f}) | {m[1]:.3f} ({m[3]:.3f}) | {m[4]} | {cv_cells} |")
            lines += ["", f"Predicted with the truth, the oracle sets' error of X is {bounds[0]:.2f} (oracle 1+5) and "
                      f"{bounds[1]:.2f} (oracle 6) times random 12's, and oracle 1+7's {bounds[2]:.2f} times "
                      "easy_handeye 17's (median over trials of the larger of the rotation and translation ratios "
                      "of root mean squared errors).", ""]
    lines += ["Targets (MET / NOT MET per configuration); the last two columns: the larger of the rotation and "
              "translation median ratios over random 12's:", "",
              "| camera noise | pool | setup | 6 guided <= 12 random | 8 guided < easy_handeye 17 | "
              "axes 6 > 12 random | axes 8 <= 12 random | (reference) oracle 1+5 <= 12 random | "
              "(reference) oracle 6 <= 12 random | (reference) oracle 1+7 < easy_handeye 17 | guided 6 / random 12 | "
              "axes 6 / random 12 |",
              "|---|---|---|---|---|---|---|---|---|---|---:|---:|"]
    for noise, pool, s, v, ratios in summary:
        cells = (["MET" if ok else "NOT MET" for _, ok in v[:4]] + ["yes" if ok else "no" for _, ok in v[4:]]
                 + [f"{r:.2f}" for r in ratios])
        lines.append(f"| {noise} | {pool} | {s} | " + " | ".join(cells) + " |")
    body = "\n".join(lines).rstrip()
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- next_pose:start -->", "<!-- next_pose:end -->", body,
                        "Next best pose: guided against random, axis spreading and easy_handeye", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
