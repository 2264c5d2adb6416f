"""handeye.sim: the seeded sequence generator exposed to Python."""

import handeye
import numpy as np
import pytest
from handeye.sim import continuous_sequence


def test_seeded_and_consistent():
    a = continuous_sequence(5, frames=50, outlier_fraction=0.2)
    b = continuous_sequence(5, frames=50, outlier_fraction=0.2)
    assert np.array_equal(a.robot_poses, b.robot_poses) and np.array_equal(a.outliers, b.outliers)
    assert a.robot_poses.shape == (50, 4, 4) and a.camera_poses.shape == (50, 4, 4) and a.X.shape == (4, 4)
    assert a.outliers.dtype == bool and a.outliers.sum() == 10
    assert not np.array_equal(continuous_sequence(6, frames=50).X, a.X)


@pytest.mark.parametrize("setup", handeye.SETUPS)
def test_clean_sequence_calibrates(setup):
    s = continuous_sequence(2, setup, frames=80)
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=setup)
    rot, trans = handeye.transform_difference(cal.X, s.X)
    assert rot < 0.5 and trans < 10.0, (rot, trans)


def test_bad_settings_raise():
    with pytest.raises(handeye.InvalidInputError):
        continuous_sequence(1, frames=1)
    with pytest.raises(handeye.InvalidInputError):
        continuous_sequence(1, outlier_fraction=1.5)
    with pytest.raises(handeye.InvalidInputError):
        continuous_sequence(1, setup="sideways")


def test_continuous_sequence_takes_degrees_and_millimetres_throughout():
    # The noise in deg / mm like the steps and outlier errors; the defaults are the core's
    # 5e-4 rad / 5e-4 m (camera) and 2e-4 rad / 2e-4 m (robot) exactly, so seeded data are unchanged.
    s = handeye.sim.continuous_sequence(3, frames=20)
    robot, camera, _, _ = handeye._core.continuous_sequence(3, "eye_in_hand", frames=20, camera_noise=(5e-4, 5e-4),
                                                            robot_noise=(2e-4, 2e-4))
    np.testing.assert_array_equal(s.robot_poses, robot)
    np.testing.assert_array_equal(s.camera_poses, camera)
    louder = handeye.sim.continuous_sequence(3, frames=20, camera_noise_deg_mm=(0.5, 5.0))
    _, camera_rad_m, _, _ = handeye._core.continuous_sequence(3, "eye_in_hand", frames=20,
                                                              camera_noise=(np.radians(0.5), 5e-3),
                                                              robot_noise=(2e-4, 2e-4))
    np.testing.assert_allclose(louder.camera_poses, camera_rad_m, atol=1e-15)
    with pytest.raises(handeye.InvalidInputError, match="camera_noise_deg_mm"):
        handeye.sim.continuous_sequence(3, camera_noise_deg_mm=0.5)
