"""handeye: robot hand-eye calibration (AX = XB) with dual quaternions and a Rust core.

>>> import handeye
>>> cal = handeye.calibrate(base_T_flange, camera_T_target, setup="eye_in_hand")  # doctest: +SKIP
>>> cal.X            # flange_T_camera, 4x4, metres                                 # doctest: +SKIP

See docs/conventions.md for frames, units and quaternion orders.
"""

from . import sim
from ._core import __version__
from .api import (
    DEFAULT_METHOD,
    INNER_METHODS,
    METHODS,
    PAIRS,
    PIXEL_KEYS,
    REFINE_KEYS,
    ROBUST_KEYS,
    SETUPS,
    SOLVERS,
    Calibration,
    Diagnostics,
    Observability,
    Residuals,
    RobustReport,
    calibrate,
    calibrate_many,
    convention_readings,
    method_descriptions,
    solve_axxb,
    transform_difference,
)
from .errors import (
    ConvergenceError,
    ConvergenceWarning,
    DegenerateMotionError,
    HandEyeError,
    InternalError,
    InvalidInputError,
    PoseFileError,
    WeakDataWarning,
)
from .plan import Suggestion, candidate_poses, easy_handeye_poses, suggest_poses
from .stream import Calibrator, DriftCheck, Update

__all__ = [
    "__version__",
    "sim",
    "METHODS",
    "SOLVERS",
    "INNER_METHODS",
    "DEFAULT_METHOD",
    "ROBUST_KEYS",
    "REFINE_KEYS",
    "PIXEL_KEYS",
    "RobustReport",
    "PAIRS",
    "SETUPS",
    "Calibration",
    "Observability",
    "Residuals",
    "calibrate",
    "calibrate_many",
    "solve_axxb",
    "transform_difference",
    "convention_readings",
    "method_descriptions",
    "HandEyeError",
    "InvalidInputError",
    "DegenerateMotionError",
    "ConvergenceError",
    "InternalError",
    "PoseFileError",
    "WeakDataWarning",
    "ConvergenceWarning",
    "Diagnostics",
    "Calibrator",
    "Update",
    "DriftCheck",
    "suggest_poses",
    "Suggestion",
    "candidate_poses",
    "easy_handeye_poses",
]
