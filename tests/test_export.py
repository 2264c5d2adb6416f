"""Exports of the answer (python/handeye/io/export.py): every format round-trips to the same
transform, frames are the caller's, bad input and bad paths give clear errors, writes are atomic."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import handeye
import numpy as np
import pytest
import yaml
from handeye.io import EXPORT_FORMATS, export, export_text, rpy_from_matrix, transform_record
from rigs import make_rig
from scipy.spatial.transform import Rotation


@pytest.fixture(scope="module")
def cal():
    rig = make_rig(3, 12, "eye_in_hand", noisy=True)
    return handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup)


def from_rpy_xyz(rpy, xyz):
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("ZYX", rpy[::-1]).as_matrix()  # R = Rz(yaw) Ry(pitch) Rx(roll)
    m[:3, 3] = xyz
    return m


def test_rpy_is_urdf_convention_including_gimbal_lock():
    for seed in range(50):
        r = Rotation.random(random_state=seed).as_matrix()
        roll, pitch, yaw = rpy_from_matrix(r)
        back = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
        assert np.allclose(back, r, atol=1e-12)
    locked = Rotation.from_euler("ZYX", [0.3, np.pi / 2, 0.1]).as_matrix()
    roll, pitch, yaw = rpy_from_matrix(locked)
    assert np.allclose(Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix(), locked, atol=1e-9)


def test_json_and_yaml_carry_the_same_transform_three_ways(cal):
    for text in (export_text(cal, "json"), export_text(cal, "yaml")):
        d = json.loads(text) if text.lstrip().startswith("{") else yaml.safe_load(text)
        assert np.allclose(d["matrix"], cal.X)
        qx, qy, qz, qw = d["quaternion_xyzw"]
        assert np.allclose(Rotation.from_quat([qx, qy, qz, qw]).as_matrix(), cal.X[:3, :3], atol=1e-12)
        assert d["quaternion_wxyz"] == [qw, qx, qy, qz]
        assert np.allclose(from_rpy_xyz(d["rpy_rad"], d["translation_m"]), cal.X, atol=1e-12)
        assert (d["parent_frame"], d["child_frame"], d["transform"]) == ("tool0", "camera", "tool0_T_camera")
        assert len(d["sigma_rotation_deg"]) == 3 and d["setup"] == "eye_in_hand"


def test_ros2_and_urdf_are_what_those_tools_read(cal):
    cmd = export_text(cal, "ros2", parent="flange", child="cam_optical").split()
    assert cmd[:4] == ["ros2", "run", "tf2_ros", "static_transform_publisher"]
    val = {cmd[i][2:]: cmd[i + 1] for i in range(4, len(cmd), 2)}
    assert (val["frame-id"], val["child-frame-id"]) == ("flange", "cam_optical")
    t = [float(val[k]) for k in ("x", "y", "z")]
    q = [float(val[k]) for k in ("qx", "qy", "qz", "qw")]
    assert np.allclose(t, cal.X[:3, 3], atol=1e-8)
    assert np.allclose(Rotation.from_quat(q).as_matrix(), cal.X[:3, :3], atol=1e-7)
    joint = ET.fromstring(export_text(cal, "urdf", parent="flange", child="cam"))
    assert joint.get("type") == "fixed" and joint.find("parent").get("link") == "flange"
    origin = joint.find("origin")
    xyz = [float(v) for v in origin.get("xyz").split()]
    rpy = [float(v) for v in origin.get("rpy").split()]
    assert np.allclose(from_rpy_xyz(rpy, xyz), cal.X, atol=1e-7)
    launch = export_text(cal, "ros2-launch")
    compile(launch, "launch.py", "exec")  # valid Python
    assert "static_transform_publisher" in launch and "--child-frame-id" in launch


def test_files_by_suffix_written_atomically(tmp_path, cal):
    for name, fmt in [("x.json", "json"), ("x.yaml", "yaml"), ("x.urdf", "urdf"), ("x.launch.py", "ros2-launch"),
                      ("x.sh", "ros2")]:
        text = export(cal, tmp_path / name)
        assert (tmp_path / name).read_text() == text == export_text(cal, fmt)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["x.json", "x.yaml", "x.urdf", "x.launch.py", "x.sh"])  # no temporary files left
    assert set(EXPORT_FORMATS) == {"json", "yaml", "ros2", "ros2-launch", "urdf"}


def test_bad_input_gets_clear_errors(tmp_path, cal):
    with pytest.raises(handeye.InvalidInputError, match="unknown format"):
        export_text(cal, "toml")
    with pytest.raises(handeye.InvalidInputError, match="suffix"):
        export(cal, tmp_path / "x.txt")
    with pytest.raises(handeye.InvalidInputError, match="does not exist"):
        export(cal, tmp_path / "missing" / "x.json")
    with pytest.raises(handeye.InvalidInputError, match="frame name"):
        export_text(cal, "urdf", parent="my base")
    with pytest.raises(handeye.InvalidInputError, match="4x4"):
        transform_record(np.eye(3))
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(handeye.InvalidInputError):
        transform_record(bad)
    scaled = np.eye(4)
    scaled[:3, :3] *= 2.0
    with pytest.raises(handeye.InvalidInputError):
        transform_record(scaled)
    # A plain array has no setup: generic frame names unless given.
    assert transform_record(np.eye(4))["transform"] == "parent_T_child"
