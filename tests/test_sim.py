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
