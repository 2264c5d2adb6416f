"""Fuzzing every reader behind the command line and handeye.io (issue 19): random bytes, mutated
valid files and adversarial structures in every format. The only outcome allowed besides a
result is a HandEyeError naming the file; a result must be well formed (finite, the right shapes).

Budget and longer runs: tests/fuzzing.py.
"""

from __future__ import annotations

import dataclasses
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Optional

import cv2
import handeye
import handeye.io
import numpy as np
import pytest
import yaml
from fuzzing import (
    SCALARS,
    budget,
    documents,
    dumps_json,
    dumps_yaml,
    malformed,
    matrices,
    nested,
    outcome,
    values,
)
from handeye.io.rosbag import read_bag_poses
from handeye.vision.detect import read_image
from handeye.vision.intrinsics import read_intrinsics
from handeye.vision.pairing import image_pose_pairs
from hypothesis import given
from hypothesis import strategies as st
from posefiles import COLUMNS, csv_lines
from rigs import make_rig
from scipy.spatial.transform import Rotation

pytestmark = pytest.mark.fuzz

RIG = make_rig(5, 4, "eye_in_hand")


def _quaternion_xyzw(m: np.ndarray) -> list:
    return Rotation.from_matrix(m[:3, :3]).as_quat().tolist()


# -- valid files, one per format (small: the YAML parser is slow) -------------------------------------

def pose_json() -> bytes:
    return dumps_json({"setup": "eye_in_hand", "units": "m", "robot_poses": RIG.robot_poses.tolist(),
                       "camera_poses": RIG.camera_poses.tolist()})


def pose_list_doc() -> dict:
    poses = []
    for k, (r, c) in enumerate(zip(RIG.robot_poses, RIG.camera_poses)):
        robot = {"translation": r[:3, 3].tolist(), "quaternion_xyzw": _quaternion_xyzw(r)}
        q = _quaternion_xyzw(c)
        camera = ({"translation": dict(zip("xyz", c[:3, 3].tolist())), "rotation": dict(zip("xyzw", q))} if k % 2
                  else {"translation": c[:3, 3].tolist(), "rotation_matrix": c[:3, :3].tolist()})
        poses.append({"robot": robot, "camera": camera, "image": f"{k}.png"})
    return {"setup": "eye_in_hand", "units": "m", "poses": poses}


def samples_doc() -> dict:
    def pose(m):
        return {"translation": dict(zip("xyz", m[:3, 3].tolist())), "rotation": dict(zip("xyzw", _quaternion_xyzw(m)))}
    return {"samples": [{"robot": pose(r), "tracking": pose(c)} for r, c in zip(RIG.robot_poses, RIG.camera_poses)]}


def moveit_json() -> bytes:
    return dumps_json([[r.tolist(), c.tolist()] for r, c in zip(RIG.robot_poses, RIG.camera_poses)])


def stream_text() -> bytes:
    rows = []
    for k, m in enumerate(np.concatenate([RIG.robot_poses, RIG.robot_poses[-1:]])):
        t = 0.01 * min(k, len(RIG.robot_poses) - 1)  # the last row repeats a stamp and its pose
        rows.append(" ".join(repr(float(v)) for v in [t, *m[:3, 3], *_quaternion_xyzw(m)]))
    return ("# t x y z qx qy qz qw\n" + "\n".join(rows) + "\n").encode()


INTRINSICS_OPENCV = b"""%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 600., 0., 320., 0., 600., 240., 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.1, -0.2, 0., 0., 0.05 ]
"""
INTRINSICS_ROS = b"""image_width: 640
image_height: 480
camera_name: cam
camera_matrix: {rows: 3, cols: 3, data: [600, 0, 320, 0, 600, 240, 0, 0, 1]}
distortion_model: equidistant
distortion_coefficients: {rows: 1, cols: 4, data: [0.1, 0.01, 0, 0]}
"""
INTRINSICS_JSON = dumps_json({"K": [[600, 0, 320], [0, 600, 240], [0, 0, 1]], "D": [0.1, -0.2, 0, 0, 0.05],
                              "image_size": [640, 480]})


def image_bytes(suffix: str) -> bytes:
    grey = (np.add.outer(np.arange(24), np.arange(24)) * 5 % 256).astype(np.uint8)
    ok, buf = cv2.imencode(suffix, grey)
    assert ok
    return buf.tobytes()


def pose_yaml(m: np.ndarray) -> bytes:
    return dumps_yaml(dict(zip(("x", "y", "z", "qx", "qy", "qz", "qw"), [*m[:3, 3].tolist(), *_quaternion_xyzw(m)])))


def cal_data() -> bytes:
    return dumps_yaml({"data": [{"image": f"images/{k}.png", "pose": f"poses/{k}.yaml"} for k in range(2)]})


def robot_poses_json() -> bytes:
    return dumps_json({"units": "m", "robot_poses": RIG.robot_poses[:2].tolist(), "images": ["0.png", "1.png"]})


# -- checks of a result -------------------------------------------------------------------------------

def check_pose_data(d: handeye.io.PoseData) -> None:
    assert d.robot_poses.dtype == np.float64 and d.camera_poses.dtype == np.float64
    assert d.robot_poses.ndim == 3 and d.robot_poses.shape[1:] == (4, 4) and len(d.robot_poses) >= 1
    assert d.camera_poses.shape == d.robot_poses.shape
    assert np.all(np.isfinite(d.robot_poses)) and np.all(np.isfinite(d.camera_poses))
    assert d.setup in (None, *handeye.SETUPS)
    assert d.images is None or (len(d.images) == len(d.robot_poses)
                                and all(i is None or isinstance(i, str) for i in d.images))


def check_stream(s) -> None:
    assert len(s.times) >= 2 and s.poses.shape == (len(s.times), 4, 4)
    assert np.all(np.isfinite(s.times)) and np.all(np.diff(s.times) > 0)
    assert np.all(np.isfinite(s.poses))
    np.testing.assert_allclose(s.poses[:, :3, :3] @ np.swapaxes(s.poses[:, :3, :3], 1, 2),
                               np.broadcast_to(np.eye(3), (len(s.times), 3, 3)), atol=1e-6)


def check_intrinsics(k) -> None:
    assert k.K.shape == (3, 3) and np.all(np.isfinite(k.K)) and k.K[0, 0] > 0 and k.K[1, 1] > 0
    assert np.all(np.isfinite(k.dist)) and k.model in ("pinhole", "fisheye")
    assert k.image_size is None or all(isinstance(v, int) and 0 < v <= 10**6 for v in k.image_size)


def check_pairs(out) -> None:
    paths, robot = out
    assert len(paths) == len(robot) >= 1 and all(Path(p).exists() for p in paths)
    assert robot.shape == (len(paths), 4, 4) and np.all(np.isfinite(robot))


def check_image(image) -> None:
    assert image.dtype == np.uint8 and image.ndim == 2 and image.size > 0


# -- the targets ---------------------------------------------------------------------------------------

@dataclass
class Target:
    """A reader with one valid file of its format, the file name it reads, and its adversarial
    structures (a strategy of bytes)."""

    name: str
    filename: str
    base: Callable[[], bytes]
    read: Callable[[Path], Any]
    check: Callable[[Any], None]
    structures: Optional[st.SearchStrategy] = None
    examples: int = 40


def pose_entry() -> st.SearchStrategy:
    vector = st.one_of(st.lists(SCALARS, max_size=5), st.dictionaries(st.sampled_from("xyzw"), SCALARS, max_size=4))
    mapping = st.fixed_dictionaries({}, optional={
        "translation": vector, "quaternion_xyzw": vector, "quaternion_wxyz": vector, "rotation": vector,
        "rotation_matrix": st.one_of(matrices(3, 3), values())})
    return st.one_of(matrices(), mapping, SCALARS)


POSE_KEYS = {
    "units": st.sampled_from(["m", "mm"]), "setup": st.sampled_from(handeye.SETUPS),
    "robot_poses": st.one_of(st.lists(matrices(), max_size=5), st.builds(lambda m, k: [m] * k, matrices(),
                                                                         st.sampled_from([0, 1, 3, 2000]))),
    "camera_poses": st.lists(matrices(), max_size=5),
    "poses": st.lists(st.fixed_dictionaries({}, optional={"robot": pose_entry(), "camera": pose_entry(),
                                                          "image": SCALARS}), max_size=4),
    "samples": st.lists(st.fixed_dictionaries({}, optional={"robot": pose_entry(), "tracking": pose_entry()}),
                        max_size=4),
}
POSE_DOCS = documents(POSE_KEYS, st.sampled_from(list(POSE_KEYS)))
INTRINSIC_KEYS = {
    "camera_matrix": st.one_of(matrices(3, 3), st.fixed_dictionaries(
        {}, optional={"rows": SCALARS, "cols": SCALARS, "data": st.one_of(st.lists(SCALARS, max_size=10), values())})),
    "K": st.lists(SCALARS, min_size=9, max_size=9), "D": st.lists(SCALARS, max_size=15),
    "distortion_model": st.one_of(st.sampled_from(["plumb_bob", "equidistant", "fisheye", "weird"]), SCALARS),
    "image_width": SCALARS, "image_height": SCALARS, "image_size": st.one_of(st.lists(SCALARS, max_size=3), values()),
    "fx": SCALARS, "fy": SCALARS, "cx": SCALARS, "cy": SCALARS, "skew": SCALARS,
    "camera": values(st.sampled_from(["camera_matrix", "fx", "fy", "cx", "cy", "D", "K"])),
}
INTRINSIC_DOCS = documents(INTRINSIC_KEYS, st.sampled_from(list(INTRINSIC_KEYS)))


@st.composite
def csv_texts(draw) -> bytes:
    """The project's CSV with random comment lines, a header of random columns and rows of tokens."""
    token = st.one_of(st.sampled_from(["0", "1", "-1", "0.5", "nan", "inf", "", "x", '"', "1e999", "1" * 400]),
                      st.floats(allow_nan=True, allow_infinity=True).map(repr))
    lines = [f"# {k}: {v}" for k, v in draw(st.lists(st.tuples(st.sampled_from(["units", "setup", "x"]),
                                                               st.sampled_from(["m", "mm", "eye_in_hand", "?"])),
                                                     max_size=3))]
    columns = draw(st.one_of(st.just(list(COLUMNS)), st.permutations(COLUMNS),
                             st.lists(st.sampled_from([*COLUMNS, "x", ""]), max_size=16)))
    lines.append(",".join(columns))
    for _ in range(draw(st.integers(0, 6))):
        lines.append(",".join(draw(st.lists(token, min_size=max(0, len(columns) - 1), max_size=len(columns) + 1))))
    if draw(st.booleans()):
        lines.append("a" * draw(st.sampled_from([200000, 10])))  # a field over the csv module's limit
    return "\n".join(lines).encode()


@st.composite
def stream_rows(draw) -> bytes:
    """Stream rows of 0-10 tokens, with stamps that repeat or go backwards."""
    token = st.one_of(st.sampled_from(["0", "1", "0.5", "nan", "-inf", "x", "1e999"]),
                      st.floats(allow_nan=True, allow_infinity=True).map(repr))
    rows = []
    for _ in range(draw(st.integers(0, 8))):
        t = draw(st.sampled_from(["0", "1", "1", "2", "0.5", "nan"]))
        q = draw(st.sampled_from(["0 0 0 1", "0 0 0 1.05", "0 0 0 0", "0.6 0 0 0.8"]))
        rows.append(" ".join([t, *draw(st.lists(token, min_size=0, max_size=4)), q]))
    return "\n".join(rows).encode()


def poses_docs_json() -> st.SearchStrategy:
    return st.one_of(POSE_DOCS.map(dumps_json), nested(), values().map(dumps_json))


def poses_docs_yaml(limit: int = 50) -> st.SearchStrategy:
    small = dict(POSE_KEYS, robot_poses=st.lists(matrices(), max_size=5))
    return st.one_of(documents(small, st.sampled_from(list(small))).map(dumps_yaml), nested(),
                     nested(b"1").map(lambda b: b.replace(b"[", b"- ").replace(b"]", b"")))


TARGETS = [
    Target("pose file .json", "p.json", pose_json, lambda p: handeye.io.load_poses(p), check_pose_data,
           poses_docs_json()),
    Target("pose file .json (pose list)", "p.json", lambda: dumps_json(pose_list_doc()),
           lambda p: handeye.io.load_poses(p, units="m"), check_pose_data, poses_docs_json()),
    Target("pose file .yaml", "p.yaml", lambda: dumps_yaml(pose_list_doc()), lambda p: handeye.io.load_poses(p),
           check_pose_data, poses_docs_yaml(), examples=26),
    Target("easy_handeye2 .samples", "p.samples", lambda: dumps_yaml(samples_doc()),
           lambda p: handeye.io.load_poses(p, setup="eye_to_hand", units="m"), check_pose_data, poses_docs_yaml(),
           examples=26),
    Target("pose file .csv", "p.csv", lambda: "\n".join(csv_lines(RIG)).encode(), lambda p: handeye.io.load_poses(p),
           check_pose_data, csv_texts()),
    Target("MoveIt pose_samples.json", "pose_samples.json", moveit_json, handeye.io.read_moveit_samples,
           check_pose_data, st.one_of(st.lists(st.lists(matrices(), max_size=3), max_size=4).map(dumps_json),
                                      nested(), values().map(dumps_json))),
    Target("stream file (TUM/CSV)", "s.txt", stream_text, lambda p: handeye.io.read_stamped_poses(p, units="m"),
           check_stream, stream_rows()),
    Target("intrinsics, OpenCV FileStorage YAML", "k.yaml", lambda: INTRINSICS_OPENCV, read_intrinsics,
           check_intrinsics, st.one_of(INTRINSIC_DOCS.map(dumps_yaml), nested()), examples=26),
    Target("intrinsics, ROS camera_info YAML", "k.yaml", lambda: INTRINSICS_ROS, read_intrinsics, check_intrinsics,
           st.one_of(INTRINSIC_DOCS.map(dumps_yaml), nested()), examples=26),
    Target("intrinsics, JSON", "k.json", lambda: INTRINSICS_JSON, read_intrinsics, check_intrinsics,
           st.one_of(INTRINSIC_DOCS.map(dumps_json), nested())),
    Target("cal_data.yaml", "cal_data.yaml", cal_data, lambda p: image_pose_pairs(p), check_pairs,
           st.one_of(documents({"data": st.lists(st.fixed_dictionaries({}, optional={
               "image": st.one_of(st.sampled_from(["images/0.png", "images/9.png", "x\0y", "a" * 5000]), SCALARS),
               "pose": st.one_of(st.sampled_from(["poses/0.yaml", "poses", "poses/bad.yaml"]), SCALARS)}),
               max_size=3)}).map(dumps_yaml), nested()), examples=26),
    Target("cal_data.yaml pose file", "poses/0.yaml", lambda: pose_yaml(RIG.robot_poses[0]),
           lambda p: image_pose_pairs(p.parent.parent / "cal_data.yaml"), check_pairs,
           st.one_of(documents({k: SCALARS for k in ("x", "y", "z", "qx", "qy", "qz", "qw")}).map(dumps_yaml),
                     nested()), examples=26),
    Target("robot poses for images (JSON)", "robot.json", robot_poses_json,
           lambda p: image_pose_pairs(p, p.parent / "images"), check_pairs,
           st.one_of(documents({"units": st.sampled_from(["m", "mm"]), "robot_poses": st.lists(matrices(), max_size=3),
                                "images": st.one_of(st.lists(st.sampled_from(["images/0.png", "0.png", "\0"]),
                                                             max_size=3), values())}).map(dumps_json), nested())),
    Target("image (PNG)", "images/0.png", lambda: image_bytes(".png"), read_image, check_image),
    Target("image (JPEG)", "i.jpg", lambda: image_bytes(".jpg"), read_image, check_image, examples=20),
    Target("image (WebP)", "i.webp", lambda: image_bytes(".webp"), read_image, check_image, examples=20),
    Target("image (TIFF)", "i.tiff", lambda: image_bytes(".tiff"), read_image, check_image, examples=20),
]


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """A folder with what the image pose files refer to: images and cal_data pose files."""
    root = tmp_path_factory.mktemp("fuzz")
    (root / "images").mkdir()
    (root / "poses").mkdir()
    for k in range(2):
        (root / "images" / f"{k}.png").write_bytes(image_bytes(".png"))
        (root / "poses" / f"{k}.yaml").write_bytes(pose_yaml(RIG.robot_poses[k]))
    (root / "cal_data.yaml").write_bytes(cal_data())
    return root


def run_target(target: Target, folder: Path, content: bytes) -> None:
    path = folder / target.filename
    original = path.read_bytes() if path.exists() else None
    path.write_bytes(content)
    try:
        result = outcome(target.name, lambda: target.read(path), names=str(folder))
        if result is not None:
            target.check(result)
    finally:
        if original is not None:
            path.write_bytes(original)


@pytest.mark.parametrize("target", TARGETS, ids=[t.name for t in TARGETS])
def test_the_valid_file_reads(target, folder):
    """The base of every mutation is itself valid (else the fuzzing would test only refusals)."""
    path = folder / target.filename
    path.write_bytes(target.base())
    target.check(target.read(path))


@pytest.mark.parametrize("target", TARGETS, ids=[t.name for t in TARGETS])
def test_malformed_bytes_end_in_a_handeye_error(target, folder):
    base = target.base()

    @budget(target.examples)
    @given(content=malformed(base))
    def run(content):
        run_target(target, folder, content)

    run()


@pytest.mark.parametrize("target", [t for t in TARGETS if t.structures is not None],
                         ids=[t.name for t in TARGETS if t.structures is not None])
def test_adversarial_structures_end_in_a_handeye_error(target, folder):
    @budget(target.examples // 2)
    @given(content=target.structures)
    def run(content):
        run_target(target, folder, content)

    run()


def test_deep_nesting_is_refused_before_parsing_with_the_limit(tmp_path):
    """The known failures of issue 19: RecursionError from nested JSON/YAML, UnicodeDecodeError
    from UTF-16 without a byte-order mark, the csv module's field limit."""
    cases = {
        "deep.json": (b"[" * 100000 + b"]" * 100000, "line 1: nests lists and mappings more than 16 deep"),
        "deep.yaml": (b"- " * 5000 + b"1\n", "line 1: nests lists and mappings more than 16 deep"),
        "flow.yaml": (b"units: m\nrobot_poses:\n  " + b"[" * 3000 + b"]" * 3000,
                      "line 3: nests lists and mappings more than 16"),
        "unclosed.yaml": (b"units: m\nrobot_poses: " + b"[" * 3000, "line 2: nests lists and mappings more than 16"),
        "utf16.json": ('{"units": "m"}'.encode("utf-16-le"), "NUL byte"),
        "binary.csv": (b"# units: m\n\xff\xfe\x00\x01", "line 2: holds a NUL byte"),
        "latin1.csv": ("# units: m\n# setup: \u00e9\n".encode("latin-1"), "line 2: is not UTF-8 text (byte 0xe9"),
        "control.json": (b'{"units": "m"\x1b}', "control character U+001B"),
        "huge.csv": (b"# units: m\n" + b",".join(c.encode() for c in COLUMNS) + b"\n" + b"1" * 200000 + b"\n",
                     "line 3: is not valid CSV (field larger than field limit"),
    }
    for name, (content, needle) in cases.items():
        path = tmp_path / name
        path.write_bytes(content)
        with pytest.raises(handeye.PoseFileError) as info:
            handeye.io.load_poses(path, units="m")
        assert str(path) in str(info.value) and needle in str(info.value), str(info.value)


def test_byte_order_marks_are_read(tmp_path):
    base = pose_json().decode()
    expected = handeye.io.load_poses(_write(tmp_path / "plain.json", base.encode()))
    for codec in ("utf-8-sig", "utf-16", "utf-32"):
        got = handeye.io.load_poses(_write(tmp_path / f"{codec}.json", base.encode(codec)))
        np.testing.assert_array_equal(got.robot_poses, expected.robot_poses)
    got = handeye.io.load_poses(_write(tmp_path / "bom.csv", "\n".join(csv_lines(RIG)).encode("utf-16")))
    assert got.robot_poses.shape == (4, 4, 4)


def test_size_limits_are_checked_before_reading(tmp_path, monkeypatch):
    from handeye.io import textfile
    from handeye.vision import detect

    path = _write(tmp_path / "big.json", pose_json())
    assert handeye.io.load_poses(path).robot_poses.shape == (4, 4, 4)
    monkeypatch.setattr(textfile, "JSON", textfile.Limits("JSON", 1000, 16))
    with pytest.raises(handeye.PoseFileError, match=r"big.json: is \d+\.\d kB, over the 1000-byte limit for JSON"):
        handeye.io.load_poses(path)
    monkeypatch.setattr(textfile, "YAML", dataclasses.replace(textfile.YAML, max_bytes=3 << 20))
    huge = _write(tmp_path / "big.yaml", b"# " + b"x" * (4 << 20) + b"\n")
    with pytest.raises(handeye.PoseFileError, match=r"is 4.0 MiB, over the 3 MiB limit for YAML files; PyYAML is slow"):
        handeye.io.load_poses(huge)
    monkeypatch.setattr(detect, "MAX_IMAGE_BYTES", 100)
    image = _write(tmp_path / "i.png", image_bytes(".png"))
    with pytest.raises(handeye.PoseFileError, match=r"i.png: is 0.\d kB, over the 100-byte limit for image files"):
        read_image(image)
    # The real limits, as docs/file_formats.md states them.
    monkeypatch.undo()
    assert (textfile.JSON.max_bytes, textfile.CSV.max_bytes, textfile.STREAM.max_bytes) == (256 << 20,) * 3
    assert textfile.YAML.max_bytes == 8 << 20 and textfile.MAX_DEPTH == 16 and detect.MAX_IMAGE_BYTES == 512 << 20
    docs = (Path(__file__).resolve().parent.parent / "docs" / "file_formats.md").read_text()
    for stated in ("| JSON, CSV and stream files | 256 MiB |", "| YAML files | 8 MiB |", "| 16 levels |",
                   "| image files | 512 MiB |"):
        assert stated in docs


def test_a_yaml_alias_bomb_is_refused(tmp_path):
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]" for k in range(1, 9)]
    lines += ["units: m", "robot_poses: *a8", "camera_poses: *a8"]
    path = _write(tmp_path / "bomb.yaml", "\n".join(lines).encode())
    with pytest.raises(handeye.PoseFileError, match="aliases that expand to more than"):
        handeye.io.load_poses(path)
    # A few aliases in a small file are fine.
    doc = yaml.safe_load(dumps_yaml({"units": "m", "robot_poses": RIG.robot_poses.tolist(),
                                     "camera_poses": RIG.camera_poses.tolist()}))
    text = dumps_yaml(doc).decode().replace("setup", "x")
    assert handeye.io.load_poses(_write(tmp_path / "ok.yaml", text.encode()), setup="eye_in_hand")


def _write(path: Path, content: bytes) -> Path:
    path.write_bytes(content)
    return path


# -- bags -----------------------------------------------------------------------------------------------

def write_small_bag(path: Path, ros1: bool) -> None:
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from test_rosbag import msgs

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:
        store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    tf, pose = msgs(store)
    writer = Writer1(path) if ros1 else Writer2(path, version=9)
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    with writer:
        c_tf = writer.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=store)
        c_cam = writer.add_connection("/camera/target_pose", "geometry_msgs/msg/PoseStamped", typestore=store)
        for k, (r, c) in enumerate(zip(RIG.robot_poses, RIG.camera_poses)):
            t = 1.0 + 0.1 * k
            writer.write(c_tf, int(t * 1e9), serialize(tf(t, r), "tf2_msgs/msg/TFMessage"))
            writer.write(c_cam, int(t * 1e9) + 1, serialize(pose(t, c), "geometry_msgs/msg/PoseStamped"))


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> Dict[str, Path]:
    root = tmp_path_factory.mktemp("bags")
    write_small_bag(root / "run.bag", ros1=True)
    write_small_bag(root / "run2", ros1=False)
    return {"ros1": root / "run.bag", "ros2": root / "run2"}


def _read_bag(path: Path, tf: bool):
    return (read_bag_poses(path, parent="base_link", child="tool0") if tf
            else read_bag_poses(path, topic="/camera/target_pose"))


@pytest.mark.parametrize("kind", ["ros1", "ros2 database", "ros2 metadata"])
def test_malformed_bags_end_in_a_handeye_error(bags, tmp_path_factory, kind):
    source = bags["ros1" if kind == "ros1" else "ros2"]
    for tf in (True, False):  # the valid bag reads
        check_stream(_read_bag(source, tf))
    work = tmp_path_factory.mktemp("bag")
    if kind == "ros1":
        files = {"run.bag": source.read_bytes()}
    else:
        name = "metadata.yaml" if kind == "ros2 metadata" else next(
            p.name for p in source.iterdir() if p.name != "metadata.yaml")
        files = {name: (source / name).read_bytes()}

    @budget(20)
    @given(content=malformed(next(iter(files.values()))), tf=st.booleans())
    def run(content, tf):
        bag = work / "run.bag" if kind == "ros1" else work / "run2"
        if kind != "ros1":
            shutil.rmtree(bag, ignore_errors=True)
            shutil.copytree(source, bag)
        (bag if kind == "ros1" else bag / next(iter(files))).write_bytes(content)
        result = outcome(f"ROS bag ({kind})", lambda: _read_bag(bag, tf), names=str(work))
        if result is not None:
            check_stream(result)

    run()


# -- KinHEC ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def kinhec_folder(tmp_path_factory) -> Path:
    from test_kinhec_io import stations, write_sequences

    root = write_sequences(tmp_path_factory.mktemp("kinhec") / "data", [stations("t-000000", "eye_in_hand", n=4)])
    assert handeye.io.read_kinhec_sequence(root, "t-000000").robot_poses.shape == (4, 4, 4)
    return root


def check_kinhec(seq) -> None:
    assert seq.robot_poses.shape == seq.camera_poses.shape and seq.robot_poses.shape[1:] == (4, 4)
    assert np.all(np.isfinite(seq.robot_poses)) and np.all(np.isfinite(seq.camera_poses))
    assert np.all(np.isfinite(seq.X)) and np.all(np.isfinite(seq.Y))


def fresh_copy(source: Path, work: Path) -> Path:
    shutil.rmtree(work / "data", ignore_errors=True)
    shutil.copytree(source, work / "data")
    return work / "data"


def read_kinhec(target: str, folder: Path, work: Path) -> None:
    result = outcome(target, lambda: handeye.io.read_kinhec_sequence(folder, "t-000000"), names=str(work))
    if result is not None:
        check_kinhec(result)


def test_malformed_kinhec_files_end_in_a_handeye_error(kinhec_folder, tmp_path_factory):
    work = tmp_path_factory.mktemp("kinhec-work")
    files = sorted(p.relative_to(kinhec_folder) for p in kinhec_folder.rglob("*.parquet"))

    @budget(15)
    @given(which=st.sampled_from(files), data=st.data())
    def run(which, data):
        folder = fresh_copy(kinhec_folder, work)
        (folder / which).write_bytes(data.draw(malformed((kinhec_folder / which).read_bytes())))
        read_kinhec("KinHEC sequence (Parquet bytes)", folder, work)

    run()


def test_adversarial_kinhec_index_values_end_in_a_handeye_error(kinhec_folder, tmp_path_factory):
    import pyarrow as pa
    import pyarrow.parquet as pq

    work = tmp_path_factory.mktemp("kinhec-index")
    index = pq.read_table(kinhec_folder / "sequences.parquet")
    row = index.to_pylist()[0]
    specials = st.one_of(SCALARS, st.sampled_from(["{", "[" * 40, '{"scale_per_frame": [0, -1]}', "../x.parquet",
                                                   "robot/none.parquet", -1, 10**6, float("nan")]))

    @budget(25)
    @given(changes=st.dictionaries(st.sampled_from(sorted(row)), specials, min_size=1, max_size=3))
    def run(changes):
        folder = fresh_copy(kinhec_folder, work)
        changed = {**row, **changes}
        # Each changed column becomes a string column (pyarrow then stores any value as text), or
        # keeps its type where the value fits it.
        columns = {}
        for k, v in changed.items():
            try:
                columns[k] = pa.array([v], type=index.schema.field(k).type) if k not in changes else pa.array([v])
            except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError, TypeError):
                columns[k] = pa.array([str(v)])
        pq.write_table(pa.table(columns), folder / "sequences.parquet")
        read_kinhec("KinHEC sequence (index values)", folder, work)

    run()


def test_the_kinhec_reader_without_pyarrow_is_a_handeye_error(monkeypatch, kinhec_folder):
    import builtins

    real_import = builtins.__import__

    def no_pyarrow(name, *args, **kwargs):
        if name.startswith("pyarrow"):
            raise ImportError("no pyarrow")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    with pytest.raises(handeye.InvalidInputError, match="needs pyarrow"):
        handeye.io.read_kinhec_sequence(kinhec_folder, "t-000000")


def test_json_text_in_kinhec_columns_is_checked(kinhec_folder, tmp_path):
    import pyarrow.parquet as pq

    shutil.copytree(kinhec_folder, tmp_path / "data")
    index = pq.read_table(kinhec_folder / "sequences.parquet")
    for column, text, needle in [("extra_json", "{", "column extra_json, line 1: is not valid JSON"),
                                 ("config_json", "[" * 40, "column config_json, line 1: nests lists"),
                                 ("extra_json", "[1]", "is not a JSON object")]:
        i = index.schema.get_field_index(column)
        pq.write_table(index.set_column(i, column, [[text]]), tmp_path / "data" / "sequences.parquet")
        with pytest.raises(handeye.PoseFileError, match=needle):
            handeye.io.read_kinhec_sequence(tmp_path / "data", "t-000000")


def test_image_folders_sort_any_file_names(tmp_path):
    """Natural order (2 before 10) for every name a folder may hold: digit runs compare as numbers
    (also Unicode ones), other characters, such as a superscript two, as text."""
    from handeye.vision.pairing import images_in

    names = ["10.png", "2.png", "a\u00b2b.png", "1\u00b2.png", "1\u00b22.png", "\u0663.png", "x.png"]
    for name in names:
        (tmp_path / name).write_bytes(b"")
    # ("1\u00b22" once failed: the superscript is no decimal digit, but str.isdigit said it was)
    assert [p.name for p in images_in(tmp_path)] == ["1\u00b22.png", "1\u00b2.png", "2.png", "\u0663.png", "10.png",
                                                     "a\u00b2b.png", "x.png"]
