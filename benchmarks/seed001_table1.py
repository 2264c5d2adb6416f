"""Seed 001 (Schmidt, Vogt, Niemann 2003) Table 1, reproduced: relative movements in temporal
order against selected movement pairs against selected pairs with RANSAC, on simulated
endoscope-like sequences (known X) and on the real recordings in ../shared/datasets.

The paper's error measure (sec. 5): per frame, the camera pose measured from the pattern against
the one predicted from the robot pose through X (and the pattern pose, here estimated from all
frames for each X as the chordal mean of base_T_flange X camera_T_target); the difference as
Euler angles x, y, z (degrees), as the norm of the quaternion difference, and as a translation
(mm), averaged over the frames. On simulations the error of X against the truth is given too.

    python benchmarks/seed001_table1.py [--quick] [--write-docs]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import handeye
import numpy as np
from _common import load_recording, machine, replace_section
from handeye.progress import progress

ROOT = Path(__file__).resolve().parent.parent
REAL = [
    ("hand_eye_calibration/robot_arm_real", "real arm + SR300, continuous (169 frames)"),
    ("moveit_calibration", "MoveIt sample, 50 discrete poses"),
    ("industrial_calibration/test_set_charuco", "industrial robot, ChArUco, 15 poses"),
]


def variants(min_angle: float, max_angle: float, fraction: float) -> list:
    """(label, calibrate keyword arguments) for the rows of the table; the paper's settings."""
    paper = {"min_angle_deg": min_angle, "max_angle_deg": max_angle, "pairs": fraction, "max_pairs": 0}
    return [
        ("temporal order", {"method": "daniilidis", "pairs": "consecutive"}),
        ("selected pairs", {"method": "robust", "robust": {**paper, "ransac": False}}),
        ("selected + RANSAC", {"method": "robust", "robust": {**paper, "refit": "selected"}}),
        ("all pairs, no selection", {"method": "daniilidis"}),
        ("handeye default (robust)", {}),
    ]


def target_pose(robot: np.ndarray, camera: np.ndarray, x: np.ndarray, setup: str) -> np.ndarray:
    """The fixed pose every frame predicts (base_T_target or flange... ), as a chordal mean."""
    fixed = [(r if setup == "eye_in_hand" else np.linalg.inv(r)) @ x @ c for r, c in zip(robot, camera)]
    m = np.mean([f[:3, :3] for f in fixed], axis=0)
    u, _, vt = np.linalg.svd(m)
    rot = u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = np.mean([f[:3, 3] for f in fixed], axis=0)
    return out


def euler_xyz_deg(r: np.ndarray) -> np.ndarray:
    """Absolute x, y, z Euler angles (R = Rx Ry Rz) of a small rotation, degrees."""
    y = np.arcsin(np.clip(r[0, 2], -1.0, 1.0))
    x = np.arctan2(-r[1, 2], r[2, 2])
    z = np.arctan2(-r[0, 1], r[0, 0])
    return np.degrees(np.abs([x, y, z]))


def quaternion_wxyz(r: np.ndarray) -> np.ndarray:
    return np.array(handeye._core.rotation_to_quaternion_wxyz(np.ascontiguousarray(r)))


def frame_errors(robot: np.ndarray, camera: np.ndarray, x: np.ndarray, setup: str) -> np.ndarray:
    """Per frame: Euler x, y, z (deg), |q_measured - q_predicted|, translation (mm)."""
    y = target_pose(robot, camera, x, setup)
    x_inv = np.linalg.inv(x)
    rows = []
    for r, c in zip(robot, camera):
        base = np.linalg.inv(r) if setup == "eye_in_hand" else r
        predicted = x_inv @ base @ y
        d = np.linalg.inv(predicted) @ c
        q1, q2 = quaternion_wxyz(c[:3, :3]), quaternion_wxyz(predicted[:3, :3])
        q_norm = min(np.linalg.norm(q1 - q2), np.linalg.norm(q1 + q2))
        rows.append([*euler_xyz_deg(d[:3, :3]), q_norm, 1e3 * np.linalg.norm(c[:3, 3] - predicted[:3, 3])])
    return np.array(rows)


def table_rows(robot, camera, setup, settings, truth=None) -> list:
    rows = []
    for label, kwargs in settings:
        try:
            cal = handeye.calibrate(robot, camera, setup=setup, **kwargs)
        except handeye.HandEyeError as exc:
            rows.append((label, None, f"fails: {exc}"))
            continue
        errors = frame_errors(robot, camera, cal.X, setup).mean(axis=0)
        extra = ""
        if cal.robust is not None:
            r = cal.robust
            extra = f"cond {r.condition_before:.2f} -> {r.condition_after:.2f}, {len(r.outlier_poses)} poses rejected"
        x_err = handeye.transform_difference(cal.X, truth) if truth is not None else None
        rows.append((label, (errors, x_err), extra))
    return rows


def markdown(title: str, rows: list, with_truth: bool) -> str:
    head = "| method | Euler x | Euler y | Euler z | quaternion | translation (mm) |"
    head += " X error (deg / mm) |" if with_truth else ""
    head += " notes |"
    lines = [f"**{title}**", "", head, "|" + "---|" * (head.count("|") - 1)]
    for label, values, extra in rows:
        if values is None:
            lines.append(f"| {label} | " + "— | " * (6 if with_truth else 5) + f"{extra} |")
            continue
        e, x_err = values
        cells = [f"{e[0]:.3f}", f"{e[1]:.3f}", f"{e[2]:.3f}", f"{e[3]:.5f}", f"{e[4]:.2f}"]
        if with_truth:
            cells.append(f"{x_err[0]:.3f} / {x_err[1]:.2f}")
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {extra} |")
    return "\n".join(lines)


def simulated(quick: bool) -> list:
    """Sequences shaped like the paper's ALF1 (55 frames) and ALF2 (100 frames), with bad robot
    poses at the sharpest turns; the paper's pre-selection ranges and pair fractions."""
    out = []
    for name, frames, lo, hi, fraction in [("ALF1-like", 55, 10, 170, 0.3), ("ALF2-like", 100, 15, 165, 0.1)]:
        seeds = range(2 if quick else 10)
        per_seed = []
        for seed in progress(seeds, label=f"seed001_table1: {name} seeds"):
            s = handeye.sim.continuous_sequence(seed, frames=frames, outlier_fraction=0.1)
            per_seed.append(table_rows(s.robot_poses, s.camera_poses, s.setup, variants(lo, hi, fraction), truth=s.X))
        # Mean over seeds of each row's numbers (a failing row is reported as failing).
        rows = []
        for k, (label, _, _) in enumerate(per_seed[0]):
            got = [s[k][1] for s in per_seed if s[k][1] is not None]
            if not got:
                rows.append((label, None, per_seed[0][k][2]))
                continue
            e = np.mean([g[0] for g in got], axis=0)
            x_err = np.mean([g[1] for g in got], axis=0)
            rows.append((label, (e, x_err), f"mean of {len(got)} seeds"))
        title = (f"{name}: simulated, {frames} frames, 10% bad robot poses, pre-selection {lo}-{hi} deg, "
                 f"{int(fraction * 100)}% of the pairs")
        out.append((title, rows, True))
    return out


def real() -> list:
    out = []
    for folder, what in progress(REAL, label="seed001_table1: real recordings"):
        loaded = load_recording(folder)
        if loaded is None:
            continue
        robot, camera, setup = loaded
        rows = table_rows(robot, camera, setup, variants(10, 170, 0.1))
        out.append((f"{folder}: {what}, {setup} (no ground truth)", rows, False))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="two seeds per simulation")
    parser.add_argument("--write-docs", action="store_true", help="write the tables into docs/results.md")
    args = parser.parse_args()
    info = machine()
    blocks = [markdown(*b) for b in simulated(args.quick) + real()]
    body = "\n\n".join(
        [f"Measured {info['date']} on {info['cpu']} ({info['cores']} cores), handeye {info['handeye']}; "
         f"`python benchmarks/seed001_table1.py{' --quick' if args.quick else ''}`. Mean error per frame as "
         "in seed 001 Table 1 (Euler angles in degrees, quaternion as the norm of the difference). Rows: "
         "`temporal order` = daniilidis on the consecutive movements (the paper's failing case); `selected pairs` "
         "= daniilidis on the selected movements, no RANSAC; `selected + RANSAC` = the paper's pipeline "
         "(refit on the selected movements that agree); `all pairs, no selection` = daniilidis on every movement; "
         "`handeye default` = method=\"robust\" with its default settings (refit on every movement between the "
         "poses kept). The per-frame errors average over every frame, the bad ones included, as the paper's "
         "did; on simulations the X error against the truth shows what rejecting them buys."]
        + blocks
    )
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- seed001_table1:start -->", "<!-- seed001_table1:end -->",
                        body, "Seed 001 Table 1: temporal order, selected pairs, RANSAC", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
