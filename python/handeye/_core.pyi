"""Type stubs for the Rust extension `handeye._core` (crates/handeye-py)."""

from typing import Any, Dict, List, Optional, Tuple, Union, final

import numpy as np
import numpy.typing as npt

from .errors import HandEyeError

__all__ = [
    "Calibration",
    "Residuals",
    "Observability",
    "RobustReport",
    "Diagnostics",
    "Calibrator",
    "PoseModel",
    "pose_model",
    "candidate_poses",
    "spread_poses",
    "DEFAULT_METHOD",
    "ROBUST_KEYS",
    "REFINE_KEYS",
    "PIXEL_KEYS",
    "calibrate_pixels",
    "calibrate",
    "solve_axxb",
    "calibrate_many",
    "methods",
    "rotation_to_quaternion_wxyz",
    "quaternion_wxyz_to_rotation",
    "transform_difference",
    "check_poses",
    "convention_readings",
    "rotation_vector_to_matrix",
    "continuous_sequence",
    "__version__",
    "_profile_calibrate",
]

__version__: str
DEFAULT_METHOD: str
ROBUST_KEYS: List[Tuple[str, str]]
REFINE_KEYS: List[Tuple[str, str]]
PIXEL_KEYS: List[Tuple[str, str]]

@final
class Residuals:
    """Per-motion disagreement between A @ X and X @ B."""

    @property
    def rotation_deg(self) -> npt.NDArray[np.float64]: ...
    @property
    def translation_mm(self) -> npt.NDArray[np.float64]: ...
    @property
    def rotation_deg_rms(self) -> float: ...
    @property
    def rotation_deg_median(self) -> float: ...
    @property
    def rotation_deg_max(self) -> float: ...
    @property
    def translation_mm_rms(self) -> float: ...
    @property
    def translation_mm_median(self) -> float: ...
    @property
    def translation_mm_max(self) -> float: ...
    def summary(self) -> Dict[str, float]: ...
    def __len__(self) -> int: ...

@final
class Observability:
    """Rotation-axis coverage of the motions."""

    @property
    def rotating_motions(self) -> int: ...
    @property
    def axis_spread_deg(self) -> float: ...
    @property
    def dominant_axis(self) -> Tuple[float, float, float]: ...
    def to_dict(self) -> Dict[str, Any]: ...

@final
class RobustReport:
    """What the robust pipeline (method="robust", seed 001) selected and rejected."""

    @property
    def inner_method(self) -> str: ...
    @property
    def formed(self) -> int: ...
    @property
    def partners(self) -> Optional[int]: ...
    @property
    def candidates(self) -> int: ...
    @property
    def angle_range_deg(self) -> Tuple[float, float]: ...
    @property
    def exhaustive(self) -> bool: ...
    @property
    def selected_motions(self) -> npt.NDArray[np.int64]: ...
    @property
    def selected_pairs(self) -> npt.NDArray[np.int64]: ...
    @property
    def pair_ratings(self) -> npt.NDArray[np.float64]: ...
    @property
    def rating(self) -> float: ...
    @property
    def condition_before(self) -> float: ...
    @property
    def condition_after(self) -> float: ...
    @property
    def ransac(self) -> bool: ...
    @property
    def samples(self) -> Optional[int]: ...
    @property
    def samples_required(self) -> Optional[int]: ...
    @property
    def rotation_threshold_deg(self) -> Optional[float]: ...
    @property
    def translation_threshold_mm(self) -> Optional[float]: ...
    @property
    def motion_inliers(self) -> npt.NDArray[np.bool_]: ...
    @property
    def pose_inliers(self) -> npt.NDArray[np.bool_]: ...
    @property
    def outlier_poses(self) -> npt.NDArray[np.int64]: ...
    @property
    def refit(self) -> str: ...
    @property
    def used(self) -> int: ...
    @property
    def note(self) -> Optional[str]: ...
    def to_dict(self) -> Dict[str, Any]: ...

@final
class Diagnostics:
    """What the data say about X (see Calibration.diagnostics)."""

    @property
    def findings(self) -> List[Dict[str, str]]: ...
    @property
    def warnings(self) -> List[str]: ...
    @property
    def codes(self) -> List[str]: ...
    @property
    def singular_values(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def condition(self) -> Optional[float]: ...
    @property
    def axis_spread_deg(self) -> float: ...
    @property
    def largest_rotation_deg(self) -> Optional[float]: ...
    @property
    def rotating_motions(self) -> int: ...
    @property
    def screw_angle_defect_deg(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def screw_along_axis_defect_mm(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def flagged_motions(self) -> Optional[npt.NDArray[np.int64]]: ...
    @property
    def suspect_poses(self) -> Optional[List[int]]: ...
    def to_dict(self) -> Dict[str, Any]: ...

@final
class Calibration:
    """The result of a calibration (see handeye.calibrate)."""

    @property
    def robust(self) -> Optional[RobustReport]: ...
    @property
    def pose_inliers(self) -> Optional[npt.NDArray[np.bool_]]: ...
    @property
    def motion_inliers(self) -> Optional[npt.NDArray[np.bool_]]: ...
    @property
    def covariance(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def sigma_rotation_deg(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def sigma_translation_mm(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def noise_estimate(self) -> Optional[Tuple[float, float]]: ...
    @property
    def refinement(self) -> Optional[Dict[str, Any]]: ...
    def predict(self, robot_poses: Any) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    @property
    def reprojection(self) -> Optional[Dict[str, Any]]: ...
    @property
    def diagnostics(self) -> Diagnostics: ...
    @property
    def X(self) -> npt.NDArray[np.float64]: ...
    @property
    def Y(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def scale(self) -> Optional[float]: ...
    @property
    def scale_sigma(self) -> Optional[float]: ...
    @property
    def pose_residuals(self) -> Optional[Residuals]: ...
    @property
    def setup(self) -> Optional[str]: ...
    @property
    def method(self) -> str: ...
    @property
    def iterations(self) -> Optional[int]: ...
    @property
    def n_poses(self) -> Optional[int]: ...
    @property
    def n_motions(self) -> int: ...
    @property
    def motion_pairs(self) -> npt.NDArray[np.int64]: ...
    @property
    def residuals(self) -> Residuals: ...
    @property
    def trace(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def singular_values(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def observability(self) -> Observability: ...
    @property
    def rotation(self) -> npt.NDArray[np.float64]: ...
    @property
    def translation(self) -> npt.NDArray[np.float64]: ...
    @property
    def translation_mm(self) -> npt.NDArray[np.float64]: ...
    @property
    def quaternion_wxyz(self) -> npt.NDArray[np.float64]: ...
    @property
    def quaternion_xyzw(self) -> npt.NDArray[np.float64]: ...
    def to_dict(self) -> Dict[str, Any]: ...
    @staticmethod
    def from_dict(d: Dict[str, Any]) -> "Calibration": ...
    def to_json(self, **kwargs: Any) -> str: ...
    @staticmethod
    def from_json(text: str) -> "Calibration": ...

def calibrate(
    robot_poses: Any,
    camera_poses: Any,
    *,
    setup: str,
    method: str = "robust",
    inner_method: str = "daniilidis",
    robust: Optional[Dict[str, Any]] = None,
    pairs: str = "all",
    x0: Optional[Any] = None,
    max_iterations: Optional[int] = None,
    tolerance: float = 1e-10,
    rotation_tolerance: float = 1e-2,
    keep_trace: bool = True,
    refine: Union[None, bool, Dict[str, Any]] = None,
    check: bool = True,
    scale: str = "metric",
) -> Calibration: ...
def calibrate_many(
    robot_poses: Any,
    camera_poses: Optional[Any] = None,
    *,
    setup: str,
    method: str = "robust",
    inner_method: str = "daniilidis",
    robust: Optional[Dict[str, Any]] = None,
    pairs: str = "all",
    x0: Optional[Any] = None,
    max_iterations: Optional[int] = None,
    tolerance: float = 1e-10,
    rotation_tolerance: float = 1e-2,
    keep_trace: bool = True,
    refine: Union[None, bool, Dict[str, Any]] = None,
    check: bool = True,
    threads: Optional[int] = None,
    scale: str = "metric",
) -> List[Union[Calibration, HandEyeError]]: ...
def _profile_calibrate(
    robot_poses: npt.ArrayLike, camera_poses: npt.ArrayLike, setup: str
) -> List[Tuple[str, float]]: ...
def solve_axxb(
    A: Any,
    B: Any,
    *,
    method: str = "robust",
    inner_method: str = "daniilidis",
    robust: Optional[Dict[str, Any]] = None,
    x0: Optional[Any] = None,
    max_iterations: Optional[int] = None,
    tolerance: float = 1e-10,
    rotation_tolerance: float = 1e-2,
    keep_trace: bool = True,
    refine: Union[None, bool, Dict[str, Any]] = None,
) -> Calibration: ...
def methods() -> List[Tuple[str, str, bool]]: ...
def rotation_to_quaternion_wxyz(rotation: npt.NDArray[np.float64], tolerance: float = 1e-2) -> List[float]: ...
def quaternion_wxyz_to_rotation(
    quaternion: List[float], argument: str = "quaternion", tolerance: float = 1e-3
) -> npt.NDArray[np.float64]: ...
def check_poses(
    robot_poses: Any, camera_poses: Any, *, setup: str, rotation_tolerance: float = 1e-2
) -> Tuple[List[Tuple[float, float]], List[Tuple[int, int]]]: ...
def convention_readings(
    robot_poses: Any, camera_poses: Any, *, setup: str, rotation_tolerance: float = 1e-2
) -> Dict[str, Any]: ...
def calibrate_pixels(
    robot_poses: Any,
    camera_poses: Any,
    board_points: Any,
    image_points: Any,
    camera_matrix: Any,
    distortion: Any,
    *,
    setup: str,
    camera_model: str = "pinhole",
    pixels: Optional[Dict[str, Any]] = None,
    method: str = "robust",
    inner_method: str = "daniilidis",
    robust: Optional[Dict[str, Any]] = None,
    pairs: str = "all",
    refine: Union[None, bool, Dict[str, Any]] = None,
    rotation_tolerance: float = 1e-2,
    check: bool = True,
) -> Calibration: ...
def transform_difference(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> Tuple[float, float]: ...
def rotation_vector_to_matrix(
    rotation_vector: List[float], argument: str = "rotation_vector"
) -> npt.NDArray[np.float64]: ...
def continuous_sequence(
    seed: int,
    setup: str = "eye_in_hand",
    *,
    frames: int = 100,
    step_rotation_deg: float = 2.0,
    step_translation_mm: float = 5.0,
    smoothness: float = 0.9,
    camera_noise: Tuple[float, float] = ...,
    robot_noise: Tuple[float, float] = ...,
    outlier_fraction: float = 0.0,
    outlier_error: Tuple[float, float] = ...,
    camera_drift: Tuple[float, float] = ...,
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], List[bool]]: ...

@final
class PoseModel:
    """X and Y with their covariance and the noise model, to plan the next pose from."""

    @property
    def X(self) -> npt.NDArray[np.float64]: ...
    @property
    def Y(self) -> npt.NDArray[np.float64]: ...
    @property
    def setup(self) -> str: ...
    @property
    def covariance(self) -> npt.NDArray[np.float64]: ...
    @property
    def sigma_rotation_deg(self) -> List[float]: ...
    @property
    def sigma_translation_mm(self) -> List[float]: ...
    def predicted_camera_poses(self, candidates: Any) -> npt.NDArray[np.float64]: ...
    def suggest(self, recorded: Any, candidates: Any, k: int = 1, allowed: Optional[List[bool]] = None,
                planning_noise: str = "calibration") -> Dict[str, Any]: ...

@final
class Calibrator:
    """The streaming calibrator (crates/handeye/src/stream.rs); use handeye.Calibrator."""

    def __new__(
        cls,
        *,
        setup: str,
        method: str = "robust",
        inner_method: str = "daniilidis",
        robust: Optional[Dict[str, Any]] = None,
        pairs: str = "all",
        max_iterations: Optional[int] = None,
        tolerance: float = 1e-10,
        rotation_tolerance: float = 1e-2,
        refine: Union[None, bool, Dict[str, Any]] = None,
        check: bool = True,
        ready_sigma_deg_mm: Tuple[float, float] = ...,
        false_alarm: float = 0.01,
        outlier_probability: float = 1e-3,
    ) -> "Calibrator": ...
    def add(self, base_T_flange: Any, camera_T_target: Any, stamp: Optional[float] = None) -> Dict[str, Any]: ...
    def status(self) -> Dict[str, Any]: ...
    def result(self) -> Calibration: ...
    def check(self, base_T_flange: Any, camera_T_target: Any) -> Dict[str, Any]: ...
    def restart(self, x0: Optional[Any] = None, keep_target: bool = True) -> None: ...
    def model(self) -> Optional[PoseModel]: ...
    def settings(self) -> Dict[str, Any]: ...
    @property
    def n_poses(self) -> int: ...
    @property
    def refused(self) -> int: ...
    @property
    def setup(self) -> str: ...
    @property
    def robot_poses(self) -> npt.NDArray[np.float64]: ...
    @property
    def camera_poses(self) -> npt.NDArray[np.float64]: ...
    @property
    def flagged(self) -> List[bool]: ...
    @property
    def stamps(self) -> List[Optional[float]]: ...

def pose_model(
    robot_poses: Any,
    camera_poses: Any,
    *,
    setup: str,
    method: str = "robust",
    inner_method: str = "daniilidis",
    robust: Optional[Dict[str, Any]] = None,
    pairs: str = "all",
    max_iterations: Optional[int] = None,
    tolerance: float = 1e-10,
    rotation_tolerance: float = 1e-2,
    refine: Union[None, bool, Dict[str, Any]] = None,
    check: bool = True,
) -> PoseModel: ...
def spread_poses(
    recorded: Any,
    candidates: Any,
    *,
    setup: str,
    k: int = 1,
    allowed: Optional[List[bool]] = None,
) -> Dict[str, Any]: ...
def candidate_poses(
    start: Any,
    *,
    rotation_deg: float = 25.0,
    translation_mm: float = 100.0,
    count: int = 500,
    seed: int = 0,
    pivot: Optional[List[float]] = None,
) -> npt.NDArray[np.float64]: ...
