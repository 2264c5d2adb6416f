"""Pose files: the project's JSON and CSV forms, units, and errors that name the file and the line or key."""

from __future__ import annotations

import json

import handeye
import handeye.io
import numpy as np
import pytest
from posefiles import COLUMNS, csv_lines, shuffled_columns, write_csv, write_json
from rigs import SETUPS, frobenius, make_rig
from scipy.spatial.transform import Rotation


@pytest.fixture
def rig(setup):
    return make_rig(17, 8, setup)


# --- JSON ------------------------------------------------------------------------------------------

def test_json_in_metres(tmp_path, rig):
    path = write_json(tmp_path / "poses.json", rig)
    data = handeye.io.load_poses(path)
    assert isinstance(data, handeye.io.PoseData)
    assert data.setup == rig.setup
    assert data.source == str(path)
    assert data.robot_poses.dtype == np.float64 and data.robot_poses.shape == (8, 4, 4)
    np.testing.assert_array_equal(data.robot_poses, rig.robot_poses)
    np.testing.assert_array_equal(data.camera_poses, rig.camera_poses)
    cal = handeye.calibrate(data.robot_poses, data.camera_poses, setup=data.setup)
    assert frobenius(cal.X, rig.X) < 1e-9


def test_json_in_millimetres_gives_metres(tmp_path, rig):
    m = handeye.io.load_poses(write_json(tmp_path / "m.json", rig, "m"))
    mm = handeye.io.load_poses(write_json(tmp_path / "mm.json", rig, "mm"))
    np.testing.assert_allclose(mm.robot_poses, rig.robot_poses, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mm.camera_poses, rig.camera_poses, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(mm.robot_poses[:, :3, :3], m.robot_poses[:, :3, :3])  # rotations untouched
    x_m = handeye.calibrate(m.robot_poses, m.camera_poses, setup=m.setup).X
    x_mm = handeye.calibrate(mm.robot_poses, mm.camera_poses, setup=mm.setup).X
    np.testing.assert_allclose(x_mm[:3, 3], x_m[:3, 3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(x_mm[:3, 3], rig.X[:3, 3], rtol=0, atol=1e-9)
    assert frobenius(x_mm, rig.X) < 1e-9


def test_json_read_directly_and_with_units_override(tmp_path, rig):
    path = tmp_path / "poses.json"
    doc = {"robot_poses": rig.robot_poses.tolist(), "camera_poses": rig.camera_poses.tolist()}
    path.write_text(json.dumps(doc))
    data = handeye.io.read_json_poses(path, units="m")
    assert data.setup is None
    np.testing.assert_array_equal(data.robot_poses, rig.robot_poses)
    # The file's units and the caller's agree: fine; disagree: refused.
    write_json(path, rig, "mm")
    assert handeye.io.load_poses(path, units="mm").robot_poses.shape == (8, 4, 4)
    with pytest.raises(handeye.PoseFileError) as info:
        handeye.io.load_poses(path, units="m")
    assert str(path) in str(info.value) and "units" in str(info.value)


# --- CSV ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("columns", [COLUMNS, "shuffled"], ids=["ordered", "shuffled"])
def test_csv_round_trip(tmp_path, rig, columns):
    columns = shuffled_columns() if columns == "shuffled" else columns
    path = write_csv(tmp_path / "poses.csv", rig, columns=columns)
    text = path.read_text().splitlines()
    assert text[0] == f"# setup: {rig.setup}" and text[1] == "# units: m"
    data = handeye.io.load_poses(path)
    assert data.setup == rig.setup
    assert data.source == str(path)
    np.testing.assert_allclose(data.robot_poses, rig.robot_poses, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data.camera_poses, rig.camera_poses, rtol=0, atol=1e-12)
    cal = handeye.calibrate(data.robot_poses, data.camera_poses, setup=data.setup)
    assert frobenius(cal.X, rig.X) < 1e-9


def test_csv_in_millimetres(tmp_path, rig):
    data = handeye.io.load_poses(write_csv(tmp_path / "mm.csv", rig, units="mm", columns=shuffled_columns(5)))
    np.testing.assert_allclose(data.robot_poses, rig.robot_poses, rtol=0, atol=1e-12)
    cal = handeye.calibrate(data.robot_poses, data.camera_poses, setup=data.setup)
    np.testing.assert_allclose(cal.X[:3, 3], rig.X[:3, 3], rtol=0, atol=1e-9)


def test_csv_quaternions_are_hamilton_wxyz_by_name(tmp_path):
    """A 90 deg turn about z written as qw=cos45, qz=sin45 is R_z(+90) (Hamilton), whatever the
    column order."""
    path = tmp_path / "q.csv"
    c = np.sqrt(0.5)
    header = "camera_qz,robot_qw,robot_x,robot_y,robot_z,robot_qx,robot_qy,robot_qz,camera_x,camera_y,camera_z," \
             "camera_qw,camera_qx,camera_qy"
    path.write_text(f"# units: m\n{header}\n{c},{c},1,2,3,0,0,{c},0,0,0,{c},0,0\n")
    data = handeye.io.read_csv_poses(path)
    expected = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    np.testing.assert_allclose(data.robot_poses[0, :3, :3], expected, atol=1e-12)
    np.testing.assert_allclose(data.camera_poses[0, :3, :3], expected, atol=1e-12)
    np.testing.assert_allclose(data.robot_poses[0, :3, 3], [1, 2, 3])
    np.testing.assert_array_equal(data.robot_poses[0, 3], [0, 0, 0, 1])
    assert data.setup is None


def test_csv_units_given_by_the_caller(tmp_path, rig):
    lines = [ln for ln in csv_lines(rig) if not ln.startswith("# units")]
    path = tmp_path / "nounits.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(handeye.PoseFileError, match="units"):
        handeye.io.load_poses(path)
    data = handeye.io.load_poses(path, units="m")
    np.testing.assert_allclose(data.robot_poses, rig.robot_poses, atol=1e-12)


# --- malformed files ----------------------------------------------------------------------------

def expect_pose_file_error(path, *fragments, **kwargs):
    with pytest.raises(handeye.PoseFileError) as info:
        handeye.io.load_poses(path, **kwargs)
    exc = info.value
    assert isinstance(exc, handeye.InvalidInputError) and isinstance(exc, ValueError)
    msg = str(exc)
    assert str(path) in msg
    assert exc.path == str(path)
    for fragment in fragments:
        assert fragment in msg, (fragment, msg)
    return exc


def test_invalid_json(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"units": "m",\n "robot_poses": [[1, 2]],\n "camera_poses": [}\n')
    exc = expect_pose_file_error(path, "line 3", "JSON")
    assert exc.where == "line 3"


@pytest.mark.parametrize("key", ["robot_poses", "camera_poses"])
def test_json_missing_key(tmp_path, rig, key):
    path = tmp_path / "missing.json"
    doc = json.loads(write_json(path, rig).read_text())
    del doc[key]
    path.write_text(json.dumps(doc))
    expect_pose_file_error(path, key, "missing")


def test_json_missing_units(tmp_path, rig):
    path = tmp_path / "nounits.json"
    doc = json.loads(write_json(path, rig).read_text())
    del doc["units"]
    path.write_text(json.dumps(doc))
    expect_pose_file_error(path, "units")


def test_json_unknown_units(tmp_path, rig):
    path = write_json(tmp_path / "cm.json", rig)
    doc = json.loads(path.read_text())
    doc["units"] = "cm"
    path.write_text(json.dumps(doc))
    expect_pose_file_error(path, "units", "'cm'", '"m"')


def test_json_unknown_setup(tmp_path, rig):
    path = write_json(tmp_path / "setup.json", rig)
    doc = json.loads(path.read_text())
    doc["setup"] = "eye_on_hand"
    path.write_text(json.dumps(doc))
    expect_pose_file_error(path, "setup", "eye_on_hand")


@pytest.mark.parametrize("bad", [
    [[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]],  # 3x4
    [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],  # a single 4x4, not a list of them
    [[[1, 0], [0, 1]]],
])
def test_json_wrong_shape(tmp_path, rig, bad):
    path = write_json(tmp_path / "shape.json", rig)
    doc = json.loads(path.read_text())
    doc["camera_poses"] = bad
    path.write_text(json.dumps(doc))
    expect_pose_file_error(path, 'key "camera_poses"', "(N, 4, 4)")


def test_json_not_numbers(tmp_path, rig):
    path = write_json(tmp_path / "strings.json", rig)
    doc = json.loads(path.read_text())
    doc["robot_poses"][2][0][0] = "one"
    path.write_text(json.dumps(doc))
    expect_pose_file_error(path, "robot_poses")


def test_json_top_level_not_an_object(tmp_path):
    path = tmp_path / "scalar.json"
    path.write_text("42")
    expect_pose_file_error(path)


def test_missing_file(tmp_path):
    expect_pose_file_error(tmp_path / "nowhere.json", "cannot be read")
    expect_pose_file_error(tmp_path / "nowhere.csv", "cannot be read")


def test_unknown_extension(tmp_path):
    path = tmp_path / "poses.txt"
    path.write_text("")
    expect_pose_file_error(path, ".txt")


def _csv_with(tmp_path, rig, name, edit):
    lines = csv_lines(rig)  # 1: setup, 2: units, 3: header, 4..: rows
    edit(lines)
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_csv_non_number(tmp_path, rig):
    def edit(lines):
        fields = lines[5].split(",")  # the third data row, line 6
        fields[COLUMNS.index("camera_y")] = "abc"
        lines[5] = ",".join(fields)

    exc = expect_pose_file_error(_csv_with(tmp_path, rig, "nan.csv", edit), "line 6", "abc")
    assert exc.where == "line 6"


def test_csv_quaternion_of_norm_two(tmp_path, rig):
    def edit(lines):
        fields = lines[4].split(",")  # the second data row, line 5
        for f in ("robot_qw", "robot_qx", "robot_qy", "robot_qz"):
            k = COLUMNS.index(f)
            fields[k] = repr(2.0 * float(fields[k]))
        lines[4] = ",".join(fields)

    expect_pose_file_error(_csv_with(tmp_path, rig, "norm.csv", edit), "line 5", "norm", "2.0")


def test_csv_missing_column(tmp_path, rig):
    k = COLUMNS.index("camera_qx")

    def edit(lines):
        for i in range(2, len(lines)):
            fields = lines[i].split(",")
            del fields[k]
            lines[i] = ",".join(fields)

    expect_pose_file_error(_csv_with(tmp_path, rig, "column.csv", edit), "camera_qx", "line 3")


def test_csv_wrong_number_of_fields(tmp_path, rig):
    def edit(lines):
        lines[3] = lines[3] + ",1.0"

    expect_pose_file_error(_csv_with(tmp_path, rig, "fields.csv", edit), "line 4")


def test_csv_nan_value(tmp_path, rig):
    def edit(lines):
        fields = lines[6].split(",")
        fields[COLUMNS.index("robot_x")] = "nan"
        lines[6] = ",".join(fields)

    expect_pose_file_error(_csv_with(tmp_path, rig, "nan.csv", edit), "line 7", "NaN")


def test_csv_unknown_units(tmp_path, rig):
    def edit(lines):
        lines[1] = "# units: inches"

    expect_pose_file_error(_csv_with(tmp_path, rig, "inches.csv", edit), "inches")


def test_csv_without_rows(tmp_path):
    path = tmp_path / "empty.csv"
    path.write_text("# units: m\n" + ",".join(COLUMNS) + "\n")
    expect_pose_file_error(path, "no pose rows")


def test_csv_line_numbers_count_blank_lines(tmp_path):
    """A blank line between rows must not shift the line numbers of later errors."""
    # Regression: csv.DictReader skips blank lines, so counting rows (instead of the reader's
    # line_num) once reported "line 6" for the bad value on line 7.
    rig = make_rig(17, 8, "eye_in_hand")

    def edit(lines):
        fields = lines[5].split(",")  # data row 3, which becomes line 7 after the blank line
        fields[COLUMNS.index("robot_z")] = "oops"
        lines[5] = ",".join(fields)
        lines.insert(4, "")  # blank line 5, between data rows 1 and 2

    path = _csv_with(tmp_path, rig, "blank.csv", edit)
    assert path.read_text().splitlines()[6].split(",")[COLUMNS.index("robot_z")] == "oops"  # line 7
    expect_pose_file_error(path, "line 7", "oops")


@pytest.mark.parametrize("setup", SETUPS)
def test_csv_comment_setup_is_read(tmp_path, setup):
    rig = make_rig(2, 5, setup)
    assert handeye.io.load_poses(write_csv(tmp_path / "s.csv", rig)).setup == setup
    assert handeye.io.load_poses(write_csv(tmp_path / "n.csv", rig, setup=False)).setup is None
