"""Board images in, X out: handeye's default (the answer from the pixels) against an OpenCV pipeline
on identical images and robot poses, by the error a user of X sees.

- Real: the ChArUco recording of ../shared/datasets/industrial_calibration/test_set_charuco (16
  images of a real industrial robot, no ground truth). k-fold over images: each pipeline calibrates
  on the other folds and the board is projected into the held-out images through robot pose, X and
  Y (and the pipeline's intrinsics); the score is the RMS pixel error over every held-out point.
- Rendered: board images of a simulated UR5e (KinHEC's DH model; an exact arm, and one with DH
  parameter errors: smooth, pose-dependent robot errors) rendered through a lens with distortion,
  with blur and noise, then detected like real images. The X error against the truth, and the
  held-out reprojection as above.

The OpenCV pipeline (REAL_DATA.md): cv2.calibrateCamera on the training images, cv2.solvePnP per
image, cv2.calibrateHandEye (PARK, TSAI and DANIILIDIS; the best of the three is compared), and Y
as the chordal mean of M_i X C_i. handeye: handeye.vision.calibrate_from_detections with the
intrinsics calibrated from the same training images (its default: refined with X and Y when BIC
says so) and, for the real set, also with the intrinsics its cal_data.yaml gives.

    python benchmarks/image_heldout.py [--rigs 6] [--write-docs]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Dict, List, Sequence

import cv2
import handeye
import numpy as np
from _common import DATASETS, machine, replace_section
from covariance_validation import errors_of  # X's error as the covariance reads it
from handeye.chain import chordal_mean
from handeye.progress import Progress
from handeye.vision import Board, calibrate_from_detections, calibrate_intrinsics, detect_images, read_intrinsics
from handeye.vision.intrinsics import Intrinsics
from handeye.vision.pairing import image_pose_pairs
from handeye.vision.render import render, through_lens
from handeye.vision.simulate import board_views
from real_uncertainty import block_z2

ROOT = Path(__file__).resolve().parent.parent
CHARUCO_DIR = DATASETS / "industrial_calibration" / "test_set_charuco"
CHARUCO = "charuco:5x7:0.036195:0.018256:DICT_6X6_250"
OPENCV = {"PARK": cv2.CALIB_HAND_EYE_PARK, "TSAI": cv2.CALIB_HAND_EYE_TSAI, "DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS}
#: The rendered rigs' camera: 1280 x 960 with barrel distortion, and the pinhole the images are
#: first rendered through (wider, so that the lens's corners are covered).
LENS = Intrinsics(np.array([[1000.0, 0.0, 641.5], [0.0, 1002.0, 478.2], [0.0, 0.0, 1.0]]),
                  np.array([-0.12, 0.09, 0.0004, -0.0003, -0.02]), (1280, 960), "rendered lens")
PINHOLE_K = np.array([[1000.0, 0.0, 832.0], [0.0, 1000.0, 624.0], [0.0, 0.0, 1.0]])
PINHOLE_SIZE = (1664, 1248)


def robot_side(robot: np.ndarray, setup: str) -> np.ndarray:
    return robot if setup == "eye_in_hand" else np.linalg.inv(robot)


def opencv_pipeline(detections: Sequence, robot: np.ndarray, setup: str, intr: Intrinsics, method: int):
    """(X, Y, intrinsics) by the OpenCV pipeline on the given detections and intrinsics."""
    cams = []
    for d in detections:
        ok, rvec, tvec = cv2.solvePnP(d.object_points, d.image_points.reshape(-1, 1, 2), intr.K, intr.dist)
        c = np.eye(4)
        c[:3, :3], c[:3, 3] = cv2.Rodrigues(rvec)[0], tvec.ravel()
        cams.append(c)
    cams = np.array(cams)
    m = robot_side(robot, setup)
    R, t = cv2.calibrateHandEye(m[:, :3, :3], m[:, :3, 3], cams[:, :3, :3], cams[:, :3, 3], method=method)
    x = np.eye(4)
    x[:3, :3], x[:3, 3] = R, t.ravel()
    return x, chordal_mean(m @ x @ cams), intr


def handeye_pipeline(detections: Sequence, robot: np.ndarray, setup: str, intr, board, covariance: bool = False,
                     pixels=None):
    """(X, Y, intrinsics) by handeye's default from the detections (and X's covariance)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        cal, report = calibrate_from_detections(detections, robot, board, intr, setup=setup, pixels=pixels)
    y = cal.Y if cal.Y is not None else handeye.chain.fixed_transform(cal, robot[report.used], report.camera_poses)
    out = (cal.X, y, report.final_intrinsics)
    return out + (cal.covariance, cal.reprojection) if covariance else out


def error_z2(x, truth, covariance) -> tuple:
    """X's error normalised by its reported covariance (e^T C^-1 e / 3), for the rotation and the
    translation block; 1 on average when the covariance is right."""
    e = errors_of(x, truth)
    return block_z2(e[:3], covariance[:3, :3]), block_z2(e[3:], covariance[3:, 3:])


def squared_errors(x, y, intr, detections: Sequence, robot: np.ndarray, setup: str) -> np.ndarray:
    """Per held-out point, the squared pixel error of the board projected through the chain."""
    out = []
    for d, m in zip(detections, robot_side(robot, setup)):
        c = np.linalg.inv(m @ x) @ y
        proj = intr.project(d.object_points, cv2.Rodrigues(c[:3, :3])[0], c[:3, 3])
        out.append(np.sum((proj - d.image_points.reshape(-1, 2)) ** 2, axis=1))
    return np.concatenate(out)


def held_out(detections: List, robot: np.ndarray, setup: str, board, folds: int, intrinsics=None) -> Dict[str, float]:
    """Pooled held-out RMS (px) per pipeline over `folds` folds. `intrinsics` None: calibrated on
    each fold's training images (both pipelines), else the ones given."""
    errors: Dict[str, list] = {}
    n = len(detections)
    for fold in range(folds):
        test = list(range(fold, n, folds))
        train = [i for i in range(n) if i not in test]
        d_train, d_test = [detections[i] for i in train], [detections[i] for i in test]
        intr = intrinsics or calibrate_intrinsics([d.image for d in d_train], board, detections=d_train)
        runs = {"handeye": handeye_pipeline(d_train, robot[train], setup, intr, board)}
        for name, method in OPENCV.items():
            runs[f"OpenCV {name}"] = opencv_pipeline(d_train, robot[train], setup, intr, method)
        for name, (x, y, camera) in runs.items():
            errors.setdefault(name, []).append(squared_errors(x, y, camera, d_test, robot[test], setup))
    return {name: float(np.sqrt(np.mean(np.concatenate(v)))) for name, v in errors.items()}


def best_opencv(scores: Dict[str, float]) -> str:
    return min((k for k in scores if k.startswith("OpenCV")), key=lambda k: scores[k])


def real_rows(folds: int) -> List[str]:
    if not (CHARUCO_DIR / "cal_data.yaml").exists():
        print(f"note: {CHARUCO_DIR} not found, real set skipped", file=sys.stderr)
        return []
    paths, robot = image_pose_pairs(CHARUCO_DIR / "cal_data.yaml")
    board = Board.parse(CHARUCO)
    detections = detect_images(paths, board)
    keep = [i for i, d in enumerate(detections) if not isinstance(d, Exception)]
    detections, robot = [detections[i] for i in keep], robot[keep]
    rows = []
    given = read_intrinsics(CHARUCO_DIR / "cal_data.yaml")
    for label, intr in (("calibrated from the training images", None),
                        ("as cal_data.yaml gives them (no distortion)", given)):
        s = held_out(detections, robot, "eye_to_hand", board, folds, intr)
        best = best_opencv(s)
        rows.append(f"| test_set_charuco ({len(detections)} images, {folds} folds) | {label} | {s['handeye']:.3f} | "
                    f"{s['OpenCV PARK']:.3f} | {s['OpenCV TSAI']:.3f} | {s['OpenCV DANIILIDIS']:.3f} | "
                    f"{s['handeye'] / s[best]:.2f} ({best[7:]}) |")
    return rows


#: The rendered rigs' arms: as their DH model says (exact robot poses), and with DH parameter
#: errors of 0.3 mm / 0.3 mrad (smooth, pose-dependent robot errors no per-pose noise model holds).
ARMS = {"exact arm": (0.0, 0.0), "DH errors 0.3 mm / 0.3 mrad": (3e-4, 3e-4)}


def rendered_views(seed: int, setup: str, n_views: int, folder: Path, dh_error=(3e-4, 3e-4)):
    """A simulated recording with its board images rendered and detected: (views, detections)."""
    v = board_views(seed, setup, n_views, board="chessboard:9x6:0.03", intrinsics=LENS, pixel_noise_px=0.0,
                    dh_error=dh_error, min_points=54)
    board = v.board
    paths = []
    for i, cam in enumerate(v.true_camera_poses):
        image = render(board, cam, K=PINHOLE_K, size=PINHOLE_SIZE, seed=seed * 100 + i)
        image = through_lens(image, LENS.K, LENS.dist, K_pinhole=PINHOLE_K, size=LENS.image_size)
        path = folder / f"rig{seed}_{setup}_{i:02d}.png"
        cv2.imwrite(str(path), image)
        paths.append(path)
    return v, detect_images(paths, board)


def rotation_translation_error(x, truth):
    return handeye.transform_difference(x, truth)


#: Where the rendered rigs' intrinsics come from: calibrated from the same images
#: (cv2.calibrateCamera, both pipelines), or given as the lens's true values.
SOURCES = ("calibrated from the images", "given (the lens's true values)")
#: The pixel refinement's intrinsics test as plain BIC, without a detector's bias (docs/methods.md).
PLAIN_BIC = {"detector_bias_px": 0.0}


def rendered_rows(rigs: int, n_views: int, folds: int):
    per_rig = []
    plain_bic = []  # (refined, rotation error, test, pixel sigma, detection error): true intrinsics, plain BIC
    default_refined = []  # whether the default refined the true intrinsics given
    cases = [(arm, setup, seed) for arm in ARMS for setup in ("eye_in_hand", "eye_to_hand") for seed in range(rigs)]
    with tempfile.TemporaryDirectory() as tmp, Progress(len(cases), "image_heldout: rendered rigs") as bar:
        for arm, setup, seed in cases:
            v, detections = rendered_views(seed, setup, n_views, Path(tmp), ARMS[arm])
            keep = [i for i, d in enumerate(detections) if not isinstance(d, Exception)]
            detections, robot = [detections[i] for i in keep], v.robot_poses[keep]
            calibrated = calibrate_intrinsics([d.image for d in detections], v.board, detections=detections)
            for source, intr in zip(SOURCES, (calibrated, LENS)):
                x, _, _, covariance, fit = handeye_pipeline(detections, robot, setup, intr, v.board, covariance=True)
                errors = {"handeye": rotation_translation_error(x, v.X)}
                for name, method in OPENCV.items():
                    errors[f"OpenCV {name}"] = rotation_translation_error(
                        opencv_pipeline(detections, robot, setup, intr, method)[0], v.X)
                reprojection = held_out(detections, robot, setup, v.board, folds,
                                        intrinsics=None if intr is calibrated else intr)
                per_rig.append((arm, setup, source, errors, reprojection, error_z2(x, v.X, covariance)))
                if intr is LENS:
                    default_refined.append((arm, setup, fit["intrinsics_refined"]))
            x, _, _, _, fit = handeye_pipeline(detections, robot, setup, LENS, v.board, covariance=True,
                                               pixels=PLAIN_BIC)
            plain_bic.append((arm, setup, fit["intrinsics_refined"], rotation_translation_error(x, v.X)[0],
                              fit["intrinsics_test"], fit["pixel_sigma_px"], detection_error(v, keep, detections)))
            bar.update()
    rows = []
    for arm in ARMS:
        for setup in ("eye_in_hand", "eye_to_hand"):
            for source in SOURCES:
                group = [(e, r) for a, s, o, e, r, _ in per_rig if (a, s, o) == (arm, setup, source)]
                z2 = np.array([z for a, s, o, _, _, z in per_rig if (a, s, o) == (arm, setup, source)])
                z_rms = np.sqrt(z2.mean(axis=0))
                names = list(group[0][0])
                median = {k: np.median([e[k] for e, _ in group], axis=0) for k in names}
                reproj = {k: float(np.median([r[k] for _, r in group])) for k in names}
                # The best OpenCV method: the smallest rotation error plus translation error / 10 mm per deg.
                best = min((k for k in names if k.startswith("OpenCV")),
                           key=lambda k: median[k][0] + median[k][1] / 10)
                ratio = (median["handeye"][0] / median[best][0], median["handeye"][1] / median[best][1])
                cells = " | ".join(f"{median[k][0]:.4f} deg / {median[k][1]:.3f} mm" for k in names)
                rows.append(f"| {arm} | {setup} ({len(group)} rigs x {n_views} images) | {source} | {cells} | "
                            f"{ratio[0]:.2f} / {ratio[1]:.2f} ({best[7:]}) | {reproj['handeye']:.3f} | "
                            f"{reproj[best]:.3f} | {z_rms[0]:.2f} / {z_rms[1]:.2f} |")
    notes = []
    for arm in ARMS:
        for setup in ("eye_in_hand", "eye_to_hand"):
            got = [g[2:] for g in plain_bic if g[:2] == (arm, setup)]
            ours = [e["handeye"][0] for a, s, o, e, _, _ in per_rig if (a, s, o) == (arm, setup, SOURCES[1])]
            drops = [t[0] for _, _, t, _, _ in got]
            notes.append(f"{arm}, {setup}: plain BIC refined the given intrinsics on {sum(g[0] for g in got)} of "
                         f"{len(got)} rigs (chi-square drop {min(drops):.0f}-{max(drops):.0f} against a penalty of "
                         f"{np.median([t[1] for _, _, t, _, _ in got]):.0f}, at a fitted pixel sigma of "
                         f"{np.median([g[3] for g in got]):.3f} px; the detections lie "
                         f"{np.median([g[4] for g in got]):.3f} px (mean) from the true projections), X's median "
                         f"rotation error {np.median([g[1] for g in got]):.4f} deg (the default: "
                         f"{np.median(ours):.4f} deg, refining them on "
                         f"{sum(r for a, s, r in default_refined if (a, s) == (arm, setup))} of {len(ours)})")
    return rows, notes


def detection_error(v, keep, detections) -> float:
    """Mean distance (px) of the detected corners from the nearest true projection of a board corner
    through the lens (the nearest: a board seen turned is detected in another corner order)."""
    out = []
    corners = v.board.object_points()
    for i, d in zip(keep, detections):
        cam = v.true_camera_poses[i]
        truth = LENS.project(corners, cv2.Rodrigues(cam[:3, :3])[0], cam[:3, 3])
        gaps = np.linalg.norm(d.image_points.reshape(-1, 1, 2) - truth[None], axis=2)
        out.append(gaps.min(axis=1))
    return float(np.mean(np.concatenate(out)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rigs", type=int, default=6, help="rendered rigs per setup (default 6)")
    parser.add_argument("--views", type=int, default=15, help="images per rendered rig (default 15)")
    parser.add_argument("--folds", type=int, default=4)
    parser.add_argument("--write-docs", action="store_true")
    args = parser.parse_args()
    real = real_rows(args.folds)
    rendered, plain_notes = rendered_rows(args.rigs, args.views, args.folds)
    info = machine()
    body = "\n".join([
        f"Measured {info['date']}, handeye {info['handeye']}, OpenCV {info['opencv']}; "
        f"`python benchmarks/image_heldout.py --rigs {args.rigs}`.",
        "",
        "Real images, held out: RMS pixel error of the board projected into each held-out image through its robot "
        "pose, X and Y (and the pipeline's intrinsics), pooled over the held-out points of all folds; lower is "
        "better. Last column: handeye over the best OpenCV pipeline (target: 0.90 or less).",
        "",
        "| data | intrinsics | handeye default (px) | OpenCV PARK | OpenCV TSAI | OpenCV DANIILIDIS | handeye / best |",
        "|---|---|---:|---:|---:|---:|---:|",
        *real,
        "",
        "Rendered images with a known truth (a UR5e, exact or with DH parameter errors, a lens with "
        "barrel distortion, rendered, blurred, noised and detected): median over rigs of X's error against the "
        "truth, the ratio of handeye's to the best OpenCV pipeline's (target: 0.70 or less), the median held-out "
        "reprojection (px), and handeye's error normalised by the covariance it reports (RMS over rigs of "
        "z = sqrt(e^T C^-1 e / 3) per block; 1 when the covariance is right, target 0.8 to 1.25).",
        "",
        "| arm | setup | intrinsics | handeye default | OpenCV PARK | OpenCV TSAI | OpenCV DANIILIDIS | handeye / "
        "best OpenCV, rotation / translation | held out px, handeye | held out px, best OpenCV | handeye z RMS, "
        "rotation / translation |",
        "|---|---|---|---|---|---|---|---:|---:|---:|---:|",
        *rendered,
        "",
        "With the lens's true intrinsics given, the default's test of refining them counts a corner detector's "
        "systematic error of 0.05 px with the pixel noise (`pixels={\"detector_bias_px\": 0.05}`, docs/methods.md); "
        "as plain BIC (`detector_bias_px` 0) it reads: " + "; ".join(plain_notes) + ".",
    ])
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- image_heldout:start -->", "<!-- image_heldout:end -->",
                        body, "Board images, held out: the answer from the pixels against an OpenCV pipeline",
                        create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
