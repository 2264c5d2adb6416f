"""The board reprojected through the chain (handeye.vision.chain_reprojection), the `handeye report`
command, and outputs that are never written half-way: a failing run leaves no file behind."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import handeye
import numpy as np
import pytest
from handeye import vision
from handeye.report import html_report
from handeye.vision import Board, Intrinsics
from handeye.vision.render import IMAGE_SIZE, K, pose, render
from rigs import inverse, transform
from scipy.spatial.transform import Rotation

DATA = Path(__file__).resolve().parent / "data" / "test_set_charuco"
CHARUCO = "charuco:5x7:0.036195:0.018256:DICT_6X6_250"
INTRINSICS = Intrinsics(K, np.zeros(5), IMAGE_SIZE, "rendering.K")
REAL = ["--images", str(DATA / "images"), "--robot-poses", str(DATA / "cal_data.yaml"), "--board", CHARUCO,
        "--intrinsics", str(DATA / "cal_data.yaml"), "--setup", "eye_to_hand"]


def handeye_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "handeye", *map(str, args)], capture_output=True, text=True,
                          timeout=180, cwd=cwd)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """10 rendered ChArUco views of a known eye-in-hand rig; robot pose 4 is off by 2 degrees."""
    folder = tmp_path_factory.mktemp("views")
    board = Board.parse(CHARUCO)
    rng = np.random.default_rng(11)
    X = transform(Rotation.from_euler("xyz", [4.0, -3.0, 88.0], degrees=True).as_matrix(), [0.05, -0.02, 0.09])
    base_T_target = transform(Rotation.from_euler("x", 180, degrees=True).as_matrix(), [0.6, 0.1, 0.0])
    paths, robot = [], []
    for k in range(10):
        cam = pose(rng.uniform(15, 35), rng.uniform(0, 360), rng.uniform(-40, 40),
                   (rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), rng.uniform(0.45, 0.6)), board)
        robot.append(base_T_target @ inverse(cam) @ inverse(X))
        path = folder / f"view{k:02d}.png"
        cv2.imwrite(str(path), render(board, cam, seed=k))
        paths.append(path)
    robot = np.array(robot)
    bent = robot.copy()
    bent[4, :3, :3] = bent[4, :3, :3] @ Rotation.from_euler("y", 2.0, degrees=True).as_matrix()
    return paths, robot, bent


def test_chain_reprojection_matches_pnp_on_exact_robot_poses(rendered):
    paths, robot, _ = rendered
    cal, report = vision.calibrate_from_images(paths, robot, CHARUCO, INTRINSICS, setup="eye_in_hand")
    views = vision.chain_reprojection(cal, report, robot[report.used])
    assert [v.index for v in views] == report.used == list(range(10))
    for v in views:
        # exact robot poses: the chain is as good as the image's own PnP pose, to a fraction of a pixel
        assert v.rms_px < v.pnp_rms_px + 0.5, (v.index, v.rms_px, v.pnp_rms_px)
        assert v.detected_px.shape == v.predicted_px.shape == (len(v.detected_px), 2)


@pytest.mark.filterwarnings("ignore::handeye.WeakDataWarning")
def test_chain_reprojection_singles_out_a_bad_robot_pose(rendered):
    paths, _, bent = rendered
    cal, report = vision.calibrate_from_images(paths, bent, CHARUCO, INTRINSICS, setup="eye_in_hand")
    views = {v.index: v for v in vision.chain_reprojection(cal, report, bent[report.used])}
    others = [v.rms_px for k, v in views.items() if k != 4]
    # 2 degrees at about half a metre is about 17 mm, some 30 px in an 900 px focal length camera
    assert views[4].rms_px > 10 and views[4].rms_px > 5 * max(others), (views[4].rms_px, others)
    assert views[4].outlier  # RANSAC set it aside too
    text = html_report(cal, bent[report.used], report.camera_poses, images=list(views.values()))
    assert "Board reprojection through the chain" in text
    for svg in re.findall(r"<svg.*?</svg>", text, flags=re.S):
        ET.fromstring(svg)
    # the overlay shows the worst image kept, one error line per detected point
    overlay = re.findall(r"<svg.*?</svg>", text, flags=re.S)[-1]
    worst = max((v for v in views.values() if not v.outlier), key=lambda v: v.rms_px)
    assert f"image {worst.index} " in overlay and overlay.count("<line") == len(worst.detected_px)


def test_real_charuco_chain_reprojection(tmp_path):
    """On the real recording the chain's reprojection is worse than every image's own PnP fit
    (robot and X add to the camera's error) but within a few pixels; the command line prints the
    table and the report carries the plots."""
    out = handeye_cli("calibrate", *REAL, "--report", tmp_path / "r.html")
    assert out.returncode == 0, out.stderr
    rows = [line.split() for line in out.stdout.splitlines() if re.match(r"\s+\d+\s+\d+\.webp", line)]
    assert len(rows) == 16
    pnp, chain = np.array([float(r[3]) for r in rows]), np.array([float(r[4]) for r in rows])
    assert np.all(chain > pnp) and np.all(pnp < 1.1) and np.median(chain) < 5.0, (pnp, chain)
    assert "detecting the board: 16/16" in out.stderr  # progress, in a log: tenths and the end
    text = (tmp_path / "r.html").read_text()
    assert "Board reprojection through the chain" in text and text.count("<svg") >= 5


def test_report_command_on_the_example(tmp_path):
    out = handeye_cli("report", "--example", "-o", tmp_path / "example.html")
    assert out.returncode == 0, out.stderr
    assert "eye_to_hand calibration of the bundled MoveIt sample" in out.stdout
    text = (tmp_path / "example.html").read_text()
    assert text.startswith("<!DOCTYPE html>") and "rotation residual per pose" in text
    needs_output = handeye_cli("report", "--example")
    assert needs_output.returncode == 2 and "--output" in needs_output.stderr


def test_report_command_from_images(tmp_path):
    out = handeye_cli("report", *REAL, "--output", tmp_path / "images.html")
    assert out.returncode == 0, out.stderr
    assert "Board reprojection through the chain" in (tmp_path / "images.html").read_text()


# --- never half-way --------------------------------------------------------------------------------

def _outputs(tmp_path):
    return ["--export", tmp_path / "x.json", "--export", tmp_path / "x.urdf", "--report", tmp_path / "r.html"]


def _nothing_written(tmp_path, out, *fragments):
    assert out.returncode != 0
    for fragment in fragments:
        assert str(fragment) in out.stderr, (fragment, out.stderr)
    assert "Traceback" not in out.stderr
    for name in ("x.json", "x.urdf", "r.html", "late.yaml"):
        assert not (tmp_path / name).exists(), name
    assert not list(tmp_path.glob("*.tmp")), "a temporary file was left behind"


def test_malformed_pose_file_writes_nothing(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("units: m\nsetup: eye_in_hand\nposes:\n  - robot: {translation: [0, 0, 0]}\n    camera: [[1]]\n")
    _nothing_written(tmp_path, handeye_cli("calibrate", bad, *_outputs(tmp_path)), bad, "poses[0].robot")
    _nothing_written(tmp_path, handeye_cli("report", bad, "-o", tmp_path / "r.html"), bad)


def test_one_bad_export_writes_no_file_at_all(tmp_path):
    """The good exports come first on the command line, the bad one last: still nothing is written."""
    for late in (tmp_path / "no_such_folder" / "late.yaml", tmp_path / "late.unknown"):
        out = handeye_cli("calibrate", "--example", *_outputs(tmp_path), "--export", late)
        _nothing_written(tmp_path, out, late)


def test_images_that_give_no_calibration_write_nothing(tmp_path):
    """Three images, two unreadable: the error names each image and why, and no output appears."""
    images = tmp_path / "images"
    images.mkdir()
    cv2.imwrite(str(images / "0.png"), np.full((600, 800), 200, np.uint8))  # no board
    (images / "1.png").write_bytes(b"\x89PNG truncated")  # unreadable
    (images / "2.png").write_bytes(b"")  # empty
    poses = tmp_path / "robot.json"
    poses.write_text('{"units": "m", "robot_poses": ' + str([np.eye(4).tolist()] * 3) + "}")
    out = handeye_cli("calibrate", "--images", images, "--robot-poses", poses, "--board", CHARUCO,
                      "--intrinsics", DATA / "cal_data.yaml", "--setup", "eye_in_hand", *_outputs(tmp_path))
    _nothing_written(tmp_path, out, "0 of 3 images", "0.png", "board not found", "1.png", "2.png",
                     "not a readable image")


def test_pose_file_naming_a_missing_image_writes_nothing(tmp_path):
    poses = tmp_path / "robot.json"
    poses.write_text('{"units": "m", "robot_poses": ' + str([np.eye(4).tolist()] * 2)
                     + ', "images": ["a.png", "gone.png"]}')
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((10, 10), np.uint8))
    out = handeye_cli("calibrate", "--robot-poses", poses, "--board", CHARUCO, "--setup", "eye_in_hand",
                      *_outputs(tmp_path))
    _nothing_written(tmp_path, out, poses, "images[1]", "gone.png")


def test_export_folder_checked_before_the_report_is_written(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        out = handeye_cli("report", "--example", "-o", tmp_path / "missing" / "r.html")
    assert out.returncode == 1 and "missing" in out.stderr and "does not exist" in out.stderr
