"""What the command prints, read right the first time (issue 18, item 3): the residual table over
the poses kept with the rejected ones apart, every pose in the JSON output, and the doctor's
findings on a convention or unit problem with a non-zero exit status."""

from __future__ import annotations

import json

import numpy as np
import pytest
from handeye import cli
from posefiles import write_json
from rigs import make_rig
from scipy.spatial.transform import Rotation

BAD = 7


@pytest.fixture(scope="module")
def one_bad_pose_in_15():
    """15 noisy eye-in-hand poses; robot pose 7 off by 15 deg (a bad joint reading)."""
    rig = make_rig(31, 15, "eye_in_hand", noisy=True)
    rig.robot_poses[BAD, :3, :3] = rig.robot_poses[BAD, :3, :3] @ Rotation.from_rotvec([0.0, 0.26, 0.0]).as_matrix()
    return rig


def test_the_residual_table_is_over_the_poses_kept_with_the_rejected_apart(tmp_path, capsys, one_bad_pose_in_15):
    path = write_json(tmp_path / "p.json", one_bad_pose_in_15)
    assert cli.main(["calibrate", str(path)]) == 0
    out = capsys.readouterr().out
    table = out[out.index("residuals of A X = X B"):]
    head = table.splitlines()
    assert head[0] == "residuals of A X = X B over the 91 motions between the 14 poses kept:"  # 14 * 13 / 2
    rotation = [float(v) for v in head[2].split()[2:]]
    assert rotation[0] < 0.5 and rotation[2] < 1.5, head[2]  # X is fine: noise-level residuals
    assert head[4].startswith("rejected poses (1), each with its own residual (against Y):")
    assert head[5].startswith(f"  pose {BAD}: rotation ") and "RANSAC" in head[5]
    assert float(head[5].split("rotation ")[1].split()[0]) > 10.0  # its own 15 deg shows there
    # Over every motion (what the table used to show) the bad pose dominates.
    data = json.loads(path.read_text())
    cal = cli.calibrate(np.array(data["robot_poses"]), np.array(data["camera_poses"]), setup="eye_in_hand")
    assert cal.residuals.rotation_deg_max > 10.0


def test_json_carries_every_pose_kept_or_rejected_and_why(tmp_path, capsys, one_bad_pose_in_15):
    path = write_json(tmp_path / "p.json", one_bad_pose_in_15)
    assert cli.main(["calibrate", str(path), "--format", "json"]) == 0
    poses = json.loads(capsys.readouterr().out)["poses"]
    assert [p["index"] for p in poses] == list(range(15))
    assert [p["kept"] for p in poses] == [i != BAD for i in range(15)]
    assert "RANSAC" in poses[BAD]["reason"] and all(p["reason"] is None for p in poses if p["kept"])
    assert poses[BAD]["rotation_deg"] > 10.0
    assert max(p["rotation_deg"] for p in poses if p["kept"]) < 1.0


def _doctor(tmp_path, capsys, robot, camera, setup):
    path = tmp_path / "d.json"
    path.write_text(json.dumps({"setup": setup, "units": "m", "robot_poses": np.asarray(robot).tolist(),
                                "camera_poses": np.asarray(camera).tolist()}))
    code = cli.main(["doctor", str(path)])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("mistake", ["inverted camera", "wrong setup", "millimetres"])
def test_the_doctor_reports_a_convention_or_unit_problem_as_a_finding(tmp_path, capsys, mistake):
    rig = make_rig(32, 15, "eye_to_hand", noisy=True)
    robot, camera, setup = rig.robot_poses, rig.camera_poses.copy(), "eye_to_hand"
    if mistake == "inverted camera":
        camera = np.linalg.inv(camera)
    elif mistake == "wrong setup":
        setup = "eye_in_hand"
    else:
        camera[:, :3, 3] *= 1000.0
    code, out, err = _doctor(tmp_path, capsys, robot, camera, setup)
    assert code == 1 and err == ""
    assert "conventions and units: PROBLEM" in out
    lines = out.splitlines()
    misfit = {key: line for line in lines for key in ("as given", "camera poses inverted", "robot poses inverted")
              if line.strip().startswith(key)}
    assert len(misfit) == 3, out
    value = {k: float(v.split()[-2]) for k, v in misfit.items()}
    ratio = next(line for line in lines if "camera lengths / robot lengths" in line)
    if mistake == "millimetres":
        assert "1000" in ratio.split(":")[1] or float(ratio.split(":")[1].split()[0]) > 300, ratio
        assert "convert both to metres" in out
    elif mistake == "inverted camera":
        assert value["camera poses inverted"] * 5 < value["as given"]
        assert "invert the camera poses" in out
    else:
        assert value["robot poses inverted"] * 5 < value["as given"]
        assert 'pass setup="eye_to_hand"' in out


def test_the_doctor_passes_right_data_with_exit_status_0(tmp_path, capsys):
    rig = make_rig(32, 15, "eye_to_hand", noisy=True)
    code, out, err = _doctor(tmp_path, capsys, rig.robot_poses, rig.camera_poses, "eye_to_hand")
    assert code == 0 and "conventions and units: consistent" in out and "PROBLEM" not in out


def test_camera_errors_that_accumulate_are_named_in_the_summary(tmp_path, capsys):
    import handeye

    s = handeye.sim.continuous_sequence(8, frames=60, step_rotation_deg=6.0, step_translation_mm=30.0,
                                        smoothness=0.7, camera_noise_deg_mm=(0.0, 0.0),
                                        camera_drift_deg_mm=(np.degrees(1e-3), 1.0))
    path = write_json(tmp_path / "odometry.json", s)
    assert cli.main(["calibrate", str(path)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("camera errors:"))
    assert "accumulating along the path (odometry)" in line and "von Neumann ratios" in line, line
