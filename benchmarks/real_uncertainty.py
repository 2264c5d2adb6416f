"""Do the default's error bars hold where the noise model is wrong? Two checks (issue 18), on every
shared real recording and on simulations whose noise the refinement's model does not describe:

- jackknife: the sigma of X the default reports against the delete-one jackknife standard error
  of the same default estimator (calibrate n times, each time leaving one pose out; SE^2 =
  (n - 1) / n * sum |X_k - mean|^2). Rotation: the norm over the three axes of X's rotation
  (rotation vector of X_full^-1 X_k, X's frame); translation likewise. Target 0.75 to 1.33.
- leave-one-out prediction: calibrate without pose k and predict camera pose k from its robot pose
  through X and Y (`Calibration.predict`), with the covariance of the prediction (the pose noise
  of the model plus X's and Y's covariance carried through). z^2 = r^T S^-1 r / 3 for the
  rotation r = log(R_measured R_predicted^T) and S its 3 x 3 block, likewise for the
  translation; RMS of z over the poses the full calibration keeps (a pose it rejects is not
  predicted by anyone's noise model). Target 0.8 to 1.25.

Simulations (with truth; X's error normalised by its reported covariance, z^2 = e^T C^-1 e / 3,
RMS over trials, target 0.8 to 1.25, and the same two checks):
- "pnp": board views rendered through a lens (handeye.vision.simulate.board_views) with 0.3 px
  pixel noise and an exact arm; camera poses by PnP, so the camera noise is anisotropic (depth)
  and correlated (rotation with lateral translation), where the model has one rotation and one
  translation sigma per pose;
- "pnp + arm": the same with an uncalibrated arm (DH lengths 0.2 mm, angles 0.2 mrad) and 0.01 deg
  encoder noise: robot errors driven by joint offsets, smooth over the workspace;
- "anisotropic": camera noise from one fixed 6 x 6 covariance with a 5:1 depth-to-lateral
  translation ratio and rotation correlated with lateral translation (rho 0.8), robot exact.

    python benchmarks/real_uncertainty.py [--quick] [--write-docs]
"""

from __future__ import annotations

import argparse
import sys

import handeye
import numpy as np
from _common import RECORDINGS, ROOT, load_recording, machine, replace_section
from covariance_validation import errors_of  # X's error as the covariance reads it
from handeye.progress import progress
from scipy.spatial.transform import Rotation

#: Longer recordings are checked on a seeded subset of this many poses (as issue 18 measured).
SUBSET = 60


def block_z2(r: np.ndarray, cov: np.ndarray) -> float:
    """r^T cov^-1 r / dim: 1 on average when cov is r's covariance."""
    return float(r @ np.linalg.solve(cov, r)) / len(r)


def checks(robot: np.ndarray, camera: np.ndarray, setup: str) -> dict:
    """The jackknife ratios and the leave-one-out z of the default on these poses."""
    n = len(robot)
    full = handeye.calibrate(robot, camera, setup=setup)
    kept = full.pose_inliers if full.pose_inliers is not None else np.ones(n, bool)
    trainings = [np.delete(np.arange(n), k) for k in range(n)]
    cals = handeye.calibrate_many([(robot[t], camera[t]) for t in trainings], setup=setup)
    moves, z_rot, z_trans = [], [], []
    for k, cal in enumerate(cals):
        if isinstance(cal, Exception):
            continue
        moves.append(errors_of(cal.X, full.X))
        if not kept[k]:
            continue
        predicted, cov = cal.predict(robot[k:k + 1])
        p, s = predicted[0], cov[0]
        r_rot = Rotation.from_matrix(camera[k][:3, :3] @ p[:3, :3].T).as_rotvec()
        r_trans = camera[k][:3, 3] - p[:3, 3]
        z_rot.append(block_z2(r_rot, s[:3, :3]))
        z_trans.append(block_z2(r_trans, s[3:, 3:]))
    moves = np.array(moves)
    m = len(moves)
    spread = (m - 1) / m * np.sum((moves - moves.mean(axis=0)) ** 2, axis=0)
    var = np.diag(full.covariance)
    return {
        "poses": n, "dropped": n - m, "kept": int(kept.sum()),
        "jack_rot": float(np.sqrt(var[:3].sum() / spread[:3].sum())),
        "jack_trans": float(np.sqrt(var[3:].sum() / spread[3:].sum())),
        "loo_rot": float(np.sqrt(np.mean(z_rot))), "loo_trans": float(np.sqrt(np.mean(z_trans))),
        "X": full.X, "covariance": full.covariance,
    }


def recording(folder: str) -> "tuple[np.ndarray, np.ndarray, str] | None":
    """The recording's poses (a seeded subset of SUBSET for longer ones), or None when it is missing."""
    loaded = load_recording(folder)
    if loaded is None:
        return None
    robot, camera, setup = loaded
    if len(robot) > SUBSET:
        idx = np.sort(np.random.default_rng(0).choice(len(robot), SUBSET, replace=False))
        robot, camera = robot[idx], camera[idx]
    return robot, camera, setup


def anisotropic_rig(seed: int, n: int = 15):
    """Robot poses, noisy camera poses and the true X with one fixed correlated camera noise."""
    rng = np.random.default_rng(seed)
    pose = lambda R, t: np.block([[R, np.reshape(t, (3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])  # noqa: E731
    x = pose(Rotation.random(random_state=rng).as_matrix(), rng.normal(0, 0.1, 3))
    world = pose(Rotation.random(random_state=rng).as_matrix(), rng.normal(0, 0.5, 3))
    robot = np.array([pose(Rotation.random(random_state=rng).as_matrix(), rng.normal(0, 0.3, 3)) for _ in range(n)])
    # Camera frame: (rot x, rot y, rot z, t x, t y, t z); depth is z. Rotation about x moves the
    # image like a translation along y (and about y like one along x), hence the correlations.
    sr, st = 1e-3, 1e-3
    sd = np.array([sr, sr, sr / 2, st, st, 5 * st])
    corr = np.eye(6)
    corr[0, 4] = corr[4, 0] = 0.8
    corr[1, 3] = corr[3, 1] = -0.8
    chol = np.linalg.cholesky(corr * np.outer(sd, sd))
    camera = []
    for m in robot:
        c = np.linalg.inv(x) @ np.linalg.inv(m) @ world
        e = chol @ rng.normal(size=6)
        c[:3, :3] = Rotation.from_rotvec(e[:3]).as_matrix() @ c[:3, :3]
        c[:3, 3] += e[3:]
        camera.append(c)
    return robot, np.array(camera), x, "eye_in_hand"


def board_rig(seed: int, arm_errors: bool):
    from handeye.vision.simulate import board_views

    setup = "eye_in_hand" if seed % 2 == 0 else "eye_to_hand"
    views = board_views(seed, setup, n_views=15, dh_error=(2e-4, 2e-4) if arm_errors else (0.0, 0.0),
                        joint_noise_deg=0.01 if arm_errors else 0.0, pixel_noise_px=0.3)
    return views.robot_poses, views.camera_poses(), views.X, setup


SIMULATIONS = {
    "pnp": lambda s: board_rig(s, False),
    "pnp + arm": lambda s: board_rig(s, True),
    "anisotropic": anisotropic_rig,
}


def simulation(name: str, trials: int) -> dict:
    rows, z_rot, z_trans = [], [], []
    for seed in range(trials):
        robot, camera, x_true, setup = SIMULATIONS[name](1000 + seed)
        try:
            c = checks(robot, camera, setup)
        except handeye.HandEyeError:
            continue
        e = errors_of(c["X"], x_true)
        z_rot.append(block_z2(e[:3], c["covariance"][:3, :3]))
        z_trans.append(block_z2(e[3:], c["covariance"][3:, 3:]))
        rows.append(c)
    out = {k: float(np.median([r[k] for r in rows])) for k in ("jack_rot", "jack_trans", "loo_rot", "loo_trans")}
    out.update(trials=len(rows), truth_rot=float(np.sqrt(np.mean(z_rot))), truth_trans=float(np.sqrt(np.mean(z_trans))))
    return out


def within(v: float, lo: float, hi: float) -> str:
    return f"{v:.2f}" if lo <= v <= hi else f"**{v:.2f}**"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="10 simulated trials per row instead of 40")
    parser.add_argument("--write-docs", action="store_true")
    args = parser.parse_args()
    trials = 10 if args.quick else 40
    lines = [
        "| data | poses | reported / jackknife, rotation | translation | LOO z RMS, rotation | translation |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    ok = True
    beyond = []  # simulations whose X error against the truth the covariance does not hold
    for folder in progress(RECORDINGS, label="recordings"):
        poses = recording(folder)
        if poses is None:
            ok = False
            continue
        c = checks(*poses)
        print(folder, {k: v for k, v in c.items() if k not in ("X", "covariance")}, flush=True)
        ok &= 0.75 <= c["jack_rot"] <= 1.33 and 0.75 <= c["jack_trans"] <= 1.33
        ok &= 0.8 <= c["loo_rot"] <= 1.25 and 0.8 <= c["loo_trans"] <= 1.25
        lines.append(f"| {folder} | {c['poses']} ({c['kept']} kept) | {within(c['jack_rot'], 0.75, 1.33)} | "
                     f"{within(c['jack_trans'], 0.75, 1.33)} | {within(c['loo_rot'], 0.8, 1.25)} | "
                     f"{within(c['loo_trans'], 0.8, 1.25)} |")
    sim_lines = [
        "| simulation | trials | z of X's error (truth) RMS, rotation | translation | reported / jackknife, "
        "rotation (median) | translation | LOO z RMS, rotation (median) | translation |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name in progress(list(SIMULATIONS), label="simulations"):
        s = simulation(name, trials)
        print(name, s, flush=True)
        ok &= all(0.8 <= s[k] <= 1.25 for k in ("loo_rot", "loo_trans"))
        ok &= all(0.75 <= s[k] <= 1.33 for k in ("jack_rot", "jack_trans"))
        if not all(0.8 <= s[k] <= 1.25 for k in ("truth_rot", "truth_trans")):
            beyond.append(f"{name} ({s['truth_rot']:.2f} / {s['truth_trans']:.2f})")
        sim_lines.append(
            f"| {name} | {s['trials']} | {within(s['truth_rot'], 0.8, 1.25)} | {within(s['truth_trans'], 0.8, 1.25)} | "
            f"{within(s['jack_rot'], 0.75, 1.33)} | {within(s['jack_trans'], 0.75, 1.33)} | "
            f"{within(s['loo_rot'], 0.8, 1.25)} | {within(s['loo_trans'], 0.8, 1.25)} |")
    info = machine()
    text = "\n".join([
        f"Measured {info['date']}, handeye {info['handeye']}; `python benchmarks/real_uncertainty.py"
        f"{' --quick' if args.quick else ''}`. Recordings longer than {SUBSET} poses on a seeded subset of "
        f"{SUBSET}. Targets: reported / jackknife 0.75 to 1.33, z RMS 0.8 to 1.25 (bold: outside).",
        "", *lines, "", *sim_lines, "",
        f"Issue 18's targets (reported / jackknife and LOO z RMS, on every recording and simulation) all "
        f"within: {'yes' if ok else 'no'}.",
        "",
        "X's error against the truth (simulations only), a check beyond those targets: z RMS within 0.8 to "
        f"1.25 on {'every simulation' if not beyond else 'every simulation but ' + ', '.join(beyond)}."
        + ("" if not beyond else " A robot whose errors come from joint offsets is off in the same way at "
           "neighbouring poses: X and Y absorb part of it together, the held-out predictions and the "
           "jackknife stay within their targets, and nothing in the poses shows that part (docs/methods.md)."),
    ])
    print(text)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- real_uncertainty:start -->",
                        "<!-- real_uncertainty:end -->", text,
                        "Refinement: error bars on real data and under misspecified noise", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
