"""Finding a board in an image: its image points and the matching 3D points in the target frame.

- chessboard: cv2.findChessboardCorners (adaptive threshold, fast check), then cv2.cornerSubPix with
  a window sized from the corner spacing; the point order is made the same in every image (below);
- charuco: cv2.aruco.CharucoDetector (OpenCV >= 4.7), which finds the markers, interpolates the
  chessboard corners and refines them; with `refine_markers` (default) it also recovers markers the
  first pass missed from the board layout (CharucoParameters.tryRefineMarkers);
- circles: cv2.findCirclesGrid with a blob detector that accepts large circles;
- aruco: cv2.aruco.ArucoDetector with sub-pixel corner refinement, refineDetectedMarkers against the
  grid, and GridBoard.matchImagePoints.

Point order. OpenCV labels the points of a chessboard or circle grid only up to the pattern's
symmetries: it may start from the other end (the target frame then turns by 180 degrees between
images, which ruins a hand-eye calibration), and for symmetric circle grids it even returns
mirrored orders (the board's z axis then points at the camera; seen with OpenCV 5.1). Of the
orders the pattern's symmetries allow, only those seen from the board's front are kept. That
settles an asymmetric circle grid with an odd number of rows. A chessboard with an odd number of
inner corners one way and an even number the other has its first corner put next to the black
outer square (OpenCV's pattern), told by the colours of the inner squares, each found between
four detected corners (the outer squares may be out of view). The remaining symmetric patterns
(a chessboard with both counts even or both odd, a symmetric circle grid, an asymmetric grid with
an even number of rows) get the order whose x axis points most to the right in the image:
consistent while the board turns by less than 90 degrees in the image between views. Such boards
are best avoided for hand-eye work.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..errors import InvalidInputError, PoseFileError
from ..io.textfile import limit_text, size_text
from ..progress import progress
from ._cv import aruco_module, cv2_module
from .board import Board

#: Fewest board points an image must show to give a pose.
MIN_POINTS = 6
#: Image files larger than this are refused before reading (a 100-megapixel 16-bit TIFF is 200 MiB).
MAX_IMAGE_BYTES = 512 << 20


class BoardNotFoundError(InvalidInputError):
    """The board was not found in an image (or too little of it to use); the message names the image."""


@dataclass
class Detection:
    """The board's points found in one image."""

    image: str  #: the image's path (or the name given)
    image_points: np.ndarray  #: (N, 2) float64 pixels
    object_points: np.ndarray  #: (N, 3) float64 metres, target frame
    ids: Optional[np.ndarray]  #: ChArUco corner ids / ArUco marker id of each point, else None
    image_size: Tuple[int, int]  #: (width, height)
    markers: Optional[int] = None  #: ChArUco / ArUco: markers found
    note: str = ""  #: e.g. how the point order was decided

    @property
    def points(self) -> int:
        return int(len(self.image_points))


def read_image(path: Union[str, Path]) -> np.ndarray:
    """The image as 8-bit grey; PoseFileError naming the file if it is missing or not an image."""
    cv2 = cv2_module("reading images")
    p = str(path)
    file = Path(p)
    if not file.exists():
        raise PoseFileError(p, "", "image not found", "check the path (images pair with robot poses in order)")
    if file.is_dir():
        raise PoseFileError(p, "", "is a directory, not an image")
    try:
        size = file.stat().st_size
        if size > MAX_IMAGE_BYTES:
            raise PoseFileError(p, "", f"is {size_text(size)}, over the {limit_text(MAX_IMAGE_BYTES)} limit for image "
                                "files", "is it an image? Convert it to PNG or JPEG")
        raw = np.fromfile(p, dtype=np.uint8)  # also works for non-ASCII paths, unlike cv2.imread
    except OSError as exc:
        raise PoseFileError(p, "", f"image cannot be read ({exc.strerror or exc})") from None
    try:
        image = cv2.imdecode(raw, cv2.IMREAD_GRAYSCALE | cv2.IMREAD_ANYDEPTH) if raw.size else None
    except cv2.error as exc:  # a corrupt image OpenCV's decoder gives up on (rather than returning None)
        raise PoseFileError(p, "", f"is not a readable image ({str(exc).strip().splitlines()[-1]})",
                            "use PNG, JPEG, TIFF, BMP or WebP") from None
    if image is None:
        raise PoseFileError(p, "", f"is not a readable image ({raw.size} bytes, format not recognised by OpenCV)",
                            "use PNG, JPEG, TIFF, BMP or WebP")
    return as_grey(image, p)


def as_grey(image: np.ndarray, name: str = "image") -> np.ndarray:
    cv2 = cv2_module("board detection")
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    elif image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim != 2 or image.size == 0:
        raise InvalidInputError(f"{name}: expected a grey or colour image, got an array of shape {image.shape}")
    if image.dtype != np.uint8:
        image = image.astype(np.float64)
        lo, hi = float(np.min(image)), float(np.max(image))
        image = np.zeros(image.shape, np.uint8) if hi <= lo else ((image - lo) * (255.0 / (hi - lo))).astype(np.uint8)
    return np.ascontiguousarray(image)


def detect_board(image: Any, board: Any, *, name: Optional[str] = None, refine_markers: bool = True,
                 min_points: int = MIN_POINTS) -> Detection:
    """Finds `board` in `image` (a path or an array). BoardNotFoundError (naming the image) when it is
    not there or fewer than `min_points` points (or only collinear ones) are found; PoseFileError
    when the file is missing or not an image."""
    board = Board.parse(board)
    if isinstance(image, (str, Path)):
        name = name or str(image)
        grey = read_image(image)
    else:
        name = name or "image"
        grey = as_grey(image, name)
    size = (int(grey.shape[1]), int(grey.shape[0]))
    finder = {"chessboard": _chessboard, "charuco": _charuco, "circles": _circles, "aruco": _aruco}[board.kind]
    det = finder(grey, board, name, size, refine_markers)
    if det.points < max(4, min_points):
        raise BoardNotFoundError(f"{name}: only {det.points} board points found ({board.kind}), fewer than the "
                                 f"{max(4, min_points)} required" + (f" ({det.note})" if det.note else ""))
    if _collinear(det.object_points):
        raise BoardNotFoundError(f"{name}: the {det.points} board points found lie on one line; "
                                 "their pose is undetermined")
    return det


def _collinear(obj: np.ndarray) -> bool:
    xy = obj[:, :2] - obj[:, :2].mean(axis=0)
    s = np.linalg.svd(xy, compute_uv=False)
    return bool(s[0] == 0 or s[-1] / s[0] < 1e-3)


def _not_found(name: str, board: Board, extra: str = "") -> BoardNotFoundError:
    return BoardNotFoundError(f"{name}: board not found ({board.describe()})" + (f"; {extra}" if extra else ""))


# -- chessboard --------------------------------------------------------------------------------------

def _chessboard(grey: np.ndarray, board: Board, name: str, size, refine_markers: bool) -> Detection:
    cv2 = cv2_module("chessboard detection")
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    found, corners = cv2.findChessboardCorners(grey, (board.cols, board.rows), flags=flags)
    if not found or corners is None:
        raise _not_found(name, board, f"cv2.findChessboardCorners found no {board.cols}x{board.rows} inner-corner "
                                      "grid (the whole board must be visible)")
    corners = corners.reshape(-1, 1, 2).astype(np.float32)
    grid = corners.reshape(board.rows, board.cols, 2)
    spacing = min(np.linalg.norm(np.diff(grid, axis=1), axis=2).min(),
                  np.linalg.norm(np.diff(grid, axis=0), axis=2).min())
    win = int(max(2, min(11, np.floor(spacing * 0.4))))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
    corners = cv2.cornerSubPix(grey, corners, (win, win), (-1, -1), criteria).reshape(-1, 2).astype(np.float64)
    obj = board.object_points()
    corners, note = _orient(corners, obj, board, grey)
    return Detection(name, corners, obj, None, size, note=note)


_PLANE_MAPS = [np.array(m, dtype=np.float64) for m in (
    [[1, 0], [0, 1]], [[-1, 0], [0, -1]], [[-1, 0], [0, 1]], [[1, 0], [0, -1]],
    [[0, 1], [1, 0]], [[0, -1], [-1, 0]], [[0, -1], [1, 0]], [[0, 1], [-1, 0]])]


def symmetries(obj: np.ndarray) -> List[np.ndarray]:
    """The permutations s of the board's points that a rotation or reflection of the board plane
    about the pattern's centre maps onto each other (point k lands on point s[k]); the identity first."""
    xy = obj[:, :2]
    centre = xy.mean(axis=0)
    scale = float(np.abs(xy - centre).max()) or 1.0
    out = []
    for M in _PLANE_MAPS:
        mapped = (xy - centre) @ M.T + centre
        d = np.linalg.norm(mapped[:, None, :] - xy[None, :, :], axis=2)
        perm = d.argmin(axis=1)
        if d[np.arange(len(xy)), perm].max() < 1e-6 * scale and len(set(perm.tolist())) == len(xy):
            out.append(perm)
    return out


def _affine(obj: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The 2x2 linear part of the affine map that best takes the board plane to the image."""
    A = np.hstack([obj[:, :2], np.ones((len(obj), 1))])
    coef, *_ = np.linalg.lstsq(A, points, rcond=None)
    return coef[:2].T


def _orient(points: np.ndarray, obj: np.ndarray, board: Board, grey: np.ndarray) -> Tuple[np.ndarray, str]:
    """Puts the points of a chessboard or circle grid in the board's canonical order.

    OpenCV labels the points of these patterns only up to the pattern's symmetries (it may start
    from another corner, and for symmetric circle grids even mirror the order, which would put the
    board's z axis towards the camera). Of the orders the symmetries allow, those seen from the
    board's front (right-handed in the image) are kept; a chessboard whose two outer corner squares
    differ in colour then has one with the black square at the origin; otherwise the order whose x
    axis points most to the right in the image is taken (see the module docstring)."""
    candidates = []
    for perm in symmetries(obj):
        relabelled = np.empty_like(points)
        relabelled[perm] = points
        if np.linalg.det(_affine(obj, relabelled)) > 0:
            candidates.append(relabelled)
    if not candidates:  # cannot happen for a board seen from the front; keep OpenCV's order
        return points, "point order as OpenCV gave it (no right-handed relabelling found: board seen from behind?)"
    notes = []
    if len(candidates) > 1 and board.kind == "chessboard" and (board.cols + board.rows) % 2 == 1:
        scores = [_colour_score(grey, cand, board) for cand in candidates]
        best = int(np.argmax(scores))
        if scores[best] > MIN_SQUARE_CONTRAST and sum(s > MIN_SQUARE_CONTRAST for s in scores) == 1:
            chosen = candidates[best]
            if not np.array_equal(chosen, points):
                notes.append("corner order changed so the first corner is next to the black outer square")
            return chosen, "; ".join(notes)
        notes.append("the squares' colours could not be told apart (too little contrast?); order chosen by the image")
    if len(candidates) > 1:
        def rightward(p: np.ndarray) -> float:
            x_axis = _affine(obj, p)[:, 0]
            return float(x_axis[0] / (np.linalg.norm(x_axis) or 1.0))
        chosen = max(candidates, key=rightward)
        notes.append("symmetric pattern: point order chosen so the board's x axis points right in the image")
    else:
        chosen = candidates[0]
    if not np.array_equal(chosen, points) and len(candidates) == 1:
        notes.append("point order changed to the one seen from the board's front")
    return chosen, "; ".join(notes)


#: Grey levels by which the squares meant to be white must outshine those meant to be black
#: before the colours decide a chessboard's point order.
MIN_SQUARE_CONTRAST = 8.0


def _colour_score(grey: np.ndarray, points: np.ndarray, board: Board) -> float:
    """How much brighter the inner squares meant to be white are than those meant to be black, in
    grey levels, for the corners `points` in the board's row-by-row order. With the black outer
    square at the origin (OpenCV's pattern) the square between corners (c, r) and (c + 1, r + 1)
    is black when c + r is even. Every inner square lies between four detected corners, so none
    can be outside the image (the outer squares can), and each is found from its own corners, so
    lens distortion does not shift it. Turning the order by 180 degrees swaps the colours, and with
    them the sign."""
    grid = points.reshape(board.rows, board.cols, 2)
    corners = np.stack([grid[:-1, :-1], grid[:-1, 1:], grid[1:, :-1], grid[1:, 1:]])  # (4, rows-1, cols-1, 2)
    centre = corners.mean(axis=0)
    # Five samples per square: its centre and a fifth of the way towards each corner.
    samples = np.concatenate([centre[None], centre[None] + 0.2 * (corners - centre[None])])
    h, w = grey.shape
    x = np.clip(np.round(samples[..., 0]).astype(int), 0, w - 1)
    y = np.clip(np.round(samples[..., 1]).astype(int), 0, h - 1)
    level = grey[y, x].astype(np.float64).mean(axis=0)  # (rows-1, cols-1)
    r, c = np.indices(level.shape)
    black = (r + c) % 2 == 0
    return float(level[~black].mean() - level[black].mean())


# -- circle grids ------------------------------------------------------------------------------------

def _circles(grey: np.ndarray, board: Board, name: str, size, refine_markers: bool) -> Detection:
    cv2 = cv2_module("circle grid detection")
    params = cv2.SimpleBlobDetector_Params()
    params.minArea = 10.0
    params.maxArea = float(grey.size) / max(4, board.cols * board.rows)
    params.minDistBetweenBlobs = 2.0
    detector = cv2.SimpleBlobDetector_create(params)
    flags = cv2.CALIB_CB_ASYMMETRIC_GRID if board.asymmetric else cv2.CALIB_CB_SYMMETRIC_GRID
    found, centres = cv2.findCirclesGrid(grey, (board.cols, board.rows), flags=flags, blobDetector=detector)
    if not found or centres is None:
        # Light circles on a dark background: try the inverted image.
        found, centres = cv2.findCirclesGrid(255 - grey, (board.cols, board.rows), flags=flags, blobDetector=detector)
    if not found or centres is None:
        kind = "asymmetric" if board.asymmetric else "symmetric"
        raise _not_found(name, board, f"cv2.findCirclesGrid found no {board.cols}x{board.rows} {kind} grid "
                                      "(the whole grid must be visible)")
    points = centres.reshape(-1, 2).astype(np.float64)
    obj = board.object_points()
    points, note = _orient(points, obj, board, grey)
    return Detection(name, points, obj, None, size, note=note)


# -- ChArUco -----------------------------------------------------------------------------------------

def _charuco(grey: np.ndarray, board: Board, name: str, size, refine_markers: bool) -> Detection:
    aruco = aruco_module("ChArUco detection")
    cv_board = board.opencv_board()
    charuco_params = aruco.CharucoParameters()
    if refine_markers and hasattr(charuco_params, "tryRefineMarkers"):
        charuco_params.tryRefineMarkers = True
    detector = aruco.CharucoDetector(cv_board, charuco_params, aruco.DetectorParameters())
    corners, ids, marker_corners, marker_ids = detector.detectBoard(grey)
    markers = 0 if marker_ids is None else int(len(marker_ids))
    if ids is None or corners is None or len(ids) == 0:
        raise _not_found(name, board, f"{markers} of its markers found ({board.dictionary}), no chessboard corner "
                                      "could be interpolated")
    ids = np.asarray(ids).reshape(-1).astype(np.int64)
    points = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    obj = np.asarray(cv_board.getChessboardCorners(), dtype=np.float64).reshape(-1, 3)[ids]
    return Detection(name, points, obj, ids, size, markers=markers, note=f"{markers} markers")


# -- ArUco grid --------------------------------------------------------------------------------------

def _aruco(grey: np.ndarray, board: Board, name: str, size, refine_markers: bool) -> Detection:
    aruco = aruco_module("ArUco detection")
    cv_board = board.opencv_board()
    params = aruco.DetectorParameters()
    params.cornerRefinementMethod = aruco.CORNER_REFINE_SUBPIX
    detector = aruco.ArucoDetector(board.opencv_dictionary(), params, aruco.RefineParameters())
    corners, ids, rejected = detector.detectMarkers(grey)
    if refine_markers and ids is not None and len(ids):
        corners, ids, rejected, _ = detector.refineDetectedMarkers(grey, cv_board, corners, ids, rejected)
    if ids is None or len(ids) == 0:
        raise _not_found(name, board, f"no {board.dictionary} marker found")
    ids = np.asarray(ids).reshape(-1)
    board_ids = set(np.asarray(cv_board.getIds()).reshape(-1).tolist())
    keep = [k for k, i in enumerate(ids) if int(i) in board_ids]
    if not keep:
        raise _not_found(name, board, f"{len(ids)} {board.dictionary} markers found, none with the board's ids "
                                      f"{board.first_id}..{board.first_id + board.cols * board.rows - 1}")
    corners = [corners[k] for k in keep]
    ids = ids[keep].astype(np.int32).reshape(-1, 1)
    obj, img = cv_board.matchImagePoints(corners, ids)
    point_ids = np.repeat(ids.reshape(-1), 4).astype(np.int64)
    return Detection(name, np.asarray(img, np.float64).reshape(-1, 2), np.asarray(obj, np.float64).reshape(-1, 3),
                     point_ids, size, markers=len(keep), note=f"{len(keep)} markers")


def detect_images(image_paths: Sequence[Union[str, Path]], board: Any, *, refine_markers: bool = True,
                  min_points: int = MIN_POINTS,
                  show_progress: bool = False) -> List[Union[Detection, InvalidInputError]]:
    """Detects the board in each image: a Detection, or the error that says why not (its message
    names the image: PoseFileError for a missing or unreadable file, BoardNotFoundError).
    `show_progress` shows a progress bar on stderr (handeye.progress)."""
    board = Board.parse(board)
    out: List[Union[Detection, InvalidInputError]] = []
    for path in progress(image_paths, label="detecting the board", enabled=show_progress):
        try:
            out.append(detect_board(path, board, refine_markers=refine_markers, min_points=min_points))
        except InvalidInputError as exc:
            out.append(exc)
    return out
