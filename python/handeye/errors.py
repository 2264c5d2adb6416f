"""Exceptions raised by handeye. Every message names the argument, the index and what to do."""

from __future__ import annotations

from typing import Optional


class HandEyeError(Exception):
    """Base class of every error handeye raises on purpose."""

    argument: Optional[str] = None
    index: Optional[int] = None


class InvalidInputError(HandEyeError, ValueError):
    """An input is malformed: wrong shape, NaN or Inf, not a rotation, unknown option, bad file."""


class DegenerateMotionError(HandEyeError):
    """The data cannot determine X (too few motions, parallel rotation axes, pure translations)."""


class ConvergenceError(HandEyeError):
    """An iterative method hit its iteration cap without meeting its stopping rule."""


class InternalError(HandEyeError, RuntimeError):
    """A failure inside handeye that no input should cause (a solver returning a non-finite X or Y,
    a linear-algebra routine that did not converge): a bug, not a verdict on the data. Neither an
    InvalidInputError nor a DegenerateMotionError, so that no caller mistakes it for one; please
    report it with the input that caused it."""


class WeakDataWarning(UserWarning):
    """The data determine X, but weakly or suspiciously (narrow rotation axes, small rotations,
    rejected poses, residuals beyond the stated noise); the message says what to record next.
    `Calibration.diagnostics` lists every finding."""


class ConvergenceWarning(UserWarning):
    """An iterative refinement stopped at its iteration cap before meeting its stopping rule: the
    answer is returned but may be short of its optimum (`Calibration.refinement["converged"]` is
    False); the message says what to change."""


class PoseFileError(InvalidInputError):
    """A pose file is malformed; the message names the file and, where it can, the line or key."""

    def __init__(self, path: str, where: str, problem: str, remedy: str = "") -> None:
        text = f"{path}: {where}: {problem}" if where else f"{path}: {problem}"
        if remedy:
            text += f"; {remedy}"
        super().__init__(text)
        self.path = path
        self.where = where


__all__ = [
    "HandEyeError",
    "InvalidInputError",
    "DegenerateMotionError",
    "ConvergenceError",
    "InternalError",
    "PoseFileError",
    "WeakDataWarning",
    "ConvergenceWarning",
]
