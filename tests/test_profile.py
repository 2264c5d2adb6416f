"""The per-stage profile of the default that benchmarks/speed_vs_opencv.py prints
(handeye._core._profile_calibrate): every stage named, times that add up, errors as calibrate's."""

from __future__ import annotations

import handeye
import numpy as np
import pytest
from handeye import _core
from rigs import make_rig

STAGES = {"checks", "motions", "observability", "robust pipeline", "selection", "ransac", "refinement",
          "covariance", "diagnostics", "total"}


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_profile_names_every_stage_of_the_default(setup):
    rig = make_rig(11, 12, setup, noisy=True)
    stages = _core._profile_calibrate(rig.robot_poses, rig.camera_poses, setup)
    names = [name for name, _ in stages]
    assert set(names) == STAGES and names[-1] == "total"
    t = dict(stages)
    assert all(v >= 0.0 for v in t.values())
    # Nested stages lie inside the outer ones, and the top-level ones inside the total.
    assert t["selection"] + t["ransac"] <= t["robust pipeline"]
    assert t["covariance"] <= t["refinement"]
    top = ["checks", "motions", "observability", "robust pipeline", "refinement", "diagnostics"]
    assert sum(t[k] for k in top) <= t["total"]


def test_profile_refuses_what_calibrate_refuses():
    rig = make_rig(12, 8, "eye_in_hand", noisy=True)
    bad = np.array(rig.robot_poses)
    bad[2, 0, 0] = np.nan
    with pytest.raises(handeye.InvalidInputError) as err:
        _core._profile_calibrate(bad, rig.camera_poses, "eye_in_hand")
    assert err.value.argument == "robot_poses" and err.value.index == 2
    with pytest.raises(handeye.InvalidInputError):
        _core._profile_calibrate(rig.robot_poses, rig.camera_poses, "eye_on_hand")
