"""OpenCV-compatible entry points, for code ported from ``cv2.calibrateHandEye`` and
``cv2.calibrateRobotWorldHandEye``.

>>> import handeye.opencv as hcv
>>> R_cam2gripper, t_cam2gripper = hcv.calibrate_hand_eye(
...     R_gripper2base, t_gripper2base, R_target2cam, t_target2cam,
...     method=hcv.CALIB_HAND_EYE_DANIILIDIS)                                   # doctest: +SKIP

The functions take OpenCV's arguments in OpenCV's forms and return what OpenCV returns; they do
not import OpenCV (it stays optional). OpenCV writes ``X2Y`` for the transform mapping points from
frame X to frame Y, i.e. handeye's ``Y_T_X`` (docs/conventions.md, "OpenCV names").

Accepted argument forms, as in OpenCV: each ``R_*`` argument is a sequence (list, tuple or numpy
array whose first axis indexes the poses) of 3x3 rotation matrices or of rotation vectors
(Rodrigues / axis-angle, shape ``(3,)``, ``(3, 1)`` or ``(1, 3)``); each ``t_*`` argument is a
sequence of translations of shape ``(3,)``, ``(3, 1)`` or ``(1, 3)``. Any real dtype (float32,
float64, integers) is accepted; everything is computed in float64. Malformed input raises
:class:`handeye.InvalidInputError` naming the OpenCV argument and index (e.g. ``R_target2cam[3]``).
"""

from __future__ import annotations

import numbers
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core
from .api import METHODS, calibrate, solve_axxb
from .errors import HandEyeError, InvalidInputError

#: ``cv::HandEyeCalibrationMethod`` values (OpenCV's ``calib3d`` / ``calib`` module).
CALIB_HAND_EYE_TSAI = 0
CALIB_HAND_EYE_PARK = 1
CALIB_HAND_EYE_HORAUD = 2
CALIB_HAND_EYE_ANDREFF = 3
CALIB_HAND_EYE_DANIILIDIS = 4

#: ``cv::RobotWorldHandEyeCalibrationMethod`` values.
CALIB_ROBOT_WORLD_HAND_EYE_SHAH = 0
CALIB_ROBOT_WORLD_HAND_EYE_LI = 1

#: OpenCV hand-eye method constant -> handeye method name.
HAND_EYE_METHODS: Dict[int, str] = {
    CALIB_HAND_EYE_TSAI: "tsai_lenz",
    CALIB_HAND_EYE_PARK: "park_martin",
    CALIB_HAND_EYE_HORAUD: "horaud_dornaika",
    CALIB_HAND_EYE_ANDREFF: "andreff",
    CALIB_HAND_EYE_DANIILIDIS: "daniilidis",
}

#: OpenCV robot-world/hand-eye method constant -> handeye method name.
ROBOT_WORLD_HAND_EYE_METHODS: Dict[int, str] = {
    CALIB_ROBOT_WORLD_HAND_EYE_SHAH: "shah",
    CALIB_ROBOT_WORLD_HAND_EYE_LI: "li",
}

_OPENCV_HAND_EYE_NAMES = {
    CALIB_HAND_EYE_TSAI: "CALIB_HAND_EYE_TSAI",
    CALIB_HAND_EYE_PARK: "CALIB_HAND_EYE_PARK",
    CALIB_HAND_EYE_HORAUD: "CALIB_HAND_EYE_HORAUD",
    CALIB_HAND_EYE_ANDREFF: "CALIB_HAND_EYE_ANDREFF",
    CALIB_HAND_EYE_DANIILIDIS: "CALIB_HAND_EYE_DANIILIDIS",
}
_OPENCV_ROBOT_WORLD_NAMES = {
    CALIB_ROBOT_WORLD_HAND_EYE_SHAH: "CALIB_ROBOT_WORLD_HAND_EYE_SHAH",
    CALIB_ROBOT_WORLD_HAND_EYE_LI: "CALIB_ROBOT_WORLD_HAND_EYE_LI",
}

_VECTOR_SHAPES = ((3,), (3, 1), (1, 3))

Method = Union[int, str]


# --- argument conversion ------------------------------------------------------------------------

def _error(argument: str, index: Optional[int], problem: str) -> InvalidInputError:
    where = argument if index is None else f"{argument}[{index}]"
    exc = InvalidInputError(f"{where}: {problem}")
    exc.argument = argument
    exc.index = index
    return exc


def _elements(values: Any, argument: str) -> list:
    """The entries of an OpenCV 'array of arrays': a list/tuple, or an array's first axis."""
    if isinstance(values, np.ndarray):
        if values.ndim < 2:
            raise _error(argument, None, f"expected a sequence of arrays (one per pose), got an array of shape "
                                         f"{values.shape}")
        return list(values)
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
        raise _error(argument, None, f"expected a list, tuple or array of per-pose arrays, got "
                                     f"{type(values).__name__}")
    return list(values)


def _as_real_array(value: Any, argument: str, index: int) -> np.ndarray:
    try:
        array = np.asarray(value)
    except Exception as exc:  # ragged nested lists and the like
        raise _error(argument, index, f"not an array of numbers ({exc})") from None
    real = np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)
    if array.dtype == np.bool_ or not real:
        raise _error(argument, index, f"expected real numbers, got dtype {array.dtype}")
    array = array.astype(np.float64)
    if not np.all(np.isfinite(array)):
        raise _error(argument, index, "contains NaN or infinity; pass finite values")
    return array


def _rotations(values: Any, argument: str) -> np.ndarray:
    """(N, 3, 3) rotation matrices from 3x3 matrices or Rodrigues vectors."""
    out = []
    for index, value in enumerate(_elements(values, argument)):
        array = _as_real_array(value, argument, index)
        if array.shape == (3, 3):
            out.append(array)
        elif array.shape in _VECTOR_SHAPES:
            out.append(np.asarray(_core.rotation_vector_to_matrix(array.ravel().tolist(), f"{argument}[{index}]"),
                                  dtype=np.float64))
        else:
            raise _error(argument, index, f"expected a 3x3 rotation matrix or a rotation vector of shape (3,), "
                                          f"(3, 1) or (1, 3), got shape {array.shape}")
    return np.array(out, dtype=np.float64).reshape(len(out), 3, 3)


def _translations(values: Any, argument: str) -> np.ndarray:
    """(N, 3) translations from vectors of shape (3,), (3, 1) or (1, 3)."""
    out = []
    for index, value in enumerate(_elements(values, argument)):
        array = _as_real_array(value, argument, index)
        if array.shape not in _VECTOR_SHAPES:
            raise _error(argument, index, f"expected a translation of shape (3,), (3, 1) or (1, 3), got shape "
                                          f"{array.shape}")
        out.append(array.ravel())
    return np.array(out, dtype=np.float64).reshape(len(out), 3)


def _transforms(rotations: np.ndarray, translations: np.ndarray) -> np.ndarray:
    n = rotations.shape[0]
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = rotations
    poses[:, :3, 3] = translations
    return poses


def _inverse(poses: np.ndarray) -> np.ndarray:
    out = np.tile(np.eye(4), (poses.shape[0], 1, 1))
    rt = np.transpose(poses[:, :3, :3], (0, 2, 1))
    out[:, :3, :3] = rt
    out[:, :3, 3] = -np.einsum("nij,nj->ni", rt, poses[:, :3, 3])
    return out


def _same_lengths(arrays: Dict[str, np.ndarray]) -> None:
    names = list(arrays)
    first = names[0]
    for name in names[1:]:
        if arrays[name].shape[0] != arrays[first].shape[0]:
            raise _error(name, None, f"has {arrays[name].shape[0]} entries but {first} has "
                                     f"{arrays[first].shape[0]}; pass one entry per pose in every argument")


def _method(method: Method, table: Dict[int, str], constants: Dict[int, str], allowed: Sequence[str]) -> str:
    if isinstance(method, str):
        if method in allowed:
            return method
    elif isinstance(method, numbers.Integral) and not isinstance(method, bool):
        if int(method) in table:
            return table[int(method)]
    valid = ", ".join(f"{name}={value}" for value, name in constants.items())
    raise _error("method", None, f"unknown method {method!r}; use one of {valid}, or a handeye method name "
                                 f"({', '.join(allowed)})")


def _calibrate(robot_poses: np.ndarray, camera_poses: np.ndarray, method: str, names: Dict[str, str],
               reverse: bool = False):
    """handeye.calibrate (eye-in-hand, all pairs), with errors renamed to the OpenCV arguments.

    ``reverse``: hand the poses over in reverse order. handeye forms the motion of pair ``i < j``
    from pose i to pose j (``A = inv(g_i) g_j``, ``B = c_i inv(c_j)``); OpenCV forms it from pose j
    to pose i (``Hgij = inv(g_j) g_i``, ``Hcij = c_j inv(c_i)``). With the order reversed handeye
    forms exactly OpenCV's motions. On exact data the direction does not matter; on noisy data it
    changes the least-squares translation step of the rotation-first methods (by a few tenths of
    a millimetre with 10 poses and 2 mm noise, more with fewer poses), so reversing makes them
    give OpenCV's answer.
    """
    n = robot_poses.shape[0]
    if reverse:
        robot_poses, camera_poses = robot_poses[::-1].copy(), camera_poses[::-1].copy()
    try:
        return calibrate(robot_poses, camera_poses, setup="eye_in_hand", method=method, pairs="all")
    except HandEyeError as exc:
        argument = getattr(exc, "argument", None)
        if argument in names:
            index = getattr(exc, "index", None)
            text = str(exc)
            where = argument if index is None else f"{argument}[{index}]"
            if index is not None and reverse:
                index = n - 1 - index
            new_where = names[argument] if index is None else f"{names[argument]}[{index}]"
            if text.startswith(where):
                text = new_where + text[len(where):]
            else:
                text = f"{new_where}: {text}"
            renamed = type(exc)(text)
            renamed.argument = names[argument]
            renamed.index = index
            raise renamed from None
        raise


def _split(transform: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    rotation = np.ascontiguousarray(transform[:3, :3], dtype=np.float64)
    translation = np.ascontiguousarray(transform[:3, 3], dtype=np.float64).reshape(3, 1)
    return rotation, translation


# --- the OpenCV functions -----------------------------------------------------------------------

def calibrate_hand_eye(R_gripper2base: Any, t_gripper2base: Any, R_target2cam: Any, t_target2cam: Any,
                       method: Method = CALIB_HAND_EYE_TSAI) -> Tuple[np.ndarray, np.ndarray]:
    """``cv2.calibrateHandEye`` with handeye's solvers: returns ``(R_cam2gripper, t_cam2gripper)``,
    a (3, 3) and a (3, 1) float64 array.

    Arguments as in OpenCV: ``R_gripper2base[i], t_gripper2base[i]`` is the robot pose
    (``base_T_flange``, forward kinematics), ``R_target2cam[i], t_target2cam[i]`` the target pose
    seen by the camera (``camera_T_target``, e.g. solvePnP's rvec/tvec). Rotations are 3x3 matrices
    or rotation vectors; see the module documentation for every accepted form.

    ``method``: an OpenCV constant (``CALIB_HAND_EYE_TSAI`` -> ``"tsai_lenz"``, ``PARK`` ->
    ``"park_martin"``, ``HORAUD`` -> ``"horaud_dornaika"``, ``ANDREFF`` -> ``"andreff"``,
    ``DANIILIDIS`` -> ``"daniilidis"``) or any name in ``handeye.METHODS``. Like OpenCV, every pair of
    poses forms a motion (``pairs="all"``).

    Eye-to-hand (camera fixed, target on the flange) works as it does with OpenCV: pass the inverse
    robot poses (``base2gripper``) as ``R_gripper2base, t_gripper2base`` and the result is
    ``cam2base`` (``base_T_camera``); nothing else changes. (``handeye.calibrate(...,
    setup="eye_to_hand")`` does the same from the uninverted robot poses.)

    The motions are formed as OpenCV forms them (from pose j to pose i for every pair i < j, the
    reverse of ``handeye.calibrate``'s direction), so that on noisy data the least-squares
    translation of ``tsai_lenz``, ``park_martin`` and ``horaud_dornaika`` is OpenCV's too; on exact
    data the direction makes no difference. The result can therefore differ from
    ``handeye.calibrate(..., setup="eye_in_hand", method=...)`` by about the noise level.

    Differences from OpenCV: malformed input raises :class:`handeye.InvalidInputError` (naming the
    argument and index) and data that cannot determine the result raises
    :class:`handeye.DegenerateMotionError`, where OpenCV raises ``cv2.error`` or returns an
    arbitrary matrix; poses that fit OpenCV's convention (eye-in-hand by its definition, with the
    inverted robot poses for eye-to-hand as above) far worse than an inverted reading, or
    translations in different units, raise :class:`handeye.InvalidInputError` naming the fix,
    where OpenCV answers silently (the checks of ``handeye.calibrate``). ``"andreff"`` solves the
    same joint Kronecker system as OpenCV's, but weighs its rotation and translation rows each by
    its own residual noise (OpenCV: by the caller's length unit) and refits the translation with
    the projected rotation, so on noisy data it differs slightly from OpenCV's Andreff (identical
    on exact data; within 10% of it or better on every rig of benchmarks/classical_parity.py, see
    docs/methods.md and docs/results.md). OpenCV (since 4.10, PR #24897) leaves out of its
    Tsai-Lenz solution every motion that rotates by less than about 17.3 or more than about 116.4
    degrees; to give OpenCV's answer this function does the same for ``CALIB_HAND_EYE_TSAI``
    (``handeye.calibrate(..., method="tsai_lenz")`` uses every motion). When fewer than two motions
    survive, OpenCV logs an error and returns an arbitrary matrix; this function then uses all of
    them. Park-Martin, Horaud and Daniilidis give OpenCV's answer on noisy data too.
    """
    name = _method(method, HAND_EYE_METHODS, _OPENCV_HAND_EYE_NAMES, METHODS)
    r_g = _rotations(R_gripper2base, "R_gripper2base")
    t_g = _translations(t_gripper2base, "t_gripper2base")
    r_c = _rotations(R_target2cam, "R_target2cam")
    t_c = _translations(t_target2cam, "t_target2cam")
    _same_lengths({"R_gripper2base": r_g, "t_gripper2base": t_g, "R_target2cam": r_c, "t_target2cam": t_c})
    robot_poses = _transforms(r_g, t_g)  # base_T_flange
    camera_poses = _transforms(r_c, t_c)  # camera_T_target
    cal = _calibrate(robot_poses, camera_poses, name,
                     {"robot_poses": "R_gripper2base", "camera_poses": "R_target2cam"}, reverse=True)
    if name == "tsai_lenz":
        cal = _tsai_on_opencvs_motions(robot_poses, camera_poses) or cal
    return _split(np.asarray(cal.X, dtype=np.float64))  # X = flange_T_camera = cam2gripper


# OpenCV (4.10+, PR #24897) keeps a Tsai-Lenz motion only if sin(theta/2) of both its robot and its
# camera rotation lies in this range (inferred from its outputs and reproduced on 2000 of 2000
# trials in benchmarks/accuracy_vs_opencv.py).
_OPENCV_TSAI_KEEP = (0.15, 0.85)


def _tsai_on_opencvs_motions(robot_poses: np.ndarray, camera_poses: np.ndarray):
    """handeye's tsai_lenz on the motions OpenCV's TSAI keeps (its direction, its filter), so that the
    port gives OpenCV's answer; None (use all motions) when fewer than two survive, where OpenCV
    itself logs an error and returns an arbitrary matrix."""
    n = robot_poses.shape[0]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    a = np.array([np.linalg.inv(robot_poses[j]) @ robot_poses[i] for i, j in pairs])  # OpenCV's Hgij
    b = np.array([camera_poses[j] @ np.linalg.inv(camera_poses[i]) for i, j in pairs])  # OpenCV's Hcij

    def sin_half(m: np.ndarray) -> np.ndarray:
        c = np.clip((np.trace(m[:, :3, :3], axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        return np.sqrt((1.0 - c) / 2.0)

    s = np.stack([sin_half(a), sin_half(b)])
    keep = (s.min(axis=0) >= _OPENCV_TSAI_KEEP[0]) & (s.max(axis=0) <= _OPENCV_TSAI_KEEP[1])
    if keep.sum() < 2:
        return None
    try:
        return solve_axxb(a[keep], b[keep], method="tsai_lenz")
    except HandEyeError:
        return None


def calibrate_robot_world_hand_eye(R_world2cam: Any, t_world2cam: Any, R_base2gripper: Any, t_base2gripper: Any,
                                   method: Method = CALIB_ROBOT_WORLD_HAND_EYE_SHAH
                                   ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``cv2.calibrateRobotWorldHandEye`` with handeye's solvers: returns ``(R_base2world,
    t_base2world, R_gripper2cam, t_gripper2cam)``, (3, 3) and (3, 1) float64 arrays.

    Arguments as in OpenCV: ``R_world2cam[i], t_world2cam[i]`` is the world (calibration target)
    seen by the camera (``camera_T_target``), ``R_base2gripper[i], t_base2gripper[i]`` the inverse
    of the robot pose (``flange_T_base``). Rotations are 3x3 matrices or rotation vectors; see the
    module documentation for every accepted form.

    ``method``: ``CALIB_ROBOT_WORLD_HAND_EYE_SHAH`` (``"shah"``) or ``CALIB_ROBOT_WORLD_HAND_EYE_LI``
    (``"li"``), or those names.

    OpenCV solves ``world2cam[i] base2world = gripper2cam base2gripper[i]``. In handeye's names
    (eye-in-hand) that is ``base_T_flange[i] X camera_T_target[i] = Y`` with ``X = flange_T_camera =
    inv(gripper2cam)`` and ``Y = base_T_target = inv(base2world)``, which is what
    ``handeye.calibrate(base_T_flange, camera_T_target, setup="eye_in_hand", method=...)`` solves;
    handeye gives its solvers the equation in OpenCV's orientation, so the answers are OpenCV's on
    noisy data too.

    For a fixed camera and the target on the flange, pass the robot poses ``gripper2base`` as
    ``R_base2gripper, t_base2gripper``, as with OpenCV: the results are then ``target_T_flange``
    (as "base2world") and ``camera_T_base`` (as "gripper2cam").

    Malformed input raises :class:`handeye.InvalidInputError` naming the argument and index; data
    that cannot determine the result raises :class:`handeye.DegenerateMotionError`.
    """
    name = _method(method, ROBOT_WORLD_HAND_EYE_METHODS, _OPENCV_ROBOT_WORLD_NAMES, ("shah", "li"))
    r_w = _rotations(R_world2cam, "R_world2cam")
    t_w = _translations(t_world2cam, "t_world2cam")
    r_b = _rotations(R_base2gripper, "R_base2gripper")
    t_b = _translations(t_base2gripper, "t_base2gripper")
    _same_lengths({"R_world2cam": r_w, "t_world2cam": t_w, "R_base2gripper": r_b, "t_base2gripper": t_b})
    camera_t_target = _transforms(r_w, t_w)  # world2cam
    base_t_flange = _inverse(_transforms(r_b, t_b))  # inv(base2gripper)
    cal = _calibrate(base_t_flange, camera_t_target, name,
                     {"robot_poses": "R_base2gripper", "camera_poses": "R_world2cam"})
    base2world = _inverse(np.asarray(cal.Y, dtype=np.float64)[None])[0]  # inv(base_T_target)
    gripper2cam = _inverse(np.asarray(cal.X, dtype=np.float64)[None])[0]  # inv(flange_T_camera)
    R_base2world, t_base2world = _split(base2world)
    R_gripper2cam, t_gripper2cam = _split(gripper2cam)
    return R_base2world, t_base2world, R_gripper2cam, t_gripper2cam


__all__ = [
    "CALIB_HAND_EYE_TSAI",
    "CALIB_HAND_EYE_PARK",
    "CALIB_HAND_EYE_HORAUD",
    "CALIB_HAND_EYE_ANDREFF",
    "CALIB_HAND_EYE_DANIILIDIS",
    "CALIB_ROBOT_WORLD_HAND_EYE_SHAH",
    "CALIB_ROBOT_WORLD_HAND_EYE_LI",
    "HAND_EYE_METHODS",
    "ROBOT_WORLD_HAND_EYE_METHODS",
    "calibrate_hand_eye",
    "calibrate_robot_world_hand_eye",
]
