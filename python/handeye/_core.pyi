"""Type stubs for the Rust extension `handeye._core` (crates/handeye-py)."""

from typing import List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class CoreCalibration:
    """A calibration held on the Rust side; read through `handeye.Calibration`."""

    @property
    def method(self) -> str: ...
    @property
    def iterations(self) -> Optional[int]: ...
    def x(self) -> npt.NDArray[np.float64]: ...
    def motion_pairs(self) -> npt.NDArray[np.int64]: ...
    def residuals(self) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def trace(self) -> Optional[npt.NDArray[np.float64]]: ...
    def singular_values(self) -> npt.NDArray[np.float64]: ...
    def observability(self) -> Tuple[int, float, Tuple[float, float, float]]: ...

def calibrate(
    robot_poses: npt.NDArray[np.float64],
    camera_poses: npt.NDArray[np.float64],
    setup: str,
    method: str,
    pairs: str,
    x0: Optional[npt.NDArray[np.float64]] = None,
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    rotation_tolerance: float = 1e-2,
    keep_trace: bool = True,
) -> CoreCalibration: ...
def solve_axxb(
    a: npt.NDArray[np.float64],
    b: npt.NDArray[np.float64],
    method: str,
    x0: Optional[npt.NDArray[np.float64]] = None,
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    rotation_tolerance: float = 1e-2,
    keep_trace: bool = True,
) -> CoreCalibration: ...
def methods() -> List[Tuple[str, str, bool]]: ...
def rotation_to_quaternion_wxyz(rotation: npt.NDArray[np.float64], tolerance: float = 1e-2) -> List[float]: ...
def quaternion_wxyz_to_rotation(
    quaternion: List[float], argument: str = "quaternion", tolerance: float = 1e-3
) -> npt.NDArray[np.float64]: ...
def transform_difference(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> Tuple[float, float]: ...
