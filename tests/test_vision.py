"""handeye.vision: board specs, intrinsics files, detection and PnP on rendered images with known
poses (every board type), the planar-pose ambiguity and its resolution by the robot poses, the
real ChArUco recording end to end (tests/data/test_set_charuco), and clear errors for bad input."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import cv2  # the test extra requires OpenCV >= 4.7 (cv2.aruco.CharucoDetector)
import handeye
import numpy as np
import pytest
import yaml
from handeye import vision
from handeye.vision import Board, Intrinsics
from handeye.vision.render import IMAGE_SIZE, K, pose, render
from rigs import inverse, rotation_error_deg, transform, translation_error_mm
from scipy.spatial.transform import Rotation

DATA = Path(__file__).resolve().parent / "data" / "test_set_charuco"
CHARUCO = "charuco:5x7:0.036195:0.018256:DICT_6X6_250"
INTRINSICS = Intrinsics(K, np.zeros(5), IMAGE_SIZE, "rendering.K")

#: One spec per board type, and the distance (m) it is rendered at.
SYNTHETIC = [
    ("chessboard:9x6:0.025", 0.45),
    (CHARUCO, 0.5),
    ("circles:4x11:0.02:asymmetric", 0.45),
    ("circles:4x5:0.03:symmetric", 0.45),
    ("aruco:5x7:0.04:0.01:DICT_4X4_50", 0.75),
]
#: (tilt, tilt axis, spin about the normal) in degrees; the symmetric circle grid cannot tell a spin
#: beyond 90 degrees from its half-turn (see detect.py), so it gets the first two only.
VIEWS = [(25.0, 30.0, 10.0), (15.0, 100.0, -60.0), (35.0, 200.0, 170.0), (0.0, 0.0, 5.0)]


# --- board specs ----------------------------------------------------------------------------------

def test_board_specs_parse():
    b = Board.parse("chessboard:9x6:0.025")
    assert (b.kind, b.cols, b.rows, b.size) == ("chessboard", 9, 6, 0.025)
    pts = b.object_points()
    assert pts.shape == (54, 3) and np.allclose(pts[1], [0.025, 0, 0]) and np.allclose(pts[9], [0, 0.025, 0])
    c = Board.parse(CHARUCO)
    assert (c.cols, c.rows, c.marker, c.dictionary) == (5, 7, 0.018256, "DICT_6X6_250")
    np.testing.assert_allclose(c.object_points(), c.opencv_board().getChessboardCorners(), atol=1e-7)
    assert Board.parse("charuco:5x7:0.036195:0.018256:10").dictionary == "DICT_6X6_250"  # cal_data.yaml's number
    assert Board.parse("charuco:5x7:0.036195:0.018256:6x6_250").dictionary == "DICT_6X6_250"
    assert Board.parse("charuco:5x6:0.04:0.02:DICT_5X5_100:legacy").opencv_board().getLegacyPattern()
    a = Board.parse("circles:4x11:0.02:asymmetric")
    pts = a.object_points()
    assert a.asymmetric and pts.shape == (44, 3)
    assert np.allclose(pts[1], [0.04, 0, 0]) and np.allclose(pts[4], [0.02, 0.02, 0])  # OpenCV's sample layout
    assert not a.symmetric_under_half_turn and Board.parse("circles:4x5:0.03:symmetric").symmetric_under_half_turn
    g = Board.parse("aruco:5x7:0.04:0.01:DICT_4X4_50")
    cv_points = np.asarray(g.opencv_board().getObjPoints(), float).reshape(-1, 3)
    np.testing.assert_allclose(g.object_points(), cv_points, atol=1e-7)
    ids = Board.parse("aruco:2x2:0.04:0.01:DICT_4X4_50:first=8").opencv_board().getIds()
    assert ids.ravel().tolist() == [8, 9, 10, 11]
    assert Board.parse(b) is b


@pytest.mark.parametrize("spec, part", [
    ("hexagon:9x6:0.025", "board type 'hexagon'"),
    ("chessboard:9x6", "fields"),
    ("chessboard:9by6:0.025", "size '9by6'"),
    ("chessboard:9x0:0.025", "size '9x0'"),
    ("chessboard:9x6:abc", "square side 'abc'"),
    ("chessboard:9x6:25", "did you give millimetres"),
    ("chessboard:9x6:-0.025", "square side '-0.025'"),
    ("charuco:5x7:0.036:0.04:DICT_6X6_250", "marker side '0.04'"),
    ("charuco:5x7:0.036:0.018:DICT_6X6_999", "dictionary 'DICT_6X6_999'"),
    ("charuco:5x7:0.036:0.018:99", "dictionary '99'"),
    ("charuco:5x7:0.036:0.018:DICT_6X6_250:old", "option 'old'"),
    ("charuco:20x20:0.036:0.018:DICT_4X4_50", "has 50 markers"),
    ("circles:4x11:0.02:diagonal", "grid type 'diagonal'"),
    ("aruco:5x7:0.04:0.01", "fields"),
    ("aruco:10x10:0.04:0.01:DICT_4X4_50", "has 50 markers"),
    ("aruco:5x7:0.04:0.01:DICT_4X4_50:first=x", "option 'first=x'"),
])
def test_bad_board_specs_name_the_part(spec, part):
    with pytest.raises(handeye.InvalidInputError) as err:
        Board.parse(spec)
    text = str(err.value)
    assert repr(spec) in text and part in text and "expected" in text


def test_board_must_be_a_spec():
    with pytest.raises(handeye.InvalidInputError, match="spec string"):
        Board.parse(42)


# --- intrinsics files -----------------------------------------------------------------------------

K_REAL = [[1352.02747, 0.0, 789.67065], [0.0, 1356.14287, 627.2995], [0.0, 0.0, 1.0]]


def test_intrinsics_opencv_filestorage(tmp_path):
    path = str(tmp_path / "camera.yaml")
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 1600)
    fs.write("image_height", 1200)
    fs.write("camera_matrix", np.array(K_REAL))
    fs.write("distortion_coefficients", np.array([[0.1, -0.2, 0.001, 0.002, 0.03]]))
    fs.release()
    assert Path(path).read_text().startswith("%YAML") and "!!opencv-matrix" in Path(path).read_text()
    intr = vision.read_intrinsics(path)
    np.testing.assert_allclose(intr.K, K_REAL)
    np.testing.assert_allclose(intr.dist, [0.1, -0.2, 0.001, 0.002, 0.03])
    assert intr.image_size == (1600, 1200) and intr.source == path
    # OpenCV <= 4 writes "%YAML:1.0" (OpenCV 5: "%YAML 1.2"), e.g. OpenCV's calibration sample output
    old = tmp_path / "out_camera_data.yml"
    old.write_text("%YAML:1.0\n---\ncalibration_time: \"Mon Jan  1 00:00:00 2024\"\nimage_width: 1600\n"
                   "image_height: 1200\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                   "   data: [ 1.3520274700000000e+03, 0., 7.8967065000000000e+02, 0.,\n"
                   "       1.3561428700000000e+03, 6.2729950000000000e+02, 0., 0., 1. ]\n"
                   "distortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n   dt: d\n"
                   "   data: [ -1.0e-01, 2.0e-02, 0., 0., 0. ]\navg_reprojection_error: 3.1e-01\n")
    intr = vision.read_intrinsics(old)
    np.testing.assert_allclose(intr.K, K_REAL)
    np.testing.assert_allclose(intr.dist, [-0.1, 0.02, 0, 0, 0])


def test_intrinsics_ros_camera_info(tmp_path):
    path = tmp_path / "camera_info.yaml"
    path.write_text(
        "image_width: 1600\nimage_height: 1200\ncamera_name: mako\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [1352.02747, 0, 789.67065, 0, 1356.14287, 627.2995, 0, 0, 1]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.1, -0.2, 0.0, 0.0, 0.0]\n"
        "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n")
    intr = vision.read_intrinsics(path)
    np.testing.assert_allclose(intr.K, K_REAL)
    np.testing.assert_allclose(intr.dist, [0.1, -0.2, 0, 0, 0])
    assert intr.image_size == (1600, 1200)
    ros2 = tmp_path / "ros2.yaml"
    ros2.write_text("width: 1600\nheight: 1200\ndistortion_model: plumb_bob\nd: [0, 0, 0, 0, 0]\n"
                    "k: [1352.02747, 0, 789.67065, 0, 1356.14287, 627.2995, 0, 0, 1]\n")
    np.testing.assert_allclose(vision.read_intrinsics(ros2).K, K_REAL)


def test_intrinsics_json_and_plain_values(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text(json.dumps({"K": K_REAL, "dist_coeffs": [0.0, 0.0, 0.0, 0.0]}))
    intr = vision.read_intrinsics(path)
    np.testing.assert_allclose(intr.K, K_REAL)
    assert intr.dist.shape == (4,) and intr.image_size is None
    # ROS-Industrial's cal_data.yaml: fx, fy, cx, cy under "intrinsics", no distortion.
    intr = vision.read_intrinsics(DATA / "cal_data.yaml")
    np.testing.assert_allclose(intr.K, K_REAL)
    np.testing.assert_array_equal(intr.dist, np.zeros(5))


@pytest.mark.parametrize("text, fragment", [
    ("camera_matrix: [[1, 0], [0, 1]]\n", "camera matrix has shape (2, 2)"),
    ("camera_matrix: {rows: 3, cols: 3, data: [1, 2, 3]}\n", "says 3x3 but data has 3 numbers"),
    ("camera_matrix: [[-5, 0, 1], [0, 5, 1], [0, 0, 1]]\n", "fx, fy > 0"),
    ("K: [1, 0, 1, 0, 1, 1, 0, 0, 1]\ndistortion_model: mei\nD: [0, 0, 0, 0]\n", "'mei' is not one handeye knows"),
    ("K: [1, 0, 1, 0, 1, 1, 0, 0, 1]\ndistortion_model: equidistant\nD: [0, 0, 0, 0, 0]\n", "4 finite coefficients"),
    ("K: [1, 0, 1, 0, 1, 1, 0, 0, 1]\ndistortion_model: equidistant\n", "no distortion coefficients"),
    ("K: [1, 0, 1, 0, 1, 1, 0, 0, 1]\nD: [0, 0, 0]\n", "3 distortion coefficients"),
    ("fx: 1000\nfy: 1000\ncx: 500\n", 'no "cy"'),
    ("width: 3\n", "has no camera matrix"),
    ("camera_matrix: [[1, 0, 1], [0, 1, 1]\n", "not valid YAML"),
])
def test_bad_intrinsics_files_name_the_file(tmp_path, text, fragment):
    path = tmp_path / "camera.yaml"
    path.write_text(text)
    with pytest.raises(handeye.PoseFileError) as err:
        vision.read_intrinsics(path)
    assert str(path) in str(err.value) and fragment in str(err.value)


def test_missing_intrinsics_file(tmp_path):
    with pytest.raises(handeye.PoseFileError, match="intrinsics file not found"):
        vision.read_intrinsics(tmp_path / "nope.yaml")


# --- synthetic images: every board type -----------------------------------------------------------

def _views(spec):
    return VIEWS[:2] if spec.endswith(":symmetric") else VIEWS


@pytest.mark.parametrize("spec, distance", SYNTHETIC,
                         ids=["chessboard", "charuco", "circles-asym", "circles-sym", "aruco"])
def test_rendered_board_pose_is_recovered(spec, distance):
    board = Board.parse(spec)
    for k, (tilt, axis, spin) in enumerate(_views(spec)):
        truth = pose(tilt, axis, spin, (0.01, -0.005, distance), board)
        image = render(board, truth, seed=k)
        det = vision.detect_board(image, board, name=f"view {k}")
        est = vision.estimate_pose(det.object_points, det.image_points, INTRINSICS)
        rot, trans = rotation_error_deg(est.camera_T_target, truth), translation_error_mm(est.camera_T_target, truth)
        assert rot < 0.5 and trans < 3.0, f"{spec} view {k}: {rot:.3f} deg, {trans:.2f} mm ({det.note})"
        assert est.rms_px < 0.6 and not est.ambiguous
        # the measured errors, for the report: chessboard, ChArUco and circles ~0.01 deg / <0.1 mm,
        # ArUco ~0.04 deg / ~0.5 mm (marker corners are less precise than chessboard corners)
        assert rot < 0.1 and trans < 1.0


def test_chessboard_turned_upside_down_keeps_its_frame():
    # OpenCV may list the corners from the other end; the black outer square fixes the order.
    board = Board.parse("chessboard:9x6:0.025")
    for spin in (178.0, -175.0, 90.0):
        truth = pose(20.0, 60.0, spin, (0.0, 0.0, 0.45), board)
        det = vision.detect_board(render(board, truth), board)
        est = vision.estimate_pose(det.object_points, det.image_points, INTRINSICS)
        assert rotation_error_deg(est.camera_T_target, truth) < 0.1


def test_chessboard_order_from_its_inner_squares_when_the_outer_ones_are_hidden():
    # Seen upside down with its outer corner squares out of view (a board filling the image), the
    # order must still come from the colours: the inner squares lie between detected corners.
    # The rule of the image's x axis would turn this board's frame by 180 degrees.
    from handeye.vision.detect import _orient, as_grey
    board = Board.parse("chessboard:9x6:0.025")
    truth = pose(20.0, 60.0, 178.0, (0.0, 0.0, 0.45), board)
    grey = as_grey(render(board, truth))
    right = vision.detect_board(grey, board).image_points.reshape(-1, 2)
    hidden = np.full_like(grey, 150)
    hull = cv2.convexHull(right.astype(np.float32)).astype(np.int32)
    mask = np.zeros_like(grey)
    cv2.fillConvexPoly(mask, hull, 255)
    hidden[mask > 0] = grey[mask > 0]
    for given in (right, right[::-1].copy()):  # OpenCV may start from either end
        chosen, note = _orient(given, board.object_points(), board, hidden)
        assert np.array_equal(chosen, right), note
        assert "chosen by the image" not in note


# The robust default's thresholds follow the (tiny) noise of rendered images, so it may set aside
# a pose or two with a WeakDataWarning; that is not what these tests are about.
@pytest.mark.filterwarnings("ignore::handeye.WeakDataWarning")
def test_rendered_images_to_x(tmp_path):
    """calibrate_from_images on rendered ChArUco images of a known eye-in-hand rig."""
    board = Board.parse(CHARUCO)
    rng = np.random.default_rng(3)
    X = transform(Rotation.from_euler("xyz", [3.0, -2.0, 91.0], degrees=True).as_matrix(), [0.05, -0.03, 0.08])
    base_T_target = transform(Rotation.from_euler("x", 180, degrees=True).as_matrix(), [0.6, 0.1, 0.0])
    paths, robot = [], []
    for k in range(8):
        cam = pose(rng.uniform(15, 35), rng.uniform(0, 360), rng.uniform(-40, 40),
                   (rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), rng.uniform(0.45, 0.6)), board)
        robot.append(base_T_target @ inverse(cam) @ inverse(X))  # base_T_flange X camera_T_target = base_T_target
        path = tmp_path / f"view{k}.png"
        cv2.imwrite(str(path), render(board, cam, seed=k))
        paths.append(path)
    cal, report = vision.calibrate_from_images(paths, np.array(robot), CHARUCO, INTRINSICS, setup="eye_in_hand")
    assert report.used == list(range(8)) and not report.rejected
    assert rotation_error_deg(cal.X, X) < 0.05 and translation_error_mm(cal.X, X) < 0.5
    # without intrinsics they are calibrated from the same images
    cal2, report2 = vision.calibrate_from_images(paths, np.array(robot), CHARUCO, None, setup="eye_in_hand",
                                                 intrinsics_flags=cv2.CALIB_FIX_K3)
    intr = report2.intrinsics
    assert intr.rms_px is not None and intr.rms_px < 0.2 and len(intr.images_used) == 8
    assert abs(intr.fx / K[0, 0] - 1) < 0.01 and abs(intr.fy / K[1, 1] - 1) < 0.01
    assert rotation_error_deg(cal2.X, X) < 0.3 and translation_error_mm(cal2.X, X) < 3.0
    assert "used" in report.summary() and json.dumps(report.to_dict())
    # camera poses alone, without X
    poses, used_intrinsics = vision.camera_poses_from_images(paths, CHARUCO, INTRINSICS)
    assert used_intrinsics is INTRINSICS and all(p.usable for p in poses)
    np.testing.assert_allclose(np.stack([p.camera_T_target for p in poses]), report.camera_poses)


#: A 1280 x 960 lens with barrel distortion, and the wider pinhole the images are first rendered
#: through (benchmarks/image_heldout.py's rendered rigs).
LENS = Intrinsics(np.array([[1000.0, 0.0, 641.5], [0.0, 1002.0, 478.2], [0.0, 0.0, 1.0]]),
                  np.array([-0.12, 0.09, 0.0004, -0.0003, -0.02]), (1280, 960), "rendered lens")
PINHOLE_K = np.array([[1000.0, 0.0, 832.0], [0.0, 1000.0, 624.0], [0.0, 0.0, 1.0]])


@pytest.mark.filterwarnings("ignore::handeye.WeakDataWarning")
def test_given_right_intrinsics_are_not_bent_to_the_detectors_bias(tmp_path):
    """Rendered, blurred and detected chessboards of an exact arm, with the lens's true intrinsics
    given: the detector's errors (0.13 px from the true projections, shared over each image) are
    no reason to refine the intrinsics. Without the detector's bias in the test (DETECTOR_BIAS_PX)
    BIC refined them here (chi-square drop 119 at the fitted 0.02 px against a penalty of 66), the
    principal point moved 0.37 px and X's rotation error rose from 0.0012 to 0.022 deg."""
    from handeye.vision.render import through_lens
    from handeye.vision.simulate import board_views

    v = board_views(0, "eye_in_hand", 15, board="chessboard:9x6:0.03", intrinsics=LENS, pixel_noise_px=0.0,
                    dh_error=(0.0, 0.0), min_points=54)
    paths = []
    for i, cam in enumerate(v.true_camera_poses):
        image = render(v.board, cam, K=PINHOLE_K, size=(1664, 1248), seed=i)
        paths.append(tmp_path / f"view{i:02d}.png")
        cv2.imwrite(str(paths[-1]), through_lens(image, LENS.K, LENS.dist, K_pinhole=PINHOLE_K, size=LENS.image_size))
    detections = vision.detect_images(paths, v.board)
    assert not any(isinstance(d, Exception) for d in detections)
    cal, report = vision.calibrate_from_detections(detections, v.robot_poses, v.board, LENS, setup="eye_in_hand")
    drop, penalty = cal.reprojection["intrinsics_test"]
    assert not cal.reprojection["intrinsics_refined"] and drop < penalty, (drop, penalty)
    np.testing.assert_array_equal(report.final_intrinsics.K, LENS.K)
    assert rotation_error_deg(cal.X, v.X) < 0.005 and translation_error_mm(cal.X, v.X) < 0.05
    # Plain BIC (no detector bias) refines them, and X's rotation follows the principal point.
    plain, _ = vision.calibrate_from_detections(detections, v.robot_poses, v.board, LENS, setup="eye_in_hand",
                                                pixels={"detector_bias_px": 0.0})
    assert plain.reprojection["intrinsics_refined"] and rotation_error_deg(plain.X, v.X) > 0.01


# --- the fisheye model ----------------------------------------------------------------------------

K_FISHEYE = np.array([[520.0, 0.0, 398.0], [0.0, 522.0, 303.0], [0.0, 0.0, 1.0]])
D_FISHEYE = np.array([0.04, -0.012, 0.003, -0.0005])


def test_fisheye_intrinsics_from_a_ros_camera_info(tmp_path):
    path = tmp_path / "fisheye.yaml"
    path.write_text("image_width: 800\nimage_height: 600\ndistortion_model: equidistant\n"
                    f"camera_matrix: {{rows: 3, cols: 3, data: {K_FISHEYE.ravel().tolist()}}}\n"
                    f"distortion_coefficients: {{rows: 1, cols: 4, data: {D_FISHEYE.tolist()}}}\n")
    intr = vision.read_intrinsics(path)
    assert intr.model == "fisheye" and np.array_equal(intr.dist, D_FISHEYE) and intr.to_dict()["model"] == "fisheye"
    assert "fisheye" in intr.summary()
    with pytest.raises(handeye.InvalidInputError, match="4 finite coefficients"):
        Intrinsics(K_FISHEYE, np.zeros(5), model="fisheye")
    with pytest.raises(handeye.InvalidInputError, match="model 'omni'"):
        Intrinsics(K_FISHEYE, np.zeros(4), model="omni")


def test_fisheye_pose_from_points_and_the_wrong_model_shows():
    """Points projected by cv2.fisheye give their pose back under the fisheye model. Read with the
    pinhole model (the mistake the model key prevents) a board off the optical axis still fits to
    about 2 px, which a reprojection limit would let through, but its pose is degrees off."""
    board = Board.parse(CHARUCO)
    obj = board.object_points()
    fisheye = Intrinsics(K_FISHEYE, D_FISHEYE, IMAGE_SIZE, model="fisheye")
    for k, view in enumerate(VIEWS):
        truth = pose(*view, (0.15, -0.1, 0.35), board)
        img = fisheye.project(obj, cv2.Rodrigues(truth[:3, :3])[0], truth[:3, 3])
        img = img + np.random.default_rng(k).normal(0, 0.2, img.shape)
        est = vision.estimate_pose(obj, img, fisheye)
        # 0.2 px of noise on a board of 24 corners moves the pose by up to a few tenths of a degree
        assert rotation_error_deg(est.camera_T_target, truth) < 0.5 and translation_error_mm(est.camera_T_target,
                                                                                             truth) < 2.0
        assert est.rms_px < 0.4
        exact = vision.estimate_pose(obj, fisheye.project(obj, cv2.Rodrigues(truth[:3, :3])[0], truth[:3, 3]),
                                     fisheye)
        assert rotation_error_deg(exact.camera_T_target, truth) < 1e-6 and exact.rms_px < 1e-6
        wrong = vision.estimate_pose(obj, img, Intrinsics(K_FISHEYE, np.zeros(5), IMAGE_SIZE))
        assert wrong.rms_px > 5 * est.rms_px
        assert rotation_error_deg(wrong.camera_T_target, truth) > 5 or translation_error_mm(wrong.camera_T_target,
                                                                                            truth) > 8


@pytest.mark.filterwarnings("ignore::handeye.WeakDataWarning")
def test_rendered_fisheye_images_to_x(tmp_path):
    """calibrate_from_images on ChArUco images rendered through a fisheye lens of a known rig."""
    from handeye.vision.render import to_fisheye

    board = Board.parse(CHARUCO)
    rng = np.random.default_rng(8)
    X = transform(Rotation.from_euler("xyz", [-4.0, 6.0, 92.0], degrees=True).as_matrix(), [0.04, -0.03, 0.07])
    base_T_target = transform(Rotation.from_euler("x", 180, degrees=True).as_matrix(), [0.5, 0.1, 0.0])
    paths, robot = [], []
    for k in range(8):
        cam = pose(rng.uniform(15, 35), rng.uniform(0, 360), rng.uniform(-40, 40),
                   (rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), rng.uniform(0.3, 0.4)), board)
        robot.append(base_T_target @ inverse(cam) @ inverse(X))
        path = tmp_path / f"fisheye{k}.png"
        cv2.imwrite(str(path), to_fisheye(render(board, cam, seed=k), K_FISHEYE, D_FISHEYE))
        paths.append(path)
    fisheye = Intrinsics(K_FISHEYE, D_FISHEYE, IMAGE_SIZE, "test", model="fisheye")
    cal, report = vision.calibrate_from_images(paths, np.array(robot), CHARUCO, fisheye, setup="eye_in_hand")
    assert report.used == list(range(8)), report.rejected
    assert max(report.images[i].rms_px for i in report.used) < 0.5
    assert rotation_error_deg(cal.X, X) < 0.1 and translation_error_mm(cal.X, X) < 1.0
    views = vision.chain_reprojection(cal, report, np.array(robot)[report.used])
    assert max(v.rms_px for v in views) < 1.0  # the chain reprojects through the fisheye model too


def test_fisheye_intrinsics_calibrated_from_wide_rendered_views(tmp_path):
    """Without intrinsics, camera_model="fisheye" calibrates OpenCV's fisheye model from the same
    images (views reaching into the image corners, rendered through the lens from a wide pinhole
    image), and X follows."""
    from handeye.vision.render import to_fisheye

    board = Board.parse(CHARUCO)
    wide = np.array([[420.0, 0.0, 799.5], [0.0, 420.0, 599.5], [0.0, 0.0, 1.0]])
    rng = np.random.default_rng(21)
    X = transform(Rotation.from_euler("xyz", [2.0, -5.0, 89.0], degrees=True).as_matrix(), [0.03, 0.02, 0.06])
    base_T_target = transform(Rotation.from_euler("x", 180, degrees=True).as_matrix(), [0.5, 0.0, 0.0])
    paths, robot = [], []
    centres = [(x, y) for x in (-0.2, 0.0, 0.2) for y in (-0.13, 0.0, 0.13)] + [(0.1, 0.07), (-0.1, -0.07), (0.0, 0.1)]
    for k, (cx, cy) in enumerate(centres):
        cam = pose(rng.uniform(10, 35), rng.uniform(0, 360), rng.uniform(-40, 40), (cx, cy, rng.uniform(0.3, 0.38)),
                   board)
        robot.append(base_T_target @ inverse(cam) @ inverse(X))
        pinhole = render(board, cam, K=wide, size=(1600, 1200), seed=k)
        path = tmp_path / f"wide{k:02d}.png"
        cv2.imwrite(str(path), to_fisheye(pinhole, K_FISHEYE, D_FISHEYE, K_pinhole=wide, size=IMAGE_SIZE))
        paths.append(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        cal, report = vision.calibrate_from_images(paths, np.array(robot), CHARUCO, None, setup="eye_in_hand",
                                                   camera_model="fisheye")
    intr = report.intrinsics
    assert intr.model == "fisheye" and intr.rms_px < 0.5 and len(intr.images_used) == len(paths), intr.summary()
    assert abs(intr.fx / K_FISHEYE[0, 0] - 1) < 0.01 and abs(intr.fy / K_FISHEYE[1, 1] - 1) < 0.01
    assert abs(intr.cx - K_FISHEYE[0, 2]) < 3 and abs(intr.cy - K_FISHEYE[1, 2]) < 3
    assert rotation_error_deg(cal.X, X) < 0.2 and translation_error_mm(cal.X, X) < 2.0
    with pytest.raises(handeye.InvalidInputError, match="model 'kb8'"):
        vision.calibrate_intrinsics(paths, CHARUCO, model="kb8")


# --- the planar-pose ambiguity --------------------------------------------------------------------

def _project(obj, T, seed, noise=0.5):
    rvec = cv2.Rodrigues(T[:3, :3])[0]
    img, _ = cv2.projectPoints(obj, rvec, T[:3, 3], K, None)
    return img.reshape(-1, 2) + np.random.default_rng(seed).normal(0, noise, (len(obj), 2))


def _fooling_seed(obj, truth, noise):
    """A noise seed for which IPPE's better-fitting pose is clearly the wrong one."""
    for seed in range(200):
        est = vision.estimate_pose(obj, _project(obj, truth, seed, noise), INTRINSICS)
        wrong, other = rotation_error_deg(est.camera_T_target, truth), rotation_error_deg(est.alternative, truth)
        if est.ambiguous and wrong > other + 5.0:
            return seed
    raise AssertionError("no seed makes the far board's pose flip")


def test_far_face_on_board_is_flagged_ambiguous():
    obj = Board.parse(CHARUCO).object_points()
    near = vision.estimate_pose(obj, _project(obj, pose(30, 45, 0, (0, 0, 0.5), Board.parse(CHARUCO)), 0), INTRINSICS)
    assert not near.ambiguous and near.ambiguity_ratio < 0.2
    far_truth = pose(4, 45, 0, (0.0, 0.0, 2.5), Board.parse(CHARUCO))  # 0.18 x 0.25 m board, 2.5 m away
    far = vision.estimate_pose(obj, _project(obj, far_truth, 1), INTRINSICS)
    assert far.ambiguous and far.ambiguity_ratio > 0.8 and far.alternative is not None
    assert far.solution_angle_deg > 1.0


def test_ambiguous_pose_resolved_by_the_robot_poses():
    board = Board.parse(CHARUCO)
    obj = board.object_points()
    rng = np.random.default_rng(11)
    # eye-to-hand: X = base_T_camera, W = flange_T_target
    X = transform(Rotation.from_euler("xyz", [100, -5, 30], degrees=True).as_matrix(), [0.4, -0.9, 1.1])
    W = transform(Rotation.from_euler("y", 90, degrees=True).as_matrix(), [0.0, 0.0, 0.12])
    truths = [pose(rng.uniform(20, 40), rng.uniform(0, 360), rng.uniform(-30, 30),
                   (rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.4, 0.7)), board)
              for _ in range(8)]
    truths.append(pose(6, 45, 0, (0.0, 0.0, 2.0), board))  # far and face-on: ambiguous
    robot = np.array([X @ c @ inverse(W) for c in truths])  # inv(base_T_flange) X camera_T_target = W
    seeds = list(range(8)) + [_fooling_seed(obj, truths[-1], 0.3)]
    poses = []
    for k, (truth, seed) in enumerate(zip(truths, seeds)):
        det = vision.Detection(f"view {k}", _project(obj, truth, seed, 0.3), obj, None, IMAGE_SIZE)
        poses.append(vision.poses.pose_from_detection(det, INTRINSICS, index=k))
    flipped = poses[-1]
    before = rotation_error_deg(flipped.camera_T_target, truths[-1])
    assert flipped.ambiguous and before > 5.0
    vision.resolve_ambiguities(poses, robot, "eye_to_hand")
    assert flipped.resolution == "switched" and "robot consistency" in flipped.note
    # the other IPPE pose, nearer the truth (a far board's rotation stays uncertain by a few degrees)
    assert rotation_error_deg(flipped.camera_T_target, truths[-1]) < before - 5.0
    assert all(p.resolution is None for p in poses[:-1])
    # too few unambiguous images: nothing is changed, and the note says so
    few = [vision.poses.pose_from_detection(vision.Detection(f"v{k}", _project(obj, truths[k], seeds[k], 0.3), obj,
                                                             None, IMAGE_SIZE), INTRINSICS, index=k) for k in (0, 1, 8)]
    before = few[-1].camera_T_target.copy()
    vision.resolve_ambiguities(few, robot[[0, 1, 8]], "eye_to_hand")
    assert few[-1].resolution == "unresolved" and "only 2 unambiguous" in few[-1].note
    np.testing.assert_array_equal(few[-1].camera_T_target, before)


# --- the real recording, from images to X -------------------------------------------------------

def _pose_from_yaml(path: Path) -> np.ndarray:
    p = yaml.safe_load(path.read_text())
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([p["qx"], p["qy"], p["qz"], p["qw"]]).as_matrix()  # x, y, z, w
    T[:3, 3] = [p["x"], p["y"], p["z"]]
    return T


@pytest.fixture(scope="module")
def charuco_set():
    cal_data = yaml.safe_load((DATA / "cal_data.yaml").read_text())
    # cal_data.yaml names images/N.png; the copy stores them as lossless grey WebP (see its README)
    images = [DATA / Path(e["image"]).with_suffix(".webp") for e in cal_data["data"]]
    robot = np.array([_pose_from_yaml(DATA / e["pose"]) for e in cal_data["data"]])
    converted = json.loads((DATA / "converted.json").read_text())
    reference = handeye.calibrate(np.array(converted["robot_poses"]), np.array(converted["camera_poses"]),
                                  setup="eye_to_hand")
    return images, robot, converted, reference


def test_real_charuco_reproduces_the_pre_extracted_poses(charuco_set):
    """With OpenCV's default marker detection (as converted.json was made) image 2 shows 4 corners
    and is dropped; the other 15 camera poses and the pose-based X match converted.json's."""
    images, robot, converted, reference = charuco_set
    intr = vision.read_intrinsics(DATA / "cal_data.yaml")
    cal, report = vision.calibrate_from_images(images, robot, CHARUCO, intr, setup="eye_to_hand",
                                               refine_markers=False, pixels=False)
    assert [i for i, _, _ in report.rejected] == [2]
    assert "2.webp" in report.rejected[0][1] and "only 4 board points" in report.rejected[0][2]
    used = [f"images/{i}.png" for i in report.used]
    assert used == converted["image_files_used"]
    assert [report.images[i].points for i in report.used] == [24, 20, 22, 14, 19, 24, 16, 24, 13, 24, 24, 14, 24, 20, 8]
    for mine, theirs in zip(report.camera_poses, np.array(converted["camera_poses"])):
        assert rotation_error_deg(mine, theirs) < 0.01 and translation_error_mm(mine, theirs) < 0.01
    np.testing.assert_array_equal(robot[report.used], np.array(converted["robot_poses"]))
    rot, trans = handeye.transform_difference(cal.X, reference.X)
    assert rot < 1e-3 and trans < 0.01, (rot, trans)
    assert all(not p.ambiguous for p in report.images)
    assert max(p.rms_px for p in report.images if p.usable) < 1.1


def test_real_charuco_end_to_end(charuco_set):
    """The default (markers the first pass missed recovered from the board layout) uses all 16
    images, image 2 included, and answers from the pixels: cal_data.yaml's intrinsics have no
    distortion, which the pixels call for far beyond BIC's penalty, so they are refined with X and Y;
    the chain then reprojects the board better than the pose-based start in most images."""
    images, robot, converted, reference = charuco_set
    cal, report = vision.calibrate_from_images(images, robot, CHARUCO, DATA / "cal_data.yaml", setup="eye_to_hand")
    assert report.used == list(range(16)) and not report.rejected
    assert report.images[2].points >= 20 and report.images[2].rms_px < 1.0
    fit = cal.reprojection
    drop, penalty = fit["intrinsics_test"]
    assert fit["intrinsics_refined"] and drop > 3 * penalty
    assert report.final_intrinsics is not report.intrinsics and np.any(report.final_intrinsics.dist != 0)
    before = np.array([v["rms_start_px"] for v in fit["views"]])
    after = np.array([v["rms_final_px"] for v in fit["views"]])
    assert np.median(after) < 0.8 * np.median(before) and np.mean(after) < 0.6 * np.mean(before), (before, after)
    assert cal.Y is not None and cal.covariance is not None and fit["converged"]
    # Not far from the pose-based answer, and the camera about 1.3 m from the base, as
    # cal_data.yaml's guess says.
    rot, trans = handeye.transform_difference(cal.X, reference.X)
    assert rot < 1.5 and trans < 10.0, (rot, trans)
    guess = np.array([-0.019646, 1.27843, 0.283965])
    assert np.linalg.norm(cal.X[:3, 3] - guess) < 0.03
    # The pose-based path still reproduces converted.json's answer.
    pose_based, _ = vision.calibrate_from_images(images, robot, CHARUCO, DATA / "cal_data.yaml", setup="eye_to_hand",
                                                 pixels=False)
    rot, trans = handeye.transform_difference(pose_based.X, reference.X)
    assert rot < 0.05 and trans < 0.5, (rot, trans)


def test_real_charuco_pixels_predict_held_out_images_better(charuco_set):
    """Four folds of the 16 real images: X, Y (and the intrinsics, refined or not as BIC decides)
    from 12 images predict the board in the other 4 through robot pose, X and Y; the pixel default
    reprojects them better than the pose-based answer on the same intrinsics."""
    images, robot, _, _ = charuco_set
    intr = vision.read_intrinsics(DATA / "cal_data.yaml")
    detections = vision.detect_images(images, CHARUCO)
    errors = {True: [], False: []}
    for fold in range(4):
        test = list(range(fold, 16, 4))
        train = [i for i in range(16) if i not in test]
        for pixels in (True, False):
            cal, report = vision.calibrate_from_images([images[i] for i in train], robot[train], CHARUCO, intr,
                                                       setup="eye_to_hand", pixels=pixels)
            camera = report.final_intrinsics
            for i in test:
                predicted = np.linalg.inv(cal.X) @ robot[i] @ cal.Y if cal.Y is not None else None
                if predicted is None:
                    Y = handeye.chain.fixed_transform(cal, robot[train], report.camera_poses)
                    predicted = np.linalg.inv(cal.X) @ robot[i] @ Y
                rvec = cv2.Rodrigues(predicted[:3, :3])[0]
                proj = camera.project(detections[i].object_points, rvec, predicted[:3, 3])
                errors[pixels].append(np.sum((proj - detections[i].image_points) ** 2, axis=1))
    rms = {k: float(np.sqrt(np.mean(np.concatenate(v)))) for k, v in errors.items()}
    assert rms[True] < 0.8 * rms[False], rms


def test_real_charuco_self_calibrated_intrinsics(charuco_set):
    """Intrinsics calibrated from the 16 images (no robot poses involved) find lens distortion that
    cal_data.yaml does not give; with them the A X = X B residuals drop from about 1.8 deg RMS (the
    given intrinsics) to about 0.4 deg, an independent sign that they fit these images better."""
    images, robot, _, reference = charuco_set
    cal, report = vision.calibrate_from_images(images, robot, CHARUCO, None, setup="eye_to_hand")
    intr = report.intrinsics
    assert intr.rms_px < 1.0 and len(intr.images_used) == 16
    assert abs(intr.fx / K_REAL[0][0] - 1) < 0.015 and abs(intr.fy / K_REAL[1][1] - 1) < 0.015
    rot, trans = handeye.transform_difference(cal.X, reference.X)
    assert rot < 1.5 and trans < 10.0, (rot, trans)
    assert cal.residuals.rotation_deg_rms < 1.0 < reference.residuals.rotation_deg_rms


# --- bad input: clear errors naming the file or image ---------------------------------------------

def test_missing_and_unreadable_images(tmp_path):
    missing = tmp_path / "missing.png"
    with pytest.raises(handeye.PoseFileError) as err:
        vision.read_image(missing)
    assert str(missing) in str(err.value) and "image not found" in str(err.value)
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(b"this is not a PNG at all" * 10)
    with pytest.raises(handeye.PoseFileError) as err:
        vision.detect_board(garbage, CHARUCO)
    assert str(garbage) in str(err.value) and "not a readable image" in str(err.value)
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    with pytest.raises(handeye.PoseFileError, match="not a readable image"):
        vision.read_image(empty)
    with pytest.raises(handeye.PoseFileError, match="directory"):
        vision.read_image(tmp_path)


@pytest.mark.parametrize("spec", [s for s, _ in SYNTHETIC])
def test_board_less_image(tmp_path, spec):
    path = tmp_path / "wall.png"
    noise = np.random.default_rng(0).normal(128, 20, (480, 640)).clip(0, 255).astype(np.uint8)
    cv2.imwrite(str(path), cv2.GaussianBlur(noise, (0, 0), 3))
    with pytest.raises(vision.BoardNotFoundError) as err:
        vision.detect_board(path, spec)
    assert str(path) in str(err.value) and "board not found" in str(err.value)


@pytest.mark.filterwarnings("ignore::handeye.WeakDataWarning")
def test_pipeline_drops_bad_images_with_their_robot_poses(tmp_path):
    board = Board.parse(CHARUCO)
    rng = np.random.default_rng(5)
    X = transform(Rotation.from_euler("xyz", [10, 20, 95], degrees=True).as_matrix(), [0.04, 0.02, 0.1])
    base_T_target = transform(np.eye(3), [0.7, 0.0, -0.2])
    paths, robot = [], []
    for k in range(7):
        cam = pose(rng.uniform(15, 35), rng.uniform(0, 360), rng.uniform(-30, 30), (0.0, 0.0, 0.5), board)
        robot.append(base_T_target @ inverse(cam) @ inverse(X))
        path = tmp_path / f"v{k}.png"
        cv2.imwrite(str(path), render(board, cam, seed=k))
        paths.append(path)
    paths[1] = tmp_path / "lost.png"  # missing
    (tmp_path / "junk.png").write_bytes(b"junk")
    paths[3] = tmp_path / "junk.png"  # unreadable
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((600, 800), 200, np.uint8))
    paths[5] = tmp_path / "blank.png"  # no board
    cal, report = vision.calibrate_from_images(paths, np.array(robot), CHARUCO, INTRINSICS, setup="eye_in_hand")
    assert report.used == [0, 2, 4, 6]
    reasons = {i: r for i, _, r in report.rejected}
    assert "lost.png" in reasons[1] and "image not found" in reasons[1]
    assert "junk.png" in reasons[3] and "not a readable image" in reasons[3]
    assert "blank.png" in reasons[5] and "board not found" in reasons[5]
    assert rotation_error_deg(cal.X, X) < 0.1
    summary = report.summary()
    assert "3 rejected" in summary and "lost.png" in summary
    # strict: the first bad image is an error naming it
    with pytest.raises(handeye.PoseFileError, match="lost.png"):
        vision.calibrate_from_images(paths, np.array(robot), CHARUCO, INTRINSICS, setup="eye_in_hand", strict=True)
    # a tight reprojection limit rejects everything: the error lists every image and why
    with pytest.raises(handeye.InvalidInputError) as err:
        vision.calibrate_from_images(paths, np.array(robot), CHARUCO, INTRINSICS, setup="eye_in_hand",
                                     max_reprojection_px=1e-4)
    assert "0 of 7 images" in str(err.value) and "exceeds" in str(err.value) and "v0.png" in str(err.value)
    # wrong image size for the intrinsics
    small = Intrinsics(K, np.zeros(5), (640, 480))
    with pytest.raises(handeye.InvalidInputError, match="800x600 px but the intrinsics are for 640x480"):
        vision.calibrate_from_images(paths, np.array(robot), CHARUCO, small, setup="eye_in_hand")


def test_pipeline_argument_errors(tmp_path):
    images = [tmp_path / "a.png", tmp_path / "b.png"]
    with pytest.raises(handeye.InvalidInputError, match="2 poses for 3 images"):
        vision.calibrate_from_images(images + images[:1], np.stack([np.eye(4)] * 2), CHARUCO, INTRINSICS,
                                     setup="eye_in_hand")
    with pytest.raises(handeye.InvalidInputError, match=r"shape \(2, 3, 3\)"):
        vision.calibrate_from_images(images, np.zeros((2, 3, 3)), CHARUCO, INTRINSICS, setup="eye_in_hand")
    with pytest.raises(handeye.InvalidInputError, match="setup"):
        vision.calibrate_from_images(images, np.stack([np.eye(4)] * 2), CHARUCO, INTRINSICS, setup="eye_on_hand")
    with pytest.raises(handeye.InvalidInputError, match="board spec"):
        vision.calibrate_from_images(images, np.stack([np.eye(4)] * 2), "charuco:5x7", INTRINSICS, setup="eye_in_hand")
    with pytest.raises(handeye.InvalidInputError, match="one path"):
        vision.calibrate_from_images(str(images[0]), np.stack([np.eye(4)]), CHARUCO, INTRINSICS, setup="eye_in_hand")
    with pytest.raises(handeye.InvalidInputError, match="found in 0 image"):
        vision.calibrate_from_images(images, np.stack([np.eye(4)] * 2), CHARUCO, None, setup="eye_in_hand")


def test_import_handeye_needs_no_opencv():
    code = ("import sys; import handeye, handeye.vision; "
            "handeye.vision.Board.parse('chessboard:9x6:0.025').object_points(); "
            "assert 'cv2' not in sys.modules, 'cv2 was imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parent)


def test_missing_opencv_says_how_to_install(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "cv2", None)  # makes `import cv2` raise ImportError
    with pytest.raises(handeye.InvalidInputError, match=r"pip install \"handeye\[vision\]\""):
        vision.read_image(tmp_path / "x.png")
    with pytest.raises(handeye.InvalidInputError, match="OpenCV"):
        Board.parse(CHARUCO).opencv_board()
