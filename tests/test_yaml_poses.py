"""YAML pose files: the project's matrix and pose-list forms, easy_handeye2's `.samples`, and
errors that name the file and the line or key."""

from __future__ import annotations

import json
import subprocess
import sys

import handeye
import handeye.io
import numpy as np
import pytest
import yaml
from rigs import frobenius, make_rig
from scipy.spatial.transform import Rotation


@pytest.fixture
def rig(setup):
    return make_rig(23, 8, setup)


def _pose(m, form, scale=1.0):
    """One pose in a given written form."""
    t = (m[:3, 3] / scale).tolist()
    q = Rotation.from_matrix(m[:3, :3]).as_quat()  # scipy: x, y, z, w
    if form == "matrix":
        out = m.copy()
        out[:3, 3] /= scale
        return out.tolist()
    if form == "xyzw":
        return {"translation": t, "quaternion_xyzw": q.tolist()}
    if form == "wxyz":
        return {"translation": t, "quaternion_wxyz": q[[3, 0, 1, 2]].tolist()}
    if form == "named":
        return {"translation": dict(zip("xyz", t)), "rotation": dict(zip("xyzw", q.tolist()))}
    if form == "rotation_matrix":
        return {"translation": t, "rotation_matrix": m[:3, :3].tolist()}
    raise AssertionError(form)


def _write(path, doc):
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_yaml_matrix_form_round_trip(tmp_path, rig):
    doc = {"setup": rig.setup, "units": "m", "robot_poses": rig.robot_poses.tolist(),
           "camera_poses": rig.camera_poses.tolist()}
    data = handeye.io.load_poses(_write(tmp_path / "p.yaml", doc))
    assert data.setup == rig.setup
    np.testing.assert_array_equal(data.robot_poses, rig.robot_poses)
    np.testing.assert_array_equal(data.camera_poses, rig.camera_poses)


@pytest.mark.parametrize("form", ["matrix", "xyzw", "wxyz", "named", "rotation_matrix"])
@pytest.mark.parametrize("units", ["m", "mm"])
def test_yaml_pose_list_every_rotation_form(tmp_path, rig, form, units):
    scale = 1e-3 if units == "mm" else 1.0
    doc = {"setup": rig.setup, "units": units,
           "poses": [{"robot": _pose(r, form, scale), "camera": _pose(c, form, scale)}
                     for r, c in zip(rig.robot_poses, rig.camera_poses)]}
    data = handeye.io.load_poses(_write(tmp_path / "p.yml", doc))
    np.testing.assert_allclose(data.robot_poses, rig.robot_poses, atol=1e-12)
    np.testing.assert_allclose(data.camera_poses, rig.camera_poses, atol=1e-12)
    cal = handeye.calibrate(data.robot_poses, data.camera_poses, setup=data.setup)
    assert frobenius(cal.X, rig.X) < 1e-8


def test_json_takes_the_pose_list_form_too(tmp_path, rig):
    doc = {"setup": rig.setup, "units": "m",
           "poses": [{"robot": _pose(r, "xyzw"), "camera": _pose(c, "wxyz"), "image": f"{k}.png"}
                     for k, (r, c) in enumerate(zip(rig.robot_poses, rig.camera_poses))]}
    path = tmp_path / "p.json"
    path.write_text(json.dumps(doc))
    data = handeye.io.load_poses(path)
    np.testing.assert_allclose(data.camera_poses, rig.camera_poses, atol=1e-12)
    assert data.images == [f"{k}.png" for k in range(8)]


def test_swapped_quaternion_order_is_a_different_rotation(tmp_path, rig):
    """The key states the order: a wxyz list written under quaternion_xyzw is read as xyzw."""
    doc = {"setup": rig.setup, "units": "m",
           "poses": [{"robot": {**_pose(r, "wxyz"), "quaternion_xyzw": _pose(r, "wxyz")["quaternion_wxyz"]},
                      "camera": _pose(c, "xyzw")} for r, c in zip(rig.robot_poses, rig.camera_poses)]}
    for p in doc["poses"]:
        del p["robot"]["quaternion_wxyz"]
    data = handeye.io.load_poses(_write(tmp_path / "swapped.yaml", doc))
    assert np.max(np.abs(data.robot_poses - rig.robot_poses)) > 1e-3


def _samples_doc(rig):
    """easy_handeye2's SampleList as message_to_yaml writes it: robot is base_T_effector eye-in-hand,
    effector_T_base eye-to-hand; tracking is camera_T_marker."""
    def transform(m):
        q = Rotation.from_matrix(m[:3, :3]).as_quat()
        return {"translation": dict(zip("xyz", m[:3, 3].tolist())), "rotation": dict(zip("xyzw", q.tolist()))}

    robot = rig.robot_poses if rig.setup == "eye_in_hand" else np.linalg.inv(rig.robot_poses)
    return {"samples": [{"robot": transform(r), "tracking": transform(c)} for r, c in zip(robot, rig.camera_poses)]}


def test_easy_handeye2_samples(tmp_path, rig):
    path = _write(tmp_path / "cal.samples", _samples_doc(rig))
    data = handeye.io.load_poses(path, setup=rig.setup, units="m")
    assert data.setup == rig.setup
    np.testing.assert_allclose(data.robot_poses, rig.robot_poses, atol=1e-12)
    np.testing.assert_allclose(data.camera_poses, rig.camera_poses, atol=1e-12)
    with pytest.raises(handeye.PoseFileError, match="--setup"):
        handeye.io.load_poses(path, units="m")
    # No units in the file and none given: refused, not read as metres.
    with pytest.raises(handeye.PoseFileError, match="does not store its translation units.*--units m"):
        handeye.io.load_poses(path, setup=rig.setup)
    millimetres = handeye.io.load_poses(_write(tmp_path / "mm.samples", {"units": "mm", **_samples_doc(rig)}),
                                        setup=rig.setup)
    np.testing.assert_allclose(millimetres.camera_poses[:, :3, 3], rig.camera_poses[:, :3, 3] / 1000, atol=1e-12)


def test_easy_handeye2_samples_from_the_command_line(tmp_path, rig):
    path = _write(tmp_path / "cal.samples", _samples_doc(rig))
    run = [sys.executable, "-m", "handeye", "calibrate", str(path), "--units", "m", "--format", "json"]
    refused = subprocess.run(run, capture_output=True, text=True)
    assert refused.returncode == 1 and "--setup" in refused.stderr and str(path) in refused.stderr
    out = subprocess.run(run + ["--setup", rig.setup], capture_output=True, text=True, check=True)
    assert frobenius(np.array(json.loads(out.stdout)["X"]), rig.X) < 1e-6


# --- malformed files ------------------------------------------------------------------------------

def _expect(path, *fragments, **kwargs):
    with pytest.raises(handeye.PoseFileError) as info:
        handeye.io.load_poses(path, **kwargs)
    msg = str(info.value)
    assert str(path) in msg
    for fragment in fragments:
        assert fragment in msg, (fragment, msg)


def test_yaml_syntax_error_names_the_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("units: m\nposes:\n  - robot: [1, 2\n    camera: {}\n")
    _expect(path, "line", "YAML")


@pytest.mark.parametrize("edit, fragments", [
    (lambda d: d["poses"][3].pop("camera"), ("poses[3]", "camera")),
    (lambda d: d["poses"][2]["robot"].pop("quaternion_xyzw"), ("poses[2].robot", "no rotation")),
    (lambda d: d["poses"][2]["robot"].update(quaternion_wxyz=[1, 0, 0, 0]), ("poses[2].robot", "exactly one")),
    (lambda d: d["poses"][1]["camera"].update(quaternion_xyzw=[0, 0, 0, 2]), ("poses[1].camera", "norm")),
    (lambda d: d["poses"][1]["camera"].update(quaternion_xyzw=[0, 0, 1]), ("poses[1].camera.quaternion_xyzw",)),
    (lambda d: d["poses"][0]["robot"].update(translation=[0, "a", 0]), ("poses[0].robot.translation",)),
    (lambda d: d["poses"][0]["robot"].update(translation=[0, float("nan"), 0]), ("NaN",)),
    (lambda d: d["poses"][0]["robot"].pop("translation"), ("poses[0].robot", "translation")),
    (lambda d: d["poses"][0]["robot"].update(rotation=d["poses"][0]["robot"].pop("quaternion_xyzw")),
     ("component order",)),
    (lambda d: d.pop("units"), ("units",)),
    (lambda d: d.update(units="inch"), ("inch",)),
    (lambda d: d.update(setup="eye_on_base"), ("eye_on_base",)),
    (lambda d: d.update(poses=[]), ("poses", "non-empty")),
    (lambda d: d.update(robot_poses=[]), ("both",)),
])
def test_yaml_errors_name_the_entry(tmp_path, rig, edit, fragments):
    doc = {"setup": rig.setup, "units": "m",
           "poses": [{"robot": _pose(r, "xyzw"), "camera": _pose(c, "xyzw")}
                     for r, c in zip(rig.robot_poses, rig.camera_poses)]}
    edit(doc)
    _expect(_write(tmp_path / "bad.yaml", doc), *fragments)


def test_matrix_counts_must_agree(tmp_path, rig):
    doc = {"units": "m", "robot_poses": rig.robot_poses.tolist(), "camera_poses": rig.camera_poses[:-1].tolist()}
    _expect(_write(tmp_path / "n.yaml", doc), "8 robot poses but 7 camera poses")


def test_yaml_top_level_scalar(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("just text\n")
    _expect(path, "top level")


def test_samples_entry_without_tracking(tmp_path, rig):
    doc = _samples_doc(rig)
    del doc["samples"][4]["tracking"]
    _expect(_write(tmp_path / "x.samples", doc), "samples[4]", "tracking", setup=rig.setup, units="m")
