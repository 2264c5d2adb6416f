"""Held-out check of the default (robust) against plain solvers on the real recordings of
../shared/datasets, which have no ground truth: the poses are split into k folds; each method
calibrates on the other folds and is scored on the movements between the held-out poses by the
median rotation and translation disagreement of A X and X B (a median, so that bad held-out poses
do not decide the score). Lower is better; the mean over folds is printed.

    python benchmarks/real_heldout.py [--write-docs]
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import handeye
import numpy as np
from _common import machine, replace_section

ROOT = Path(__file__).resolve().parent.parent
DATASETS = ROOT.parent / "shared" / "datasets"
FOLDERS = ["moveit_calibration", "hand_eye_calibration/robot_arm_real", "industrial_calibration/test_set_charuco"]
# (column, calibrate keyword arguments)
METHODS = [
    ("robust", {}),
    ("robust + refine", {"refine": True}),
    ("daniilidis", {"method": "daniilidis"}),
    ("park_martin", {"method": "park_martin"}),
    ("tsai_lenz", {"method": "tsai_lenz"}),
]


def motions(robot, camera, setup, idx):
    """A X = X B motions between the poses idx (all pairs)."""
    a, b = [], []
    for i, j in itertools.combinations(idx, 2):
        ri, rj = (robot[i], robot[j]) if setup == "eye_in_hand" else (np.linalg.inv(robot[i]), np.linalg.inv(robot[j]))
        a.append(np.linalg.inv(ri) @ rj)
        b.append(camera[i] @ np.linalg.inv(camera[j]))
    return a, b


def held_out_score(a, b, x):
    diffs = np.array([handeye.transform_difference(ai @ x, x @ bi) for ai, bi in zip(a, b)])
    return np.median(diffs, axis=0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write-docs", action="store_true")
    args = parser.parse_args()
    lines = ["| data | folds | " + " | ".join(m for m, _ in METHODS) + " |", "|---|---|" + "---|" * len(METHODS)]
    for folder in FOLDERS:
        path = DATASETS / folder / "converted.json"
        if not path.exists():
            print(f"note: {path} not found, skipped", file=sys.stderr)
            continue
        d = json.loads(path.read_text())
        robot, camera, setup = np.array(d["robot_poses"]), np.array(d["camera_poses"]), d["setup"]
        n = len(robot)
        k = 5 if n > 20 else 3
        order = np.random.default_rng(0).permutation(n)
        scores = {m: [] for m, _ in METHODS}
        for fold in range(k):
            test = np.sort(order[fold::k])
            train = np.setdiff1d(np.arange(n), test)
            a, b = motions(robot, camera, setup, test)
            for m, kwargs in METHODS:
                x = handeye.calibrate(robot[train], camera[train], setup=setup, **kwargs).X
                scores[m].append(held_out_score(a, b, x))
        means = {m: np.mean(v, axis=0) for m, v in scores.items()}
        cells = [f"{means[m][0]:.4f} deg / {means[m][1]:.3f} mm" for m, _ in METHODS]
        lines.append(f"| {folder} ({n} poses) | {k} | " + " | ".join(cells) + " |")
    info = machine()
    body = "\n".join([
        f"Measured {info['date']}, handeye {info['handeye']}; `python benchmarks/real_heldout.py`. Median "
        "disagreement of A X and X B on the movements between held-out poses (k-fold over poses, seeded), "
        "mean over folds; lower is better.",
        "",
        *lines,
    ])
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- real_heldout:start -->", "<!-- real_heldout:end -->",
                        body, "Real data, held out: the robust default against plain solvers", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
