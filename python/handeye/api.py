"""The Python API: `calibrate` from absolute poses, `solve_axxb` from relative motions.

Conventions (docs/conventions.md): `T_a_b` maps points in frame b to frame a; arrays of shape
(N, 4, 4) are row-major homogeneous transforms in metres. Eye-in-hand: X = flange_T_camera and
base_T_flange[i] @ X @ camera_T_target[i] is constant. Eye-to-hand: X = base_T_camera and
inv(base_T_flange[i]) @ X @ camera_T_target[i] is constant.
"""

from __future__ import annotations

import json
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

from . import _core
from .errors import InvalidInputError

SETUPS: Tuple[str, ...] = ("eye_in_hand", "eye_to_hand")
METHODS: Tuple[str, ...] = tuple(name for name, _, _ in _core.methods())
PAIRS: Tuple[str, ...] = ("all", "consecutive")
FORMAT = "handeye.calibration/1"


def _as_float_array(value: Any, argument: str) -> np.ndarray:
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        return value
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"{argument}: cannot be read as an array of numbers ({exc}); pass an (N, 4, 4) array of floats"
        ) from None


class Residuals:
    """Per-motion disagreement between A @ X and X @ B."""

    __slots__ = ("rotation_deg", "translation_mm")

    def __init__(self, rotation_deg: np.ndarray, translation_mm: np.ndarray) -> None:
        #: Geodesic angle between the rotations of A X and X B, degrees, one per motion.
        self.rotation_deg = rotation_deg
        #: Norm of the difference of their translations, millimetres, one per motion.
        self.translation_mm = translation_mm

    @staticmethod
    def _rms(v: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.square(v)))) if v.size else 0.0

    @property
    def rotation_deg_rms(self) -> float:
        return self._rms(self.rotation_deg)

    @property
    def rotation_deg_median(self) -> float:
        return float(np.median(self.rotation_deg)) if self.rotation_deg.size else 0.0

    @property
    def rotation_deg_max(self) -> float:
        return float(np.max(self.rotation_deg)) if self.rotation_deg.size else 0.0

    @property
    def translation_mm_rms(self) -> float:
        return self._rms(self.translation_mm)

    @property
    def translation_mm_median(self) -> float:
        return float(np.median(self.translation_mm)) if self.translation_mm.size else 0.0

    @property
    def translation_mm_max(self) -> float:
        return float(np.max(self.translation_mm)) if self.translation_mm.size else 0.0

    def summary(self) -> Dict[str, float]:
        """rms, median and max of both residuals."""
        return {
            "rotation_deg_rms": self.rotation_deg_rms,
            "rotation_deg_median": self.rotation_deg_median,
            "rotation_deg_max": self.rotation_deg_max,
            "translation_mm_rms": self.translation_mm_rms,
            "translation_mm_median": self.translation_mm_median,
            "translation_mm_max": self.translation_mm_max,
        }

    def __repr__(self) -> str:
        return (
            f"Residuals(rotation_deg rms={self.rotation_deg_rms:.4g} max={self.rotation_deg_max:.4g}, "
            f"translation_mm rms={self.translation_mm_rms:.4g} max={self.translation_mm_max:.4g}, "
            f"motions={self.rotation_deg.size})"
        )


class Observability:
    """How well the camera rotation axes cover directions (what makes X determinable)."""

    __slots__ = ("rotating_motions", "axis_spread_deg", "dominant_axis")

    def __init__(self, rotating_motions: int, axis_spread_deg: float, dominant_axis: Sequence[float]) -> None:
        #: Motions that rotate the camera by more than 1 degree.
        self.rotating_motions = int(rotating_motions)
        #: Spread of the rotation axes in degrees (for two axes, the angle between them).
        self.axis_spread_deg = float(axis_spread_deg)
        #: Dominant rotation axis, camera frame.
        self.dominant_axis = tuple(float(v) for v in dominant_axis)

    def to_dict(self) -> Dict[str, Any]:
        return {
            "rotating_motions": self.rotating_motions,
            "axis_spread_deg": self.axis_spread_deg,
            "dominant_axis": list(self.dominant_axis),
        }

    def __repr__(self) -> str:
        return f"Observability(rotating_motions={self.rotating_motions}, axis_spread_deg={self.axis_spread_deg:.3f})"


class Calibration:
    """The result of a calibration.

    Attributes:
        X: (4, 4) float64: flange_T_camera (eye-in-hand), base_T_camera (eye-to-hand), or the X of
            A X = X B for `solve_axxb` (setup None). Translation in metres.
        setup: "eye_in_hand", "eye_to_hand" or None.
        method: the solver's name.
        iterations: iterations run (iterative methods), else None.
        n_poses: absolute pose pairs given (None for `solve_axxb`).
        motion_pairs: (M, 2) int64, the (i, j) pose indices of each motion used.
        residuals: per-motion `Residuals`.
        trace: (K, 4, 4) X after each iteration (iterative methods), else None.
        singular_values: (8,) singular values of Daniilidis' 6M x 8 system for these motions,
            largest first (sigma_1 / sigma_6 is seed 001's condition number).
        observability: rotation-axis coverage of the motions.

    Everything but X, setup, method and iterations is computed on first access: a caller who
    wants only X pays for nothing else.
    """

    __slots__ = ("_core", "_cache", "setup", "method", "iterations", "n_poses")

    _LAZY = ("X", "motion_pairs", "residuals", "trace", "singular_values", "observability")

    def __init__(
        self,
        X: np.ndarray,
        setup: Optional[str],
        method: str,
        iterations: Optional[int],
        n_poses: Optional[int],
        motion_pairs: np.ndarray,
        residuals: Residuals,
        trace: Optional[np.ndarray],
        singular_values: Optional[np.ndarray],
        observability: Observability,
    ) -> None:
        self._core = None
        self._cache = {
            "X": X,
            "motion_pairs": motion_pairs,
            "residuals": residuals,
            "trace": trace,
            "singular_values": singular_values,
            "observability": observability,
        }
        self.setup = setup
        self.method = method
        self.iterations = iterations
        self.n_poses = n_poses

    @classmethod
    def _from_core(cls, core: Any, setup: Optional[str], n_poses: Optional[int]) -> "Calibration":
        self = object.__new__(cls)
        self._core = core
        self._cache = {}
        self.setup = setup
        self.method = core.method
        self.iterations = core.iterations
        self.n_poses = n_poses
        return self

    def _lazy(self, name: str) -> Any:
        cache = self._cache
        if name not in cache:
            core = self._core
            if name == "residuals":
                cache[name] = Residuals(*core.residuals())
            elif name == "observability":
                cache[name] = Observability(*core.observability())
            else:
                cache[name] = getattr(core, name if name != "X" else "x")()
        return cache[name]

    @property
    def X(self) -> np.ndarray:
        x = self._cache.get("X")
        return x if x is not None else self._lazy("X")

    @property
    def motion_pairs(self) -> np.ndarray:
        return self._lazy("motion_pairs")

    @property
    def residuals(self) -> Residuals:
        return self._lazy("residuals")

    @property
    def trace(self) -> Optional[np.ndarray]:
        return self._lazy("trace")

    @property
    def singular_values(self) -> Optional[np.ndarray]:
        return self._lazy("singular_values")

    @property
    def observability(self) -> Observability:
        return self._lazy("observability")

    @property
    def n_motions(self) -> int:
        """Number of relative motions used."""
        return int(self.motion_pairs.shape[0])

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation of X."""
        return self.X[:3, :3]

    @property
    def translation(self) -> np.ndarray:
        """(3,) translation of X in metres."""
        return self.X[:3, 3]

    @property
    def translation_mm(self) -> np.ndarray:
        """(3,) translation of X in millimetres."""
        return self.X[:3, 3] * 1000.0

    @property
    def quaternion_wxyz(self) -> np.ndarray:
        """Rotation of X as a Hamilton unit quaternion, order (w, x, y, z), w >= 0."""
        return np.array(_core.rotation_to_quaternion_wxyz(np.ascontiguousarray(self.X[:3, :3])))

    @property
    def quaternion_xyzw(self) -> np.ndarray:
        """Rotation of X as a Hamilton unit quaternion, order (x, y, z, w) (ROS, SciPy), w >= 0."""
        w, x, y, z = self.quaternion_wxyz
        return np.array([x, y, z, w])

    def to_dict(self) -> Dict[str, Any]:
        """A JSON-ready dict; `Calibration.from_dict` restores it exactly."""
        def listed(a: Optional[np.ndarray]) -> Optional[list]:
            return None if a is None else a.tolist()

        return {
            "format": FORMAT,
            "X": self.X.tolist(),
            "setup": self.setup,
            "method": self.method,
            "iterations": self.iterations,
            "n_poses": self.n_poses,
            "n_motions": self.n_motions,
            "translation_mm": self.translation_mm.tolist(),
            "quaternion_wxyz": self.quaternion_wxyz.tolist(),
            "motion_pairs": self.motion_pairs.tolist(),
            "residuals": {
                "rotation_deg": self.residuals.rotation_deg.tolist(),
                "translation_mm": self.residuals.translation_mm.tolist(),
                "summary": self.residuals.summary(),
            },
            "trace": listed(self.trace),
            "singular_values": listed(self.singular_values),
            "observability": self.observability.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> "Calibration":
        """Inverse of `to_dict` (derived entries such as `translation_mm` are recomputed, not read)."""
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            got = d.get("format") if isinstance(d, dict) else type(d).__name__
            raise InvalidInputError(f"format: expected {FORMAT!r}, got {got!r}")

        def arr(v: Any, dtype: Any = np.float64, empty_shape: Tuple[int, ...] = (0,)) -> np.ndarray:
            a = np.asarray(v, dtype=dtype)
            return a.reshape(empty_shape) if a.size == 0 else a

        try:
            res = d["residuals"]
            obs = d["observability"]
            return cls(
                X=arr(d["X"]),
                setup=d["setup"],
                method=d["method"],
                iterations=d["iterations"],
                n_poses=d["n_poses"],
                motion_pairs=arr(d["motion_pairs"], np.int64, (0, 2)),
                residuals=Residuals(arr(res["rotation_deg"]), arr(res["translation_mm"])),
                trace=None if d["trace"] is None else arr(d["trace"], empty_shape=(0, 4, 4)),
                singular_values=None if d["singular_values"] is None else arr(d["singular_values"]),
                observability=Observability(obs["rotating_motions"], obs["axis_spread_deg"], obs["dominant_axis"]),
            )
        except KeyError as exc:
            raise InvalidInputError(f"calibration dict: missing key {exc}; was it written by Calibration.to_dict?") \
                from None

    def to_json(self, **kwargs: Any) -> str:
        """JSON text of `to_dict` (floats written with round-trip precision)."""
        return json.dumps(self.to_dict(), **kwargs)

    @classmethod
    def from_json(cls, text: str) -> "Calibration":
        """Inverse of `to_json`."""
        return cls.from_dict(json.loads(text))

    def __repr__(self) -> str:
        t = self.translation_mm
        what = {"eye_in_hand": "flange_T_camera", "eye_to_hand": "base_T_camera"}.get(self.setup or "", "X")
        return (
            f"Calibration({what}: t_mm=({t[0]:.3f}, {t[1]:.3f}, {t[2]:.3f}), method={self.method!r}, "
            f"setup={self.setup!r}, motions={self.n_motions}, iterations={self.iterations}, {self.residuals!r})"
        )


def calibrate(
    robot_poses: Any,
    camera_poses: Any,
    *,
    setup: str = "eye_in_hand",
    method: str = "daniilidis",
    pairs: str = "all",
    x0: Any = None,
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    rotation_tolerance: float = 1e-2,
    keep_trace: bool = True,
) -> Calibration:
    """Hand-eye calibration from absolute poses.

    Args:
        robot_poses: (N, 4, 4) base_T_flange, metres (the robot's forward kinematics).
        camera_poses: (N, 4, 4) camera_T_target, metres (the target's pose seen by the camera,
            e.g. from solvePnP: OpenCV's rvec/tvec is camera_T_target).
        setup: "eye_in_hand" (camera on the flange; X = flange_T_camera) or "eye_to_hand"
            (camera fixed, target on the flange; X = base_T_camera). Never invert inputs by hand.
        method: one of `handeye.METHODS` ("daniilidis", "zhang", "zhang_closed_form").
        pairs: "all" (every i < j, N(N-1)/2 motions) or "consecutive" (i, i+1).
        x0: (4, 4) previous X to warm-start iterative methods (re-calibration).
        max_iterations, tolerance: iteration cap and stopping rule (change of X's unit dual
            quaternion) of iterative methods.
        rotation_tolerance: rotation blocks with |R^T R - I|_F up to this are projected onto
            SO(3); larger deviations raise InvalidInputError.
        keep_trace: keep X after every iteration in `Calibration.trace`.

    Raises:
        InvalidInputError: bad shapes, NaN/Inf, non-rotations, unknown options.
        DegenerateMotionError: the motions cannot determine X (says which part and what to record).
        ConvergenceError: an iterative method hit `max_iterations`.
    """
    robot = _as_float_array(robot_poses, "robot_poses")
    camera = _as_float_array(camera_poses, "camera_poses")
    xs = None if x0 is None else _as_float_array(x0, "x0")
    core = _core.calibrate(robot, camera, setup, method, pairs, xs, max_iterations, tolerance,
                           rotation_tolerance, keep_trace)
    return Calibration._from_core(core, setup, robot.shape[0])


def solve_axxb(
    A: Any,
    B: Any,
    *,
    method: str = "daniilidis",
    x0: Any = None,
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    rotation_tolerance: float = 1e-2,
    keep_trace: bool = True,
) -> Calibration:
    """Solve A[k] @ X = X @ B[k] for relative motions A, B of shape (M, 4, 4), metres.

    Same methods, options and errors as `calibrate`; the result has `setup=None`.
    """
    a = _as_float_array(A, "A")
    b = _as_float_array(B, "B")
    xs = None if x0 is None else _as_float_array(x0, "x0")
    core = _core.solve_axxb(a, b, method, xs, max_iterations, tolerance, rotation_tolerance, keep_trace)
    return Calibration._from_core(core, None, None)


def transform_difference(a: Any, b: Any) -> Tuple[float, float]:
    """(rotation angle in degrees, translation distance in mm) between two 4x4 rigid transforms."""
    return _core.transform_difference(_as_float_array(a, "a"), _as_float_array(b, "b"))


def method_descriptions() -> Dict[str, str]:
    """Every method's name and one line with its reference."""
    return {name: text for name, text, _ in _core.methods()}
