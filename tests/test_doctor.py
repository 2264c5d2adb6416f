"""The convention and unit checks that run before every method (crates/handeye/src/doctor.rs)."""

from __future__ import annotations

import handeye
import numpy as np
import pytest
from rigs import make_rig

inv = np.linalg.inv


@pytest.fixture(params=["continuous", "random"])
def data(request):
    if request.param == "continuous":
        s = handeye.sim.continuous_sequence(3, frames=60, outlier_fraction=0.2)
        return s.robot_poses, s.camera_poses, s.setup, s.X
    rig = make_rig(5, 15, "eye_to_hand", noisy=True)
    return rig.robot_poses, rig.camera_poses, "eye_to_hand", rig.X


def test_correct_data_passes_and_give_x(data):
    robot, camera, setup, x = data
    cal = handeye.calibrate(robot, camera, setup=setup)
    rotation, translation = handeye.transform_difference(cal.X, x)
    assert rotation < 0.5 and translation < 5.0, (rotation, translation)


@pytest.mark.parametrize("which", ["camera", "robot", "setup"])
def test_inverted_poses_or_swapped_setup_name_the_fix(data, which):
    robot, camera, setup, _ = data
    other = "eye_to_hand" if setup == "eye_in_hand" else "eye_in_hand"
    args = {
        "camera": (robot, inv(camera), setup),
        "robot": (inv(robot), camera, setup),
        "setup": (robot, camera, other),
    }[which]
    with pytest.raises(handeye.InvalidInputError, match="do not fit the stated convention") as info:
        handeye.calibrate(args[0], args[1], setup=args[2])
    msg = str(info.value)
    assert "target_T_camera" in msg and "flange_T_base" in msg and "setup=" in msg


@pytest.mark.parametrize("side", ["camera", "robot"])
def test_millimetres_against_metres(data, side):
    robot, camera, setup, _ = data
    robot, camera = robot.copy(), camera.copy()
    (camera if side == "camera" else robot)[:, :3, 3] *= 1000.0
    with pytest.raises(handeye.InvalidInputError, match=f"the {side} translations are .* times.*millimetres"):
        handeye.calibrate(robot, camera, setup=setup)


def test_named_solvers_run_the_checks_unless_told_not_to(data):
    # Every method is checked; check=False answers as asked (and the residuals show the misfit).
    robot, camera, setup, _ = data
    with pytest.raises(handeye.InvalidInputError, match="do not fit the stated convention"):
        handeye.calibrate(robot, inv(camera), setup=setup, method="daniilidis")
    cal = handeye.calibrate(robot, inv(camera), setup=setup, method="daniilidis", check=False)
    assert cal.residuals.rotation_deg_median > 1.0


def test_inverting_both_sides_cannot_be_told_and_gives_the_target_pose():
    # inv(C_i) inv(X) inv(M_i) = inv(Y): with both sides inverted the data are again consistent,
    # with Y (base_T_target) in the place of X. No check can see it; the docs say so.
    rig = make_rig(2, 12, "eye_in_hand", noisy=False)
    cal = handeye.calibrate(inv(rig.robot_poses), inv(rig.camera_poses), setup="eye_in_hand")
    y = rig.robot_poses[0] @ rig.X @ rig.camera_poses[0]
    assert np.allclose(cal.X, y, atol=1e-8)


def test_real_data_with_the_wrong_setup_is_caught(moveit_samples):
    with pytest.raises(handeye.InvalidInputError, match="setup=\"eye_to_hand\""):
        handeye.calibrate(moveit_samples.robot_poses, moveit_samples.camera_poses, setup="eye_in_hand")


def _write(path, robot, camera, setup):
    import json

    path.write_text(json.dumps({"setup": setup, "units": "m", "robot_poses": np.asarray(robot).tolist(),
                                "camera_poses": np.asarray(camera).tolist()}))


def test_doctor_command_reports_and_catches(tmp_path, capsys, data):
    from handeye.cli import main

    robot, camera, setup, _ = data
    good = tmp_path / "good.json"
    _write(good, robot, camera, setup)
    assert main(["doctor", str(good)]) == 0
    out = capsys.readouterr().out
    assert "conventions and units: consistent" in out and "screw congruence" in out and "rotation axes" in out
    flipped = tmp_path / "flipped.json"
    _write(flipped, robot, inv(camera), setup)
    assert main(["doctor", str(flipped)]) == 1
    assert "do not fit the stated convention" in capsys.readouterr().out  # a finding, not a crash


def test_check_poses_gives_screw_defects():
    rig = make_rig(6, 8, "eye_in_hand", noisy=False)
    defects, pairs = handeye._core.check_poses(rig.robot_poses, rig.camera_poses, setup=rig.setup)
    assert len(defects) == len(pairs) == 28
    assert max(a for a, _ in defects) < 1e-6
    assert all(np.isnan(p) or p < 1e-6 for _, p in defects)
    with pytest.raises(handeye.InvalidInputError, match="as many poses"):
        handeye._core.check_poses(rig.robot_poses, rig.camera_poses[:5], setup=rig.setup)
