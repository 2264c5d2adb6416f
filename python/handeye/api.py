"""The Python API: `calibrate` from absolute poses, `solve_axxb` from relative motions.

Conventions (docs/conventions.md): `T_a_b` maps points in frame b to frame a; arrays of shape
(N, 4, 4) are row-major homogeneous transforms in metres. Eye-in-hand: X = flange_T_camera and
base_T_flange[i] @ X @ camera_T_target[i] is constant. Eye-to-hand: X = base_T_camera and
inv(base_T_flange[i]) @ X @ camera_T_target[i] is constant.

`calibrate`, `calibrate_many` (many recordings at once, on every core), `solve_axxb` and the result
classes live in the Rust extension (`handeye._core`):
the call from Python to the answer crosses the language boundary once, and everything but X is
computed only when asked for.
"""

from __future__ import annotations

from typing import Any, Dict, Tuple

import numpy as np

from . import _core
from ._core import (
    DEFAULT_METHOD,
    Calibration,
    Diagnostics,
    Observability,
    Residuals,
    RobustReport,
    calibrate,
    calibrate_many,
    solve_axxb,
)
from .errors import InvalidInputError

SETUPS: Tuple[str, ...] = ("eye_in_hand", "eye_to_hand")
#: The solvers, each usable on its own or as the robust pipeline's inner solver.
SOLVERS: Tuple[str, ...] = tuple(name for name, _, _ in _core.methods())
#: Solvers the robust pipeline can use inside (it compares A X with X B per motion).
INNER_METHODS: Tuple[str, ...] = tuple(m for m in SOLVERS if m not in ("andreff_scale", "shah", "li"))
#: Every method name `calibrate` accepts; "robust" (the default) is seed 001's pipeline.
METHODS: Tuple[str, ...] = ("robust",) + SOLVERS
#: The keys of `calibrate(..., robust={...})` and what each means.
ROBUST_KEYS: Dict[str, str] = dict(_core.ROBUST_KEYS)
#: The keys of `calibrate(..., refine={...})` and what each means.
REFINE_KEYS: Dict[str, str] = dict(_core.REFINE_KEYS)
#: The keys of `calibrate_from_images(..., pixels={...})` (the pixel refinement) and what each means.
PIXEL_KEYS: Dict[str, str] = dict(_core.PIXEL_KEYS)
ROBUST_DESCRIPTION = (
    "Schmidt, Vogt, Niemann 2003 (seed 001): movement pre-selection and pair selection by rotation axes, "
    "RANSAC against bad robot poses, final solve with inner_method (default daniilidis) on the movements "
    "between good poses"
)
PAIRS: Tuple[str, ...] = ("all", "consecutive")


def transform_difference(a: Any, b: Any) -> Tuple[float, float]:
    """(rotation angle in degrees, translation distance in mm) between two 4x4 rigid transforms."""
    try:
        a, b = np.asarray(a), np.asarray(b)
        complex_input = np.iscomplexobj(a) or np.iscomplexobj(b)
        if not complex_input:
            a, b = a.astype(np.float64), b.astype(np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInputError(f"transform_difference: inputs must be 4x4 arrays of numbers ({exc})") from None
    if complex_input:
        raise InvalidInputError("transform_difference: inputs are complex; pass real 4x4 arrays (the imaginary part "
                                "would be dropped silently otherwise)")
    return _core.transform_difference(a, b)


def convention_readings(robot_poses: Any, camera_poses: Any, *, setup: str) -> Dict[str, Any]:
    """What the poses look like under each reading of the conventions (what `handeye doctor`
    shows): the median rotation misfit in degrees of the best X as given (``stated_deg``), with the
    camera poses inverted (``camera_inverted_deg``) and with the robot poses inverted, which is the
    same as the other setup (``robot_inverted_deg``); the camera-to-robot length ratio along the
    same screw axes (``length_ratio``, 1 in one unit); and ``refusal``, the message `calibrate`
    raises on these poses (None when they pass the checks). None where the data cannot tell."""
    return dict(_core.convention_readings(robot_poses, camera_poses, setup=setup))


def method_descriptions() -> Dict[str, str]:
    """Every method's name and one line with its reference."""
    return {"robust": ROBUST_DESCRIPTION, **{name: text for name, text, _ in _core.methods()}}


__all__ = [
    "SETUPS",
    "METHODS",
    "SOLVERS",
    "INNER_METHODS",
    "DEFAULT_METHOD",
    "ROBUST_KEYS",
    "REFINE_KEYS",
    "PIXEL_KEYS",
    "RobustReport",
    "PAIRS",
    "Calibration",
    "Diagnostics",
    "Observability",
    "Residuals",
    "calibrate",
    "calibrate_many",
    "solve_axxb",
    "transform_difference",
    "convention_readings",
    "method_descriptions",
]
