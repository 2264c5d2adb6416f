"""Lazy access to OpenCV: `import handeye` never needs it, the vision functions ask for it here."""

from __future__ import annotations

from typing import Any

from ..errors import InvalidInputError

#: The oldest OpenCV whose ArUco/ChArUco API (ArucoDetector, CharucoDetector) handeye.vision uses.
MIN_OPENCV = (4, 7)
INSTALL_HINT = 'install it with `pip install "handeye[vision]"` (or `pip install opencv-python-headless>=4.7`)'


def opencv_version(cv2: Any) -> tuple:
    parts = []
    for piece in str(cv2.__version__).split(".")[:3]:
        digits = "".join(ch for ch in piece if ch.isdigit())
        parts.append(int(digits) if digits else 0)
    return tuple(parts)


def cv2_module(what: str = "handeye.vision") -> Any:
    """The cv2 module, or an InvalidInputError saying how to install it."""
    try:
        import cv2  # imported lazily on purpose
    except ImportError as exc:
        raise InvalidInputError(f"{what} needs OpenCV (the cv2 module), which is not installed ({exc}); "
                                f"{INSTALL_HINT}") from None
    return cv2


def aruco_module(what: str) -> Any:
    """cv2.aruco with the OpenCV >= 4.7 detector classes, or an InvalidInputError saying what to install."""
    cv2 = cv2_module(what)
    aruco = getattr(cv2, "aruco", None)
    if aruco is None or not hasattr(aruco, "CharucoDetector") or not hasattr(aruco, "ArucoDetector"):
        raise InvalidInputError(
            f"{what} needs OpenCV >= {MIN_OPENCV[0]}.{MIN_OPENCV[1]} with the aruco module "
            f"(ArucoDetector, CharucoDetector); the installed OpenCV {cv2.__version__} does not have them; "
            f"{INSTALL_HINT}")
    return aruco
