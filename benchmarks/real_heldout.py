"""Held-out checks of the default (robust pipeline with refinement) against plain solvers and
OpenCV's cv2.calibrateHandEye on the real recordings of ../shared/datasets, which have no ground
truth. Two scores, lower is better:

- motions: the poses are split into k folds; each method calibrates on the other folds and is
  scored on the movements between the held-out poses by the median rotation and translation
  disagreement of A X and X B (a median, so that bad held-out poses do not decide the score),
  mean over folds;
- leave-one-out prediction: each pose is left out in turn; X and Y (the target's pose in the base,
  eye-in-hand; the target on the flange, eye-to-hand) from the rest predict its camera pose from
  its robot pose, C = X^-1 M^-1 Y, scored against the measured one; median and RMS over poses. Methods
  without a Y get the chordal mean of M_i X C_i over the training poses.

The handeye methods calibrate every fold (and every leave-one-out training set) in one
handeye.calibrate_many call, on every core.

    python benchmarks/real_heldout.py [--write-docs]
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import cv2
import handeye
import numpy as np
from _common import RECORDINGS, load_recording, machine, replace_section
from handeye.chain import chordal_mean
from handeye.progress import Progress

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = RECORDINGS
# (column, calibrate keyword arguments, or an OpenCV calibrateHandEye method)
METHODS = [
    ("default (robust + refine)", {}),
    ("robust, no refine", {"refine": False}),
    ("robust + Huber refine", {"refine": {"loss": "huber"}}),
    ("daniilidis", {"method": "daniilidis"}),
    ("park_martin", {"method": "park_martin"}),
    ("tsai_lenz", {"method": "tsai_lenz"}),
    ("OpenCV TSAI", cv2.CALIB_HAND_EYE_TSAI),
    ("OpenCV PARK", cv2.CALIB_HAND_EYE_PARK),
    ("OpenCV DANIILIDIS", cv2.CALIB_HAND_EYE_DANIILIDIS),
]


def estimate(spec, robot, camera, setup):
    """(X, Y or None) from the poses: handeye.calibrate(**spec), or cv2.calibrateHandEye(method=spec),
    which for eye-to-hand takes the inverted robot poses and returns base_T_camera."""
    if isinstance(spec, dict):
        cal = handeye.calibrate(robot, camera, setup=setup, **spec)
        return cal.X, cal.Y
    g = robot if setup == "eye_in_hand" else np.linalg.inv(robot)
    R, t = cv2.calibrateHandEye([m[:3, :3] for m in g], [m[:3, 3:4] for m in g],
                                [m[:3, :3] for m in camera], [m[:3, 3:4] for m in camera], method=spec)
    x = np.eye(4)
    x[:3, :3], x[:3, 3] = R, np.ravel(t)
    return x, None


def estimates(spec, robot, camera, setup, trainings):
    """[(X, Y or None)] from the poses of each index set in trainings: handeye.calibrate_many(**spec) on all of
    them at once (every core), or cv2.calibrateHandEye(method=spec) on each in turn."""
    if not isinstance(spec, dict):
        return [estimate(spec, robot[t], camera[t], setup) for t in trainings]
    results = handeye.calibrate_many([(robot[t], camera[t]) for t in trainings], setup=setup, **spec)
    for r in results:
        if isinstance(r, Exception):
            raise r  # as calibrate would have raised it
    return [(r.X, r.Y) for r in results]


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


def pairs_of(robot, setup):
    """M_i of M_i X C_i = Y: base_T_flange eye-in-hand, flange_T_base eye-to-hand."""
    return robot if setup == "eye_in_hand" else np.linalg.inv(robot)


def prediction_scores(robot, camera, setup, kwargs):
    """Leave-one-out: (rotation deg, translation mm) between each pose's measured and predicted camera pose."""
    m = pairs_of(robot, setup)
    trains = [np.delete(np.arange(len(robot)), i) for i in range(len(robot))]
    out = []
    for i, (train, (x, y)) in enumerate(zip(trains, estimates(kwargs, robot, camera, setup, trains))):
        y = y if y is not None else chordal_mean(m[train] @ x @ camera[train])
        predicted = np.linalg.inv(x) @ np.linalg.inv(m[i]) @ y
        out.append(handeye.transform_difference(predicted, camera[i]))
    return np.array(out)


def camera_errors_line(folder, robot, camera, setup) -> str:
    """What the default's camera error test says on a whole recording."""
    r = handeye.calibrate(robot, camera, setup=setup).refinement
    ratios = r["serial_ratios"]
    said = f"ratios {ratios[0]:.2f}, {ratios[1]:.2f}" if ratios else "not tested (under 20 poses)"
    return f"- {folder} ({len(robot)} poses): {said}; model taken: {r['camera_errors']}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write-docs", action="store_true")
    args = parser.parse_args()
    lines = ["| data | folds | " + " | ".join(m for m, _ in METHODS) + " |", "|---|---|" + "---|" * len(METHODS)]
    loo = ["| data | " + " | ".join(m for m, _ in METHODS) + " |", "|---|" + "---|" * len(METHODS)]
    errors_model = []
    for folder in FOLDERS:
        loaded = load_recording(folder)
        if loaded is None:
            continue
        robot, camera, setup = loaded
        n = len(robot)
        k = 5 if n > 20 else 3
        errors_model.append(camera_errors_line(folder, robot, camera, setup))
        order = np.random.default_rng(0).permutation(n)
        scores = {m: [] for m, _ in METHODS}
        with Progress(2 * len(METHODS), f"real_heldout: {folder} (folds, then leave-one-out, per method)") as bar:
            tests = [np.sort(order[fold::k]) for fold in range(k)]
            trains = [np.setdiff1d(np.arange(n), test) for test in tests]
            held_out = [motions(robot, camera, setup, test) for test in tests]
            for m, kwargs in METHODS:
                for (a, b), (x, _) in zip(held_out, estimates(kwargs, robot, camera, setup, trains)):
                    scores[m].append(held_out_score(a, b, x))
                bar.update()
            means = {m: np.mean(v, axis=0) for m, v in scores.items()}
            cells = [f"{means[m][0]:.4f} deg / {means[m][1]:.3f} mm" for m, _ in METHODS]
            lines.append(f"| {folder} ({n} poses) | {k} | " + " | ".join(cells) + " |")
            medians, rms = {}, {}
            for m, kw in METHODS:
                errors = np.asarray(prediction_scores(robot, camera, setup, kw))
                medians[m], rms[m] = np.median(errors, axis=0), np.sqrt(np.mean(errors ** 2, axis=0))
                bar.update()
        cells = [f"{medians[m][0]:.4f} deg / {medians[m][1]:.3f} mm" for m, _ in METHODS]
        loo.append(f"| {folder} ({n} poses), median | " + " | ".join(cells) + " |")
        cells = [f"{rms[m][0]:.4f} deg / {rms[m][1]:.3f} mm" for m, _ in METHODS]
        loo.append(f"| {folder} ({n} poses), RMS | " + " | ".join(cells) + " |")
    info = machine()
    body = "\n".join([
        f"Measured {info['date']}, handeye {info['handeye']}; `python benchmarks/real_heldout.py`.",
        "",
        "Motions: median disagreement of A X and X B on the movements between held-out poses (k-fold over "
        "poses, seeded), mean over folds; lower is better.",
        "",
        *lines,
        "",
        "Leave-one-out prediction: median and RMS over poses of the difference between each left-out camera "
        "pose and the one X and Y from the other poses predict from its robot pose (the RMS counts every pose, "
        "bad ones too); lower is better.",
        "",
        *loo,
        "",
        "The default's camera error model on all poses (docs/methods.md, \"Camera poses from odometry\"): von "
        "Neumann's ratios of the pose residuals in time order, rotation and translation (2 for independent "
        "errors; accumulating below 0.6 in rotation with a product below 1.5, from 20 poses):",
        "",
        *errors_model,
    ])
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- real_heldout:start -->", "<!-- real_heldout:end -->",
                        body, "Real data, held out: the robust default against plain solvers", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
