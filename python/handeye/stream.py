"""Live calibration: `Calibrator` takes pose pairs as they arrive (docs/streaming.md).

>>> cal = handeye.Calibrator(setup="eye_in_hand")                      # doctest: +SKIP
>>> u = cal.add(base_T_flange, camera_T_target)                        # doctest: +SKIP
>>> u.ready, u.X, u.sigma_rotation_deg, u.message                      # doctest: +SKIP
>>> cal.check(new_robot, new_camera).moved                             # doctest: +SKIP

The numbers are the Rust core's (crates/handeye/src/stream.rs); this module keeps the history of
updates and drift checks (for the report) and gives the results as dataclasses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, List, Optional, Tuple

import numpy as np

from . import _core
from .api import Calibration
from .errors import InvalidInputError

#: The keyword arguments of `calibrate` that a Calibrator passes on to its full runs.
CALIBRATE_OPTIONS = ("method", "inner_method", "robust", "pairs", "max_iterations", "tolerance",
                     "rotation_tolerance", "refine", "check")


@dataclass(frozen=True)
class Update:
    """What `Calibrator.add` says after each accepted pose."""

    index: int  #: index of the pose among those accepted (since the start or the last restart)
    n_poses: int  #: poses accepted so far
    ready: bool  #: X is determined to the Calibrator's ready_sigma_deg_mm (1 sigma, worst direction)
    X: Optional[np.ndarray]  #: (4, 4) the current estimate of X; None before it is ready
    sigma_rotation_deg: Optional[np.ndarray]  #: (3,) 1 sigma of X's rotation per axis; None without estimate
    sigma_translation_mm: Optional[np.ndarray]  #: (3,) 1 sigma of X's translation per axis
    outlier: bool  #: this pose disagrees with the rest (left out of the estimate)
    message: str  #: what to record next when not ready; how well X is determined when ready
    statistic: Optional[float] = None  #: this pose's drift statistic against the estimate before it
    threshold: Optional[float] = None  #: the statistic's threshold at the false-alarm rate
    full_run: bool = False  #: whether the full pipeline ran on this pose
    stamp: Optional[float] = None  #: the stamp given with the pose

    @classmethod
    def _of(cls, d: dict) -> "Update":
        d = dict(d)
        if not d["ready"]:
            d["X"] = None
        return cls(**d)


@dataclass(frozen=True)
class DriftCheck:
    """What `Calibrator.check` says about one new pose or a short run of them."""

    moved: bool  #: the poses disagree with X beyond the noise (a moved camera, or a bad robot pose)
    rotation_deg: float  #: size of the change of X the poses suggest: rotation ...
    translation_mm: float  #: ... and translation
    statistic: float  #: the likelihood-ratio statistic for a change of X (6 degrees of freedom)
    threshold: float  #: its threshold at the false-alarm rate
    n_poses: int  #: poses tested
    X_moved: np.ndarray  #: (4, 4) the X the poses suggest (a warm start for restart)
    after: int = 0  #: how many updates the Calibrator had made when the check ran (for plots)


class Calibrator:
    """A calibrator fed one pose pair at a time (docs/streaming.md).

    Args:
        setup: "eye_in_hand" or "eye_to_hand".
        ready_sigma_deg_mm: X counts as determined (`Update.ready`) when one sigma of its least
            determined rotation and translation is at most this (deg, mm).
        false_alarm: false-alarm probability of one drift check (`check`).
        outlier_probability: a new pose is flagged as an outlier (and left out of the estimate until
            the next full run) when it is this unlikely under the estimate.
        **options: the options of `handeye.calibrate` (method, inner_method, robust, pairs,
            max_iterations, tolerance, rotation_tolerance, refine, check); `result()` returns exactly what
            `calibrate` returns with them on the poses accepted.

    Between runs of the full pipeline (on every pose up to 30, then each time the count has doubled),
    each pose is folded into the estimate in O(1); `result()` runs the full pipeline.
    """

    def __init__(self, *, setup: str, ready_sigma_deg_mm: Tuple[float, float] = (0.1, 1.0),
                 false_alarm: float = 0.01, outlier_probability: float = 1e-3, **options: Any) -> None:
        unknown = sorted(set(options) - set(CALIBRATE_OPTIONS))
        if unknown:
            raise InvalidInputError(f"Calibrator: unknown option {', '.join(map(repr, unknown))}; the options are "
                                    f"setup, ready_sigma_deg_mm, false_alarm, outlier_probability and calibrate's "
                                    f"{', '.join(CALIBRATE_OPTIONS)}")
        try:
            ready = tuple(float(v) for v in ready_sigma_deg_mm)
        except (TypeError, ValueError):
            ready = ()
        if len(ready) != 2:
            raise InvalidInputError(f"ready_sigma_deg_mm: expected (degrees, millimetres), got {ready_sigma_deg_mm!r}")
        self._core = _core.Calibrator(setup=setup, ready_sigma_deg_mm=ready, false_alarm=float(false_alarm),
                                      outlier_probability=float(outlier_probability), **options)
        self._options = dict(options)
        self.history: List[Update] = []  #: every Update, across restarts
        self.checks: List[DriftCheck] = []  #: every DriftCheck, with `after` = len(history) at the time
        self.restarts: List[int] = []  #: len(history) at each restart

    def add(self, base_T_flange: Any, camera_T_target: Any, stamp: Optional[float] = None) -> Update:
        """Offers one pose pair ((4, 4) each, metres). Refused poses (NaN, not a rotation, a unit
        mix-up, data contradicting the setup) raise InvalidInputError naming the index among the
        poses offered, and leave the calibrator as it was."""
        update = Update._of(self._core.add(base_T_flange, camera_T_target, stamp))
        self.history.append(update)
        return update

    def result(self) -> Calibration:
        """What `handeye.calibrate` returns on every pose accepted (since the last restart), with
        this calibrator's options."""
        return self._core.result()

    def check(self, base_T_flange: Any, camera_T_target: Any) -> DriftCheck:
        """Tests one new pose ((4, 4) arrays) or a short run ((K, 4, 4)) against X, its covariance
        and the pose noise, without adding them. Raises DegenerateMotionError before there is an
        estimate."""
        check = DriftCheck(**self._core.check(base_T_flange, camera_T_target), after=len(self.history))
        self.checks.append(check)
        return check

    def restart(self, x0: Any = None, *, keep_target: bool = True) -> None:
        """Forgets every pose and re-calibrates from the next ones, warm-started from x0 (default:
        the current X). keep_target: the target did not move (only the camera), so its pose and
        covariance carry over and one or two new poses determine X again."""
        self._core.restart(x0, keep_target)
        self.restarts.append(len(self.history))

    def status(self) -> Update:
        """The state now, as the last add reported it."""
        return Update._of(self._core.status())

    def model(self) -> Any:
        """The current X, Y, covariance and noise model (handeye._core.PoseModel), or None."""
        return self._core.model()

    def suggest_poses(self, candidates: Any, *, k: int = 1, **visibility: Any) -> Any:
        """The next poses to record from the live estimate: `handeye.suggest_poses` without
        recalibrating (visibility: intrinsics, image_size, board, max_view_angle_deg). Before the
        calibrator has an estimate, the rotation-axis spread of the poses so far
        (`handeye.plan.spread_suggestion`); InvalidInputError before any pose."""
        from .plan import plan_from_model, spread_suggestion, visibility_asked

        model = self._core.model()
        if model is None:
            if self.n_poses == 0:
                raise InvalidInputError(f"Calibrator.suggest_poses: no pose yet ({self.status().message})")
            # Before X is determined: spread the rotation axes of the poses so far.
            return spread_suggestion(self.robot_poses, candidates, k=k, setup=self.setup,
                                     reason=f"no estimate yet: {self.status().message}",
                                     visibility_asked=visibility_asked(**visibility))
        return plan_from_model(model, self.robot_poses, candidates, k=k, recorded_camera_poses=self.camera_poses,
                               **visibility)

    @property
    def n_poses(self) -> int:
        """Poses accepted since the start or the last restart."""
        return self._core.n_poses

    @property
    def refused(self) -> int:
        """Poses refused since the start or the last restart."""
        return self._core.refused

    @property
    def ready(self) -> bool:
        return self.status().ready

    @property
    def X(self) -> Optional[np.ndarray]:
        """The current estimate of X once ready, else None."""
        return self.status().X

    @property
    def setup(self) -> str:
        return self._core.setup

    @property
    def robot_poses(self) -> np.ndarray:
        """(N, 4, 4) base_T_flange accepted since the start or the last restart."""
        return self._core.robot_poses

    @property
    def camera_poses(self) -> np.ndarray:
        """(N, 4, 4) camera_T_target accepted since the start or the last restart."""
        return self._core.camera_poses

    @property
    def flagged(self) -> np.ndarray:
        """(N,) bool: the accepted poses flagged as disagreeing with the rest."""
        return np.array(self._core.flagged, dtype=bool)

    @property
    def settings(self) -> dict:
        """ready_sigma_deg_mm, false_alarm, outlier_probability, and the calibrate options given."""
        return {**self._core.settings(), **self._options}

    def __repr__(self) -> str:
        s = self.status()
        return (f"Calibrator(setup={self.setup!r}, n_poses={self.n_poses}, ready={s.ready}, "
                f"refused={self.refused})")


__all__ = ["Calibrator", "Update", "DriftCheck", "CALIBRATE_OPTIONS"]
