"""Board images to camera poses and to X (needs OpenCV >= 4.7: `pip install "handeye[vision]"`).

>>> from handeye.vision import calibrate_from_images                           # doctest: +SKIP
>>> cal, report = calibrate_from_images(images, base_T_flange,
...     "charuco:5x7:0.036195:0.018256:DICT_6X6_250", "camera.yaml", setup="eye_to_hand")  # doctest: +SKIP
>>> print(report.summary())                                                    # doctest: +SKIP

OpenCV is imported only when a function needs it, so `import handeye.vision` works without it and
the functions then say how to install it.

- board.py: board specs (chessboard, charuco, circles, aruco) and their 3D points;
- intrinsics.py: intrinsics files (OpenCV, FileStorage, ROS camera_info) or calibration from the images;
- detect.py: the board's points in one image;
- poses.py: camera_T_target per image (IPPE + Levenberg-Marquardt), its quality, planar ambiguity;
- pipeline.py: calibrate_from_images (and calibrate_from_detections, from points already found);
- simulate.py: simulated board views with a known truth (an arm's kinematics, pixel noise);
- reprojection.py: the board reprojected through robot pose, X and Y.
"""

from .board import DICTIONARIES, KINDS, Board, parse_board
from .detect import BoardNotFoundError, Detection, detect_board, read_image
from .intrinsics import Intrinsics, as_intrinsics, calibrate_intrinsics, intrinsics_from_mapping, read_intrinsics
from .pipeline import VisionReport, calibrate_from_detections, calibrate_from_images, camera_poses_from_images
from .poses import ImagePose, PoseEstimate, detect_images, estimate_pose, estimate_poses, resolve_ambiguities
from .reprojection import ChainReprojection, chain_reprojection

__all__ = [
    "ChainReprojection",
    "chain_reprojection",
    "KINDS",
    "DICTIONARIES",
    "Board",
    "parse_board",
    "Detection",
    "BoardNotFoundError",
    "detect_board",
    "read_image",
    "Intrinsics",
    "read_intrinsics",
    "intrinsics_from_mapping",
    "as_intrinsics",
    "calibrate_intrinsics",
    "ImagePose",
    "PoseEstimate",
    "estimate_pose",
    "estimate_poses",
    "detect_images",
    "resolve_ambiguities",
    "VisionReport",
    "calibrate_from_images",
    "calibrate_from_detections",
    "camera_poses_from_images",
]
