"""Calibration boards from one-line specs, and their 3D points in the target frame (metres).

Specs (sizes in metres; `x` may also be written `X`)::

    chessboard:9x6:0.025                          inner corners across x down, square side
    charuco:5x7:0.036195:0.018256:DICT_6X6_250    squares across x down, square side, marker side, dictionary
    charuco:5x6:0.04:0.02:DICT_5X5_100:legacy     boards printed by OpenCV < 4.6 with an even number of rows
    circles:4x11:0.02:asymmetric                  circles per row x rows, spacing, asymmetric | symmetric
    aruco:5x7:0.04:0.01:DICT_4X4_50               markers across x down, marker side, gap between markers
    aruco:5x7:0.04:0.01:DICT_4X4_50:first=10      ... whose first marker id is 10 (default 0)

The target frame (`camera_T_target` maps it into the camera) is OpenCV's for each board:

- chessboard: origin at the first inner corner (next to the black outer square OpenCV's pattern
  has in its top-left), x along the `9` corners of a row, y down the rows, z into the board;
- circles: origin at the first circle centre; symmetric: circle (i, j) at (i, j) * spacing;
  asymmetric (OpenCV's calibration sample): circle j of row i at ((2 j + i % 2) * spacing, i * spacing),
  i.e. `spacing` is the distance between rows and half the distance between circles of a row;
- charuco and aruco: origin at the top-left corner of the board as `generateImage` draws it
  (for ChArUco the outer corner of the top-left square), x right, y down, z into the board.

The dictionary is an OpenCV name (`DICT_6X6_250`, also written `6X6_250`) or its number (`10`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional, Tuple

import numpy as np

from ..errors import InvalidInputError
from ._cv import aruco_module

KINDS = ("chessboard", "charuco", "circles", "aruco")
#: OpenCV's predefined dictionaries and their numbers (cv2.aruco.DICT_*), so specs parse without OpenCV.
DICTIONARIES = {
    "DICT_4X4_50": 0, "DICT_4X4_100": 1, "DICT_4X4_250": 2, "DICT_4X4_1000": 3,
    "DICT_5X5_50": 4, "DICT_5X5_100": 5, "DICT_5X5_250": 6, "DICT_5X5_1000": 7,
    "DICT_6X6_50": 8, "DICT_6X6_100": 9, "DICT_6X6_250": 10, "DICT_6X6_1000": 11,
    "DICT_7X7_50": 12, "DICT_7X7_100": 13, "DICT_7X7_250": 14, "DICT_7X7_1000": 15,
    "DICT_ARUCO_ORIGINAL": 16, "DICT_APRILTAG_16h5": 17, "DICT_APRILTAG_25h9": 18,
    "DICT_APRILTAG_36h10": 19, "DICT_APRILTAG_36h11": 20, "DICT_ARUCO_MIP_36h12": 21,
}
_DICT_BY_NUMBER = {v: k for k, v in DICTIONARIES.items()}
#: Markers per dictionary (the number after the last underscore; AprilTag/MIP families by their size).
_DICT_SIZES = {"DICT_ARUCO_ORIGINAL": 1024, "DICT_APRILTAG_16h5": 30, "DICT_APRILTAG_25h9": 35,
               "DICT_APRILTAG_36h10": 2320, "DICT_APRILTAG_36h11": 587, "DICT_ARUCO_MIP_36h12": 250}

USAGE = {
    "chessboard": "chessboard:COLSxROWS:SQUARE (inner corners, square side in metres), e.g. chessboard:9x6:0.025",
    "charuco": "charuco:COLSxROWS:SQUARE:MARKER:DICT[:legacy] (squares, sides in metres), "
               "e.g. charuco:5x7:0.036195:0.018256:DICT_6X6_250",
    "circles": "circles:COLSxROWS:SPACING:asymmetric|symmetric (metres), e.g. circles:4x11:0.02:asymmetric",
    "aruco": "aruco:COLSxROWS:MARKER:SEPARATION:DICT[:first=ID] (markers, metres), "
             "e.g. aruco:5x7:0.04:0.01:DICT_4X4_50",
}


def _spec_error(spec: str, part: str, problem: str, kind: Optional[str] = None) -> InvalidInputError:
    usage = USAGE[kind] if kind in USAGE else "; ".join(USAGE.values())
    return InvalidInputError(f"board spec {spec!r}: {part}: {problem}; expected {usage}")


@dataclass(frozen=True)
class Board:
    """A planar calibration board. Build one with `Board.parse("charuco:5x7:0.036:0.018:DICT_6X6_250")`."""

    kind: str  #: "chessboard", "charuco", "circles" or "aruco"
    cols: int  #: inner corners / squares / circles per row / markers across
    rows: int  #: the same down
    size: float  #: square side (chessboard, charuco), spacing (circles), marker side (aruco), metres
    marker: Optional[float] = None  #: charuco: marker side, metres
    separation: Optional[float] = None  #: aruco: gap between markers, metres
    dictionary: Optional[str] = None  #: charuco, aruco: OpenCV dictionary name
    asymmetric: Optional[bool] = None  #: circles
    legacy: bool = False  #: charuco: OpenCV < 4.6 layout (matters for an even number of rows)
    first_id: int = 0  #: aruco: id of the first marker
    spec: str = field(default="", compare=False)

    # -- parsing -------------------------------------------------------------------------------------
    @classmethod
    def parse(cls, spec: Any) -> "Board":
        """Parses a spec string (see the module docstring); a Board is returned as is."""
        if isinstance(spec, Board):
            return spec
        if not isinstance(spec, str):
            raise InvalidInputError(f"board: expected a spec string such as {USAGE['charuco'].split('e.g. ')[1]!r} "
                                    f"or a handeye.vision.Board, got {type(spec).__name__}")
        text = spec.strip()
        parts = [p.strip() for p in text.split(":")]
        kind = parts[0].lower()
        if kind not in KINDS:
            raise _spec_error(spec, f"board type {parts[0]!r}", f"is not one of {', '.join(KINDS)}")
        expected = {"chessboard": (3, 3), "charuco": (5, 6), "circles": (4, 4), "aruco": (5, 6)}[kind]
        if not expected[0] <= len(parts) <= expected[1]:
            want = str(expected[0]) if expected[0] == expected[1] else f"{expected[0]} or {expected[1]}"
            raise _spec_error(spec, "fields", f"has {len(parts)} ':'-separated fields, {kind} takes {want}", kind)
        cols, rows = _grid(spec, parts[1], kind)
        what = {"chessboard": "square side", "charuco": "square side", "circles": "spacing", "aruco": "marker side"}
        size = _length(spec, f"{what[kind]} {parts[2]!r}", parts[2], kind)
        if kind == "chessboard":
            if cols < 2 or rows < 2:
                raise _spec_error(spec, f"size {parts[1]!r}", "a chessboard needs at least 2x2 inner corners", kind)
            return cls(kind, cols, rows, size, spec=text)
        if kind == "circles":
            shape = parts[3].lower()
            if shape not in ("asymmetric", "symmetric"):
                raise _spec_error(spec, f"grid type {parts[3]!r}", 'must be "asymmetric" or "symmetric"', kind)
            if cols < 2 or rows < 2:
                raise _spec_error(spec, f"size {parts[1]!r}", "a circle grid needs at least 2x2 circles", kind)
            return cls(kind, cols, rows, size, asymmetric=shape == "asymmetric", spec=text)
        second = _length(spec, f"{'marker side' if kind == 'charuco' else 'separation'} {parts[3]!r}", parts[3],
                         kind, allow_zero=kind == "aruco")
        dictionary = _dictionary(spec, parts[4], kind)
        extra = parts[5].lower() if len(parts) == 6 else None
        if kind == "charuco":
            if cols < 2 or rows < 2 or cols * rows < 4:
                raise _spec_error(spec, f"size {parts[1]!r}", "a ChArUco board needs at least 2x2 squares", kind)
            if second >= size:
                raise _spec_error(spec, f"marker side {parts[3]!r}",
                                  f"must be smaller than the square side {parts[2]}", kind)
            if extra not in (None, "legacy"):
                raise _spec_error(spec, f"option {parts[5]!r}", 'the only option is "legacy"', kind)
            n_markers = (cols * rows) // 2
            _check_ids(spec, dictionary, 0, n_markers, kind)
            return cls(kind, cols, rows, size, marker=second, dictionary=dictionary, legacy=extra == "legacy",
                       spec=text)
        first = 0
        if extra is not None:
            if not extra.startswith("first="):
                raise _spec_error(spec, f"option {parts[5]!r}", 'the only option is "first=ID"', kind)
            try:
                first = int(extra[len("first="):])
            except ValueError:
                raise _spec_error(spec, f"option {parts[5]!r}", "the first marker id must be an integer",
                                  kind) from None
            if first < 0:
                raise _spec_error(spec, f"option {parts[5]!r}", "the first marker id must be >= 0", kind)
        if cols < 1 or rows < 1:
            raise _spec_error(spec, f"size {parts[1]!r}", "an ArUco grid needs at least 1x1 markers", kind)
        _check_ids(spec, dictionary, first, cols * rows, kind)
        return cls(kind, cols, rows, size, separation=second, dictionary=dictionary, first_id=first, spec=text)

    # -- geometry ------------------------------------------------------------------------------------
    @property
    def planar(self) -> bool:
        return True

    @property
    def symmetric_under_half_turn(self) -> bool:
        """True if the pattern looks the same turned by 180 degrees, so its detected point order (and
        with it the target frame) could flip between images; detection then orders the points by the
        image (see detect.py). ArUco and ChArUco boards are never symmetric (their markers have ids);
        a chessboard whose inner-corner counts differ in parity is told apart by its corner colours."""
        if self.kind == "chessboard":
            return (self.cols + self.rows) % 2 == 0
        if self.kind == "circles":
            return not self.asymmetric or self.rows % 2 == 0
        return False

    def object_points(self) -> np.ndarray:
        """All the board's points in the target frame, (N, 3) float64 metres: chessboard inner
        corners and circle centres in OpenCV's detection order (row by row), ChArUco chessboard
        corners by id, ArUco marker corners (4 per marker, by marker, each clockwise from top-left)."""
        if self.kind == "chessboard":
            j, i = np.mgrid[0:self.rows, 0:self.cols]
            pts = np.stack([i.ravel() * self.size, j.ravel() * self.size, np.zeros(i.size)], axis=1)
            return pts.astype(np.float64)
        if self.kind == "circles":
            j, i = np.mgrid[0:self.rows, 0:self.cols]
            x = (2 * i + j % 2) if self.asymmetric else i
            pts = np.stack([x.ravel() * self.size, j.ravel() * self.size, np.zeros(i.size)], axis=1)
            return pts.astype(np.float64)
        if self.kind == "charuco":
            j, i = np.mgrid[1:self.rows, 1:self.cols]
            return np.stack([i.ravel() * self.size, j.ravel() * self.size, np.zeros(i.size)], axis=1)
        step = self.size + self.separation
        pts: List[List[float]] = []
        for j in range(self.rows):
            for i in range(self.cols):
                x0, y0 = i * step, j * step
                pts += [[x0, y0, 0.0], [x0 + self.size, y0, 0.0], [x0 + self.size, y0 + self.size, 0.0],
                        [x0, y0 + self.size, 0.0]]
        return np.asarray(pts, dtype=np.float64)

    def extent(self) -> Tuple[float, float]:
        """Width and height (metres) of the area the board's pattern covers (squares, circles, markers)."""
        if self.kind == "chessboard":
            return (self.cols + 1) * self.size, (self.rows + 1) * self.size
        if self.kind == "charuco":
            return self.cols * self.size, self.rows * self.size
        if self.kind == "circles":
            pts = self.object_points()
            return float(pts[:, 0].max()), float(pts[:, 1].max())
        step = self.size + self.separation
        return self.cols * step - self.separation, self.rows * step - self.separation

    # -- OpenCV objects ------------------------------------------------------------------------------
    def opencv_dictionary(self) -> Any:
        aruco = aruco_module(f"board {self.spec or self.kind}")
        return aruco.getPredefinedDictionary(DICTIONARIES[self.dictionary])

    def opencv_board(self) -> Any:
        """cv2.aruco.CharucoBoard / GridBoard for charuco and aruco boards (None for the others)."""
        if self.kind not in ("charuco", "aruco"):
            return None
        aruco = aruco_module(f"board {self.spec or self.kind}")
        dictionary = self.opencv_dictionary()
        if self.kind == "charuco":
            board = aruco.CharucoBoard((self.cols, self.rows), self.size, self.marker, dictionary)
            if self.legacy:
                if not hasattr(board, "setLegacyPattern"):
                    raise InvalidInputError(f"board spec {self.spec!r}: option 'legacy' needs OpenCV >= 4.6.1")
                board.setLegacyPattern(True)
            return board
        ids = np.arange(self.first_id, self.first_id + self.cols * self.rows, dtype=np.int32)
        return aruco.GridBoard((self.cols, self.rows), self.size, self.separation, dictionary, ids)

    def __str__(self) -> str:
        return self.spec or self.describe()

    def describe(self) -> str:
        if self.kind == "chessboard":
            return f"chessboard {self.cols}x{self.rows} inner corners, {self.size * 1e3:g} mm squares"
        if self.kind == "charuco":
            legacy = " (legacy layout)" if self.legacy else ""
            return (f"ChArUco {self.cols}x{self.rows} squares, {self.size * 1e3:g} mm squares, "
                    f"{self.marker * 1e3:g} mm markers, {self.dictionary}{legacy}")
        if self.kind == "circles":
            return (f"{'asymmetric' if self.asymmetric else 'symmetric'} circle grid {self.cols}x{self.rows}, "
                    f"{self.size * 1e3:g} mm spacing")
        return (f"ArUco grid {self.cols}x{self.rows} markers, {self.size * 1e3:g} mm markers, "
                f"{self.separation * 1e3:g} mm gaps, {self.dictionary}, ids from {self.first_id}")


def parse_board(spec: Any) -> Board:
    """`Board.parse(spec)`."""
    return Board.parse(spec)


def _grid(spec: str, text: str, kind: str) -> Tuple[int, int]:
    pieces = text.lower().split("x")
    if len(pieces) != 2 or not all(p.strip().isdigit() for p in pieces):
        raise _spec_error(spec, f"size {text!r}", "must be COLSxROWS with two positive integers, e.g. 9x6", kind)
    cols, rows = (int(p) for p in pieces)
    if cols <= 0 or rows <= 0:
        raise _spec_error(spec, f"size {text!r}", "both counts must be positive", kind)
    return cols, rows


def _length(spec: str, part: str, text: str, kind: str, allow_zero: bool = False) -> float:
    try:
        value = float(text)
    except ValueError:
        raise _spec_error(spec, part, "is not a number (lengths are in metres, e.g. 0.025)", kind) from None
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise _spec_error(spec, part, "must be a positive length in metres", kind)
    if value > 10:
        raise _spec_error(spec, part, f"is {value:g} m; lengths are in metres (did you give millimetres?)", kind)
    return value


def _dictionary(spec: str, text: str, kind: str) -> str:
    name = text.strip()
    if name.isdigit():
        number = int(name)
        if number not in _DICT_BY_NUMBER:
            raise _spec_error(spec, f"dictionary {text!r}", f"no OpenCV dictionary has number {number} "
                              f"(0..{max(_DICT_BY_NUMBER)})", kind)
        return _DICT_BY_NUMBER[number]
    for candidate in (name, "DICT_" + name):
        for known in DICTIONARIES:
            if candidate.upper() == known.upper():
                return known
    raise _spec_error(spec, f"dictionary {text!r}", "is not an OpenCV dictionary name such as DICT_6X6_250 "
                      f"(known: {', '.join(DICTIONARIES)})", kind)


def dictionary_size(name: str) -> int:
    if name in _DICT_SIZES:
        return _DICT_SIZES[name]
    return int(name.rsplit("_", 1)[1])


def _check_ids(spec: str, dictionary: str, first: int, count: int, kind: str) -> None:
    available = dictionary_size(dictionary)
    if first + count > available:
        raise _spec_error(spec, f"dictionary {dictionary}",
                          f"has {available} markers but the board needs ids {first}..{first + count - 1}", kind)
