"""Synthetic board images with a known pose, for tests and benchmarks: the board is drawn flat
(OpenCV's generateImage for ChArUco and ArUco boards, drawn here for chessboards and circle grids),
then warped into a virtual pinhole camera with the homography K [r1 r2 t] (cv2.warpPerspective),
rendered at twice the size and averaged down (anti-aliasing), with a little blur and noise; a lens
is added by remapping (`through_lens`: OpenCV's pinhole distortion or its fisheye model).

Pixel convention: OpenCV's, pixel (u, v) has its centre at (u, v). A flat texture maps target
coordinates (X, Y) in metres to texture pixels (u0 + X * ppm, v0 + Y * ppm).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from .._core import rotation_vector_to_matrix
from ._cv import cv2_module
from .board import Board

IMAGE_SIZE = (800, 600)
K = np.array([[900.0, 0.0, 401.5], [0.0, 905.0, 297.25], [0.0, 0.0, 1.0]])


@dataclass
class Texture:
    image: np.ndarray  #: uint8 grey
    ppm: float  #: texture pixels per metre
    origin: Tuple[float, float]  #: texture pixel coordinates of the target frame's origin


def texture(board: Board, px_per_unit: int = 60) -> Texture:
    """The flat board; `px_per_unit` pixels per square (chessboard, charuco), spacing (circles) or
    marker side (aruco)."""
    cv2 = cv2_module("rendering board images")
    ppm = px_per_unit / board.size
    if board.kind in ("charuco", "aruco"):
        margin = px_per_unit // 2
        width, height = board.extent()
        w, h = int(round(width * ppm)), int(round(height * ppm))
        if board.kind == "aruco":
            gap = board.separation * ppm
            assert abs(gap - round(gap)) < 1e-9, "choose px_per_unit so the gap is a whole number of pixels"
        image = board.opencv_board().generateImage((w + 2 * margin, h + 2 * margin), marginSize=margin, borderBits=1)
        return Texture(image, ppm, (margin - 0.5, margin - 0.5))
    if board.kind == "chessboard":
        s = px_per_unit
        margin = s
        w, h = (board.cols + 1) * s + 2 * margin, (board.rows + 1) * s + 2 * margin
        image = np.full((h, w), 255, np.uint8)
        for j in range(-1, board.rows):
            for i in range(-1, board.cols):
                if (i + j) % 2 == 0:
                    x0, y0 = margin + (i + 1) * s, margin + (j + 1) * s
                    image[y0:y0 + s, x0:x0 + s] = 0
        return Texture(image, ppm, (margin + s - 0.5, margin + s - 0.5))
    # circle grid: dark discs on white
    pts = board.object_points()[:, :2] * ppm
    radius = 0.3 * px_per_unit if board.asymmetric else 0.25 * px_per_unit
    margin = 1.5 * px_per_unit
    w = int(np.ceil(pts[:, 0].max() + 2 * margin))
    h = int(np.ceil(pts[:, 1].max() + 2 * margin))
    image = np.full((h, w), 255, np.uint8)
    shift = 4
    for x, y in pts:
        centre = (int(round((x + margin) * 2 ** shift)), int(round((y + margin) * 2 ** shift)))
        cv2.circle(image, centre, int(round(radius * 2 ** shift)), 0, -1, cv2.LINE_AA, shift)
    return Texture(image, ppm, (margin, margin))


def pose(tilt_deg: float, tilt_axis_deg: float, spin_deg: float, centre, board: Board) -> np.ndarray:
    """camera_T_target: the board's centre at `centre` (camera frame, metres), its normal tilted by
    `tilt_deg` from the optical axis about an in-plane axis at `tilt_axis_deg`, turned `spin_deg`
    about its normal."""
    axis = np.array([np.cos(np.radians(tilt_axis_deg)), np.sin(np.radians(tilt_axis_deg)), 0.0])
    spin = rotation_vector_to_matrix([0.0, 0.0, float(np.radians(spin_deg))])
    R = rotation_vector_to_matrix(list(np.radians(tilt_deg) * axis)) @ spin
    width, height = board.extent()
    if board.kind == "chessboard":
        c = np.array([(board.cols - 1) * board.size / 2, (board.rows - 1) * board.size / 2, 0.0])
    else:
        c = np.array([width / 2, height / 2, 0.0])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(centre, float) - R @ c
    return T


def render(board: Board, camera_T_target: np.ndarray, *, K: np.ndarray = K, size=IMAGE_SIZE, seed: int = 0,
           noise: float = 2.0, background: int = 150, px_per_unit: int = 60) -> np.ndarray:
    cv2 = cv2_module("rendering board images")
    tex = texture(board, px_per_unit)
    S = np.array([[1 / tex.ppm, 0, -tex.origin[0] / tex.ppm], [0, 1 / tex.ppm, -tex.origin[1] / tex.ppm], [0, 0, 1]])
    up = np.array([[2.0, 0, 0.5], [0, 2.0, 0.5], [0, 0, 1]])  # small-image pixel -> doubled-image pixel
    Rt = camera_T_target[:3, [0, 1, 3]]
    H = up @ K @ Rt @ S
    big = cv2.warpPerspective(tex.image, H, (2 * size[0], 2 * size[1]), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=background)
    image = cv2.resize(big, size, interpolation=cv2.INTER_AREA).astype(np.float64)
    image = cv2.GaussianBlur(image, (0, 0), 0.6)
    rng = np.random.default_rng(seed)
    image += rng.normal(0.0, noise, image.shape)
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def to_fisheye(pinhole: np.ndarray, K_fisheye: np.ndarray, D: np.ndarray, *, K_pinhole: np.ndarray = K,
               size=None, background: int = 150) -> np.ndarray:
    """A pinhole rendering seen through OpenCV's fisheye model (K_fisheye, D): every fisheye pixel
    takes the pinhole pixel of the same ray (cv2.fisheye.undistortPoints). `size` (width, height)
    of the fisheye image, by default the pinhole image's; render the pinhole image wide (small
    focal length, large size) for a fisheye image whose corners see far off the axis."""
    cv2 = cv2_module("rendering board images")
    w, h = size if size is not None else (pinhole.shape[1], pinhole.shape[0])
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pixels = np.stack([u, v], axis=-1).reshape(-1, 1, 2)
    source = cv2.fisheye.undistortPoints(pixels, K_fisheye, D, P=K_pinhole).reshape(h, w, 2).astype(np.float32)
    return cv2.remap(pinhole, source[..., 0], source[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=background)


def through_lens(pinhole: np.ndarray, K_lens: np.ndarray, dist: np.ndarray, *, K_pinhole: np.ndarray = K,
                 size=None, background: int = 150) -> np.ndarray:
    """A pinhole rendering (camera matrix `K_pinhole`, no distortion) seen through OpenCV's pinhole
    model with distortion (`K_lens`, `dist`): every output pixel takes the pinhole pixel of the same
    ray (cv2.undistortPoints)."""
    cv2 = cv2_module("rendering board images")
    w, h = size if size is not None else (pinhole.shape[1], pinhole.shape[0])
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pixels = np.stack([u, v], axis=-1).reshape(-1, 1, 2)
    source = cv2.undistortPoints(pixels, K_lens, np.asarray(dist, np.float64), P=K_pinhole)
    source = source.reshape(h, w, 2).astype(np.float32)
    return cv2.remap(pinhole, source[..., 0], source[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=background)
