"""Camera intrinsics: read from a file (OpenCV or ROS conventions) or calibrate from board images.

Files (YAML or JSON; the key names are matched without regard to case):

- OpenCV style: `camera_matrix` (also `K`, `cameraMatrix`, `intrinsic_matrix`, `mtx`) as a 3x3
  list, a flat list of 9, or `{rows: 3, cols: 3, data: [...]}`; distortion `distortion_coefficients`
  (also `dist_coeffs`, `distCoeffs`, `dist`, `D`, `distortion`) as a list or `{rows, cols, data}`;
  optional `image_width`/`image_height` (or `image_size: [w, h]`).
- OpenCV FileStorage YAML (`%YAML:1.0` header, `!!opencv-matrix` nodes), as cv2.FileStorage writes.
- ROS camera_info YAML (`camera_matrix.data`, `distortion_model`, `distortion_coefficients.data`,
  `image_width`, `image_height`) and ROS 2 CameraInfo (`k`, `d`, `width`, `height`).
- Plain `fx, fy, cx, cy` (optionally `skew`), as in ROS-Industrial's calibration configs, at the top
  level or under `intrinsics:` / `camera:`.

Two lens models, both OpenCV's: the pinhole model with radial-tangential distortion (ROS
`plumb_bob` / `rational_polynomial`; 4, 5, 8, 12 or 14 coefficients), and the fisheye model
(cv2.fisheye, Kannala-Brandt equidistant: theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3
theta^6 + k4 theta^8); ROS `equidistant`, also `fisheye`, `kannala_brandt`, `kb4`; exactly 4
coefficients), chosen by the file's `distortion_model` (or `model="fisheye"`). A file naming
any other model is refused rather than read as the wrong one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..errors import InvalidInputError, PoseFileError
from ..io.textfile import JSON, YAML, parse_json, parse_yaml, read_text, yaml_module
from ._cv import cv2_module
from .detect import MIN_POINTS, Detection, detect_images

K_KEYS = ("camera_matrix", "k", "cameramatrix", "intrinsic_matrix", "intrinsics_matrix", "mtx", "intrinsic")
D_KEYS = ("distortion_coefficients", "dist_coeffs", "distcoeffs", "dist_coefs", "distortion_coefs", "dist", "d",
          "distortion")
NESTS = ("intrinsics", "camera", "camera_info", "calibration")
OPENCV_MODELS = ("plumb_bob", "rational_polynomial", "opencv", "radtan", "radial-tangential", "pinhole", "none", "")
FISHEYE_MODELS = ("equidistant", "fisheye", "kannala_brandt", "kannala-brandt", "kb4", "opencv_fisheye")
MODELS = ("pinhole", "fisheye")
DIST_LENGTHS = (0, 4, 5, 8, 12, 14)


@dataclass
class Intrinsics:
    """A camera: pinhole with OpenCV's radial-tangential distortion, or OpenCV's fisheye model."""

    K: np.ndarray  #: 3x3 camera matrix
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))  #: OpenCV distortion coefficients
    image_size: Optional[Tuple[int, int]] = None  #: (width, height) in pixels, if known
    source: str = ""  #: the file it was read from, or how it was obtained
    rms_px: Optional[float] = None  #: when calibrated here: cv2.calibrateCamera's RMS reprojection error
    per_image_rms_px: Optional[Dict[str, float]] = None  #: when calibrated here: RMS per image used
    images_used: Optional[List[str]] = None  #: when calibrated here
    model: str = "pinhole"  #: "pinhole" (cv2.projectPoints) or "fisheye" (cv2.fisheye, 4 coefficients)

    def __post_init__(self) -> None:
        self.K = _camera_matrix(self.K, "", "K")
        if self.model not in MODELS:
            raise InvalidInputError(f"intrinsics: model {self.model!r} is not known; use one of {', '.join(MODELS)}")
        self.dist = _distortion(self.dist, "", "dist", self.model)
        if self.image_size is not None:
            w, h = (int(v) for v in self.image_size)
            if w <= 0 or h <= 0:
                raise InvalidInputError(f"{self.source or 'intrinsics'}: image size {self.image_size} must be positive")
            self.image_size = (w, h)

    @classmethod
    def from_values(cls, fx: float, fy: float, cx: float, cy: float, dist: Sequence[float] = (),
                    image_size: Optional[Tuple[int, int]] = None, source: str = "given values") -> "Intrinsics":
        return cls(np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]), np.asarray(dist, float),
                   image_size, source)

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    def project(self, object_points: Any, rvec: Any, tvec: Any) -> np.ndarray:
        """(N, 2) pixels of target points (N, 3) seen with the pose (rvec, tvec), by this model."""
        cv2 = cv2_module("projecting board points")
        obj = np.ascontiguousarray(np.asarray(object_points, np.float64).reshape(-1, 1, 3))
        rvec = np.ascontiguousarray(np.asarray(rvec, np.float64).reshape(3, 1))
        tvec = np.ascontiguousarray(np.asarray(tvec, np.float64).reshape(3, 1))
        if self.model == "fisheye":
            proj, _ = cv2.fisheye.projectPoints(obj, rvec, tvec, self.K, self.dist)
        else:
            proj, _ = cv2.projectPoints(obj, rvec, tvec, self.K, self.dist)
        return proj.reshape(-1, 2)

    def normalized(self, image_points: Any) -> np.ndarray:
        """(N, 2) undistorted normalized coordinates (x/z, y/z) of pixels, by this model."""
        cv2 = cv2_module("undistorting board points")
        img = np.ascontiguousarray(np.asarray(image_points, np.float64).reshape(-1, 1, 2))
        if self.model == "fisheye":
            out = cv2.fisheye.undistortPoints(img, self.K, self.dist)
        else:
            out = cv2.undistortPoints(img, self.K, self.dist)
        return out.reshape(-1, 2)

    def to_dict(self) -> Dict[str, Any]:
        return {"model": self.model, "camera_matrix": self.K.tolist(), "distortion_coefficients": self.dist.tolist(),
                "image_size": list(self.image_size) if self.image_size else None, "source": self.source,
                "rms_px": self.rms_px}

    def summary(self) -> str:
        text = (f"{self.model} fx {self.fx:.3f} fy {self.fy:.3f} cx {self.cx:.3f} cy {self.cy:.3f} px, "
                f"distortion {np.array2string(self.dist, precision=4)}")
        if self.rms_px is not None:
            text += f", calibrated on {len(self.images_used or [])} images, RMS {self.rms_px:.3f} px"
        return f"{text} ({self.source})" if self.source else text


def as_intrinsics(value: Any) -> Intrinsics:
    """An Intrinsics from an Intrinsics, a file path, a dict in one of the file forms, or (K, dist)."""
    if isinstance(value, Intrinsics):
        return value
    if isinstance(value, (str, Path)):
        return read_intrinsics(value)
    if isinstance(value, dict):
        return intrinsics_from_mapping(value, "intrinsics")
    if isinstance(value, (tuple, list)) and len(value) == 2:
        return Intrinsics(np.asarray(value[0], float), np.asarray(value[1], float), source="given (K, dist)")
    if isinstance(value, (tuple, list)) and len(value) == 3 and isinstance(value[2], str):
        return Intrinsics(np.asarray(value[0], float), np.asarray(value[1], float), source="given (K, dist, model)",
                          model=value[2])
    raise InvalidInputError("intrinsics: expected a file path, an Intrinsics, a dict with camera_matrix and "
                            "distortion_coefficients, or a (K, dist) pair or (K, dist, model) triple; got "
                            f"{type(value).__name__}")


# -- files -------------------------------------------------------------------------------------------

def read_intrinsics(path: Union[str, Path]) -> Intrinsics:
    """Reads intrinsics from a YAML or JSON file (see the module docstring)."""
    p = str(path)
    if not Path(p).exists():
        raise PoseFileError(p, "", "intrinsics file not found", "check the path")
    if Path(p).suffix.lower() == ".json":
        data = parse_json(read_text(p, JSON), p)
    else:
        text = read_text(p, YAML)
        try:
            data = parse_json(text, p)  # JSON under another name (YAML would read most of it too)
        except PoseFileError:
            data = _load_yaml(p, text)
    if not isinstance(data, dict):
        raise PoseFileError(p, "", "top level must be a mapping with camera_matrix (or K, or fx/fy/cx/cy)")
    return intrinsics_from_mapping(data, p)


def _load_yaml(path: str, text: str) -> Any:
    yaml = yaml_module(f"reading intrinsics from {path}")
    # OpenCV FileStorage writes "%YAML:1.0" (OpenCV <= 4; not valid YAML syntax) or "%YAML 1.2" (OpenCV 5;
    # PyYAML reads YAML 1.1), and tags matrices !!opencv-matrix.
    text = re.sub(r"^%YAML[: ]\s*1\.\d+\s*$", "", text, count=1, flags=re.MULTILINE)

    class _Loader(yaml.SafeLoader):
        pass

    def _matrix(loader: Any, node: Any) -> Any:
        return loader.construct_mapping(node, deep=True)

    for tag in ("tag:yaml.org,2002:opencv-matrix", "tag:yaml.org,2002:opencv-nd-matrix"):
        _Loader.add_constructor(tag, _matrix)
    return parse_yaml(text, path, f"reading intrinsics from {path}", _Loader)


def _find(data: Dict[str, Any], keys: Sequence[str]) -> Tuple[Optional[str], Any]:
    lowered = {str(k).lower(): k for k in data}
    for key in keys:
        if key in lowered:
            return lowered[key], data[lowered[key]]
    return None, None


def intrinsics_from_mapping(data: Dict[str, Any], path: str) -> Intrinsics:
    """Intrinsics from an already parsed file (`path` names it in errors)."""
    k_key, k_value = _find(data, K_KEYS)
    has_focal = _find(data, ("fx",))[0] is not None
    if k_key is None and not has_focal:
        for nest in NESTS:
            n_key, inner = _find(data, (nest,))
            if isinstance(inner, dict):
                try:
                    return intrinsics_from_mapping(inner, path)
                except PoseFileError as exc:
                    raise PoseFileError(path, f'key "{n_key}"', str(exc).split(": ", 1)[-1]) from None
        raise PoseFileError(path, "", "has no camera matrix",
                            "give camera_matrix (or K) as 3x3 / {rows, cols, data}, or fx, fy, cx, cy")
    if k_key is not None:
        K = _camera_matrix(_matrix_value(k_value, path, k_key), path, f'key "{k_key}"')
    else:
        values = {}
        for name in ("fx", "fy", "cx", "cy"):
            key, v = _find(data, (name,))
            if key is None:
                raise PoseFileError(path, "", f'has fx but no "{name}"', "give fx, fy, cx and cy (pixels)")
            values[name] = _number(v, path, f'key "{key}"')
        skew_key, skew = _find(data, ("skew", "s"))
        s = _number(skew, path, f'key "{skew_key}"') if skew_key else 0.0
        K = _camera_matrix([[values["fx"], s, values["cx"]], [0, values["fy"], values["cy"]], [0, 0, 1]],
                           path, "fx/fy/cx/cy")
    model_key, model = _find(data, ("distortion_model", "dist_model", "camera_model", "model"))
    lens = "pinhole"
    if model_key is not None and isinstance(model, str):
        if model.lower() in FISHEYE_MODELS:
            lens = "fisheye"
        elif model.lower() not in OPENCV_MODELS:
            raise PoseFileError(path, f'key "{model_key}"', f"distortion model {model!r} is not one handeye knows",
                                "handeye.vision reads OpenCV's pinhole (plumb_bob / rational_polynomial) and fisheye "
                                "(equidistant) models")
    d_key, d_value = _find(data, D_KEYS)
    if d_key is None:
        if lens == "fisheye":
            raise PoseFileError(path, "", "names the fisheye model but has no distortion coefficients",
                                "give its 4 coefficients k1, k2, k3, k4")
        dist = np.zeros(5)
    else:
        dist = _distortion(_matrix_value(d_value, path, d_key), path, f'key "{d_key}"', lens)
    size = _image_size(data, path)
    return Intrinsics(K, dist, size, path, model=lens)


def _matrix_value(value: Any, path: str, key: str) -> Any:
    if isinstance(value, dict):
        lowered = {str(k).lower(): v for k, v in value.items()}
        if "data" not in lowered:
            raise PoseFileError(path, f'key "{key}"', "is a mapping without \"data\"",
                                "write it as a list or as {rows, cols, data}")
        data = lowered["data"]
        try:
            arr = np.asarray([float(v) for v in np.asarray(data, dtype=object).ravel()], dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise PoseFileError(path, f'key "{key}.data"', "is not a list of numbers") from None
        rows, cols = lowered.get("rows"), lowered.get("cols")
        if rows is not None and cols is not None:
            try:
                whole = float(rows) == int(rows) and float(cols) == int(cols)
                rows, cols = int(rows), int(cols)
            except (TypeError, ValueError, OverflowError):
                whole = False
            if not whole:
                raise PoseFileError(path, f'key "{key}"', "rows and cols must be integers")
            if rows * cols != arr.size:
                raise PoseFileError(path, f'key "{key}"', f"says {rows}x{cols} but data has {arr.size} numbers")
            return arr.reshape(rows, cols)
        return arr
    try:
        if value and isinstance(value[0], (list, tuple)):
            return np.asarray([[float(v) for v in row] for row in value], dtype=np.float64)
        return np.asarray([float(v) for v in value], dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise PoseFileError(path, f'key "{key}"', "is not a list (or list of lists) of numbers") from None


def _number(value: Any, path: str, where: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError):
        raise PoseFileError(path, where, f"{str(value)[:40]!r} is not a number") from None
    if not np.isfinite(out):
        raise PoseFileError(path, where, "is not finite")
    return out


def _camera_matrix(value: Any, path: str, where: str) -> np.ndarray:
    try:
        K = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise _error(path, where, "camera matrix is not numeric", "give 3x3 numbers") from None
    if K.size == 9:
        K = K.reshape(3, 3)
    if K.shape != (3, 3):
        raise _error(path, where, f"camera matrix has shape {K.shape}, expected 3x3",
                     "write it row-major as [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]")
    if not np.all(np.isfinite(K)):
        raise _error(path, where, "camera matrix has NaN or Inf")
    if K[0, 0] <= 0 or K[1, 1] <= 0 or abs(K[2, 2] - 1) > 1e-9 or np.any(np.abs(K[[1, 2, 2], [0, 0, 1]]) > 1e-9):
        raise _error(path, where, "camera matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0",
                     f"got {K.tolist()}")
    return K


def _distortion(value: Any, path: str, where: str, model: str = "pinhole") -> np.ndarray:
    try:
        d = np.asarray(value, dtype=np.float64).ravel()
    except (TypeError, ValueError, OverflowError):
        raise _error(path, where, "distortion coefficients are not numeric") from None
    if model == "fisheye":
        if d.size != 4 or not np.all(np.isfinite(d)):
            raise _error(path, where, f"the fisheye model takes 4 finite coefficients (k1, k2, k3, k4), got {d.size}")
        return d
    if d.size not in DIST_LENGTHS:
        raise _error(path, where, f"has {d.size} distortion coefficients",
                     "OpenCV takes 4, 5, 8, 12 or 14 (k1, k2, p1, p2[, k3[, k4, k5, k6[, ...]]])")
    if not np.all(np.isfinite(d)):
        raise _error(path, where, "distortion coefficients have NaN or Inf")
    return d if d.size else np.zeros(5)


def _image_size(data: Dict[str, Any], path: str) -> Optional[Tuple[int, int]]:
    w_key, w = _find(data, ("image_width", "width"))
    h_key, h = _find(data, ("image_height", "height"))
    if w_key is not None and h_key is not None:
        return _pixels(w, path, f'key "{w_key}"'), _pixels(h, path, f'key "{h_key}"')
    s_key, s = _find(data, ("image_size", "imagesize", "resolution"))
    if s_key is not None:
        if isinstance(s, dict):
            s = _matrix_value(s, path, s_key)
        try:
            values = np.asarray(s, dtype=object).ravel()
        except (TypeError, ValueError, OverflowError):
            values = np.array([])
        if values.size != 2:
            raise PoseFileError(path, f'key "{s_key}"', "must be [width, height]")
        return _pixels(values[0], path, f'key "{s_key}"'), _pixels(values[1], path, f'key "{s_key}"')
    return None


#: No camera has more pixels than this along a side; larger values are typos or corrupt files.
MAX_IMAGE_SIDE = 1_000_000


def _pixels(value: Any, path: str, where: str) -> int:
    """An image side in pixels: a whole number from 1 to MAX_IMAGE_SIDE."""
    v = _number(value, path, where)
    if not (1 <= v <= MAX_IMAGE_SIDE and v == int(v)):
        raise PoseFileError(path, where, f"image size {value!r} must be a whole number of pixels from 1 to "
                            f"{MAX_IMAGE_SIDE}")
    return int(v)


def _error(path: str, where: str, problem: str, remedy: str = "") -> InvalidInputError:
    if not path or path == "intrinsics":
        return InvalidInputError(f"intrinsics: {where}: {problem}" + (f"; {remedy}" if remedy else ""))
    return PoseFileError(path, where, problem, remedy)


# -- calibration from the images ---------------------------------------------------------------------

def calibrate_intrinsics(image_paths: Sequence[Union[str, Path]], board: Any, *, flags: int = 0,
                         min_views: int = 3, refine_markers: bool = True, min_points: int = MIN_POINTS,
                         detections: Optional[Sequence[Any]] = None, model: str = "pinhole") -> Intrinsics:
    """Intrinsics from board images with cv2.calibrateCamera (every board type; for ChArUco and
    ArUco boards the detected corners with their ids, so partial views count). `detections`, if
    given, are `detect.detect_images(image_paths, board)`'s results (a Detection, or the error that
    says why an image has none) and save detecting again. `flags` are cv2.calibrateCamera's (e.g.
    cv2.CALIB_FIX_K3). `model="fisheye"` calibrates OpenCV's fisheye model instead
    (cv2.fisheye.calibrate, skew fixed at zero, `flags` then cv2.fisheye's; it needs views that
    fill the image, corners included, to pin down its 4 coefficients). The result carries the RMS
    reprojection error (`rms_px`) and the RMS per image used."""
    cv2 = cv2_module("intrinsics calibration")
    if detections is None:
        detections = detect_images(image_paths, board, refine_markers=refine_markers, min_points=min_points)
    views = [d for d in detections if isinstance(d, Detection)]
    reasons = [str(d) for d in detections if not isinstance(d, Detection)]
    if len(views) < min_views:
        raise InvalidInputError(
            f"intrinsics calibration: the board was found in {len(views)} image(s), at least {min_views} are needed "
            "(with the board at different angles)" + (": " + "; ".join(reasons) if reasons else "")
            + "; or give the intrinsics (intrinsics=path to a YAML/JSON file)")
    sizes = {v.image_size for v in views}
    if len(sizes) > 1:
        raise InvalidInputError(f"intrinsics calibration: the images have different sizes {sorted(sizes)}; "
                                "one camera's images all have one size")
    size = sizes.pop()
    if model not in MODELS:
        raise InvalidInputError(f"intrinsics calibration: model {model!r} is not known; use one of {', '.join(MODELS)}")
    fisheye = model == "fisheye"
    if fisheye:  # cv2.fisheye.calibrate takes (1, N, 3) and (1, N, 2) float64 per view
        obj = [np.ascontiguousarray(v.object_points, np.float64).reshape(1, -1, 3) for v in views]
        img = [np.ascontiguousarray(v.image_points, np.float64).reshape(1, -1, 2) for v in views]
    else:
        obj = [np.ascontiguousarray(v.object_points, np.float32) for v in views]
        img = [np.ascontiguousarray(v.image_points, np.float32).reshape(-1, 1, 2) for v in views]
    function = "cv2.fisheye.calibrate" if fisheye else "cv2.calibrateCamera"
    try:
        if fisheye:
            criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)
            fisheye_flags = flags or (cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW)
            rms, K, dist, rvecs, tvecs = cv2.fisheye.calibrate(obj, img, size, np.eye(3), np.zeros(4),
                                                               flags=fisheye_flags, criteria=criteria)
        else:
            rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, size, None, None, flags=flags)
    except cv2.error as exc:
        raise InvalidInputError(f"intrinsics calibration: {function} failed on {len(views)} images "
                                f"({str(exc).strip().splitlines()[-1]}); give the intrinsics instead") from None
    intr = Intrinsics(np.asarray(K, np.float64), np.asarray(dist, np.float64).ravel(), size,
                      f"{function} on {len(views)} images of the board", float(rms), {},
                      [v.image for v in views], model=model)
    for v, r, t in zip(views, rvecs, tvecs):
        proj = intr.project(v.object_points, r, t)
        intr.per_image_rms_px[v.image] = float(np.sqrt(np.mean(np.sum((proj - v.image_points) ** 2, axis=1))))
    return intr
