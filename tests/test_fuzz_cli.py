"""The command line over a corpus of malformed files (issue 19): `calibrate`, `doctor` and `report`
end each with exit status 1 and exactly one `handeye: error:` line, no traceback, nothing written;
and the last guard: an exception that is not a HandEyeError is an internal error, exit status 3.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import handeye
import pytest
from fuzzing import record
from posefiles import COLUMNS, csv_lines
from rigs import make_rig
from test_fuzz_readers import cal_data, image_bytes, pose_yaml, stream_text

pytestmark = pytest.mark.fuzz

RIG = make_rig(5, 6, "eye_in_hand")
VALID_JSON = json.dumps({"units": "m", "setup": "eye_in_hand", "robot_poses": RIG.robot_poses.tolist(),
                         "camera_poses": RIG.camera_poses.tolist()})


def _json_with(**changes) -> bytes:
    doc = json.loads(VALID_JSON)
    doc.update(changes)
    return json.dumps(doc).encode()


def _nan_pose() -> list:
    robot = RIG.robot_poses.tolist()
    robot[2][0][1] = float("nan")
    return robot


def _huge_translation() -> list:
    robot = RIG.robot_poses.tolist()
    robot[1][0][3] = 1e308
    return robot


ALIAS_BOMB = "\n".join(["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
                       + [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]" for k in range(1, 9)]
                       + ["units: m", "robot_poses: *a8", "camera_poses: *a8"]).encode()
CSV_HEADER = b"# units: m\n" + ",".join(COLUMNS).encode() + b"\n"

#: Pose files that every pose-file command must refuse, one per kind of damage.
POSE_FILES = {
    "random.json": bytes(random.Random(19).randrange(256) for _ in range(400)),
    "empty.json": b"",
    "truncated.json": VALID_JSON[: len(VALID_JSON) // 2].encode(),
    "nan.json": _json_with(robot_poses=_nan_pose()),
    "1e308.json": _json_with(robot_poses=_huge_translation()),
    "wrong_types.json": _json_with(units=["m"], camera_poses={"a": 1}),
    "big_integer.json": VALID_JSON.replace("1.0", "1" + "0" * 5000, 1).encode(),
    "deep.json": b"[" * 100000 + b"]" * 100000,
    "utf16_no_bom.json": VALID_JSON.encode("utf-16-le"),
    "control.json": VALID_JSON.replace(",", ",\x1b", 1).encode(),
    "moveit_shape.json": json.dumps([[[1, 2]]]).encode(),
    "binary.csv": b"# units: m\n\x00\x01\x02\xff" * 20,
    "latin1.csv": "# units: m\n# setup: \u00e9\n".encode("latin-1") + CSV_HEADER,
    "huge_field.csv": CSV_HEADER + b"1" * 200000 + b"\n",
    "bad_number.csv": "\n".join(csv_lines(RIG)).replace("0.", "x.", 1).encode(),
    "deep.yaml": b"- " * 5000 + b"1\n",
    "alias_bomb.yaml": ALIAS_BOMB,
    "bad_syntax.yaml": b"units: m\nrobot_poses: [[1, 2\n  camera: {",
    "big_integer.yaml": b"units: m\nrobot_poses: " + b"9" * 5000 + b"\ncamera_poses: []\n",
    "deep.samples": b"samples: " + b"[" * 5000,
    "unknown.txt": b"1 2 3",
}
#: The ones doctor and report also run on (one per format and kind of damage; every pose file
#: goes through calibrate, and all three commands share the same reading code).
ALSO_DOCTOR_AND_REPORT = ("nan.json", "deep.json", "utf16_no_bom.json", "huge_field.csv", "alias_bomb.yaml",
                          "deep.samples")
GOOD_STREAM = stream_text()
#: Stream files given as --robot-stream (the camera stream is valid).
STREAMS = {
    "utf16.txt": GOOD_STREAM.decode().encode("utf-16-le"),
    "binary.txt": bytes(range(256)) * 4,
    "backwards.txt": b"2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n3 0 0 0 0 0 0 1\n",
    "nan.txt": b"0 0 0 0 0 0 0 1\nnan 0 0 0 0 0 0 1\n",
    "long_line.txt": b"1" * 1_000_000 + b"\n",
}


def run(args, cwd) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "HANDEYE_DEBUG"}
    return subprocess.run([sys.executable, "-m", "handeye", *map(str, args)], capture_output=True, text=True,
                          timeout=300, cwd=cwd, env=env)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> dict:
    """Every malformed input with the commands that read it: {label: argv}."""
    root = tmp_path_factory.mktemp("corpus")
    for name, content in {**POSE_FILES, **STREAMS}.items():
        (root / name).write_bytes(content)
    (root / "good_stream.txt").write_bytes(GOOD_STREAM)
    (root / "junk.bag").write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)))
    (root / "empty_bag").mkdir()
    images = root / "images"
    images.mkdir()
    (root / "poses").mkdir()
    for k in range(2):
        (images / f"{k}.png").write_bytes(image_bytes(".png"))
        (root / "poses" / f"{k}.yaml").write_bytes(pose_yaml(RIG.robot_poses[k]))
    (root / "cal_data.yaml").write_bytes(cal_data())
    (root / "deep_cal_data.yaml").write_bytes(b"data: " + b"[" * 5000)
    (root / "binary_robot.json").write_bytes(b"\x89PNG\x00\x00")
    (root / "nan_robot.json").write_bytes(json.dumps({"units": "m", "robot_poses": _nan_pose()[:2]}).encode())
    (root / "utf16_intrinsics.yaml").write_bytes("fx: 600\nfy: 600\ncx: 320\ncy: 240\n".encode("utf-16-le"))
    (root / "deep_intrinsics.json").write_bytes(b'{"K": ' + b"[" * 3000)
    out = root / "out"
    out.mkdir()
    cases = {}
    for name in POSE_FILES:
        f = root / name
        cases[f"calibrate {name}"] = ["calibrate", f, "--setup", "eye_in_hand", "--export", out / "x.json",
                                      "--export", out / "x.urdf", "--report", out / "r.html"]
        if name in ALSO_DOCTOR_AND_REPORT:
            cases[f"doctor {name}"] = ["doctor", f, "--setup", "eye_in_hand"]
            cases[f"report {name}"] = ["report", f, "--setup", "eye_in_hand", "-o", out / "report.html"]
    for name in STREAMS:
        cases[f"calibrate --robot-stream {name}"] = [
            "calibrate", "--robot-stream", root / name, "--camera-stream", root / "good_stream.txt",
            "--stream-units", "m", "--setup", "eye_in_hand", "--export", out / "x.json", "--report", out / "r.html"]
    for spec in (f"{root / 'junk.bag'}#/camera/pose", f"{root / 'junk.bag'}#tf:base_link:tool0",
                 f"{root / 'empty_bag'}#/camera/pose"):
        cases[f"calibrate --robot-stream {Path(spec).name}"] = [
            "calibrate", "--robot-stream", spec, "--camera-stream", root / "good_stream.txt", "--stream-units", "m",
            "--setup", "eye_in_hand", "--export", out / "x.json"]
    board = ["--board", "chessboard:9x6:0.025", "--setup", "eye_to_hand", "--export", out / "x.json",
             "--report", out / "r.html"]
    for poses in ("deep_cal_data.yaml", "binary_robot.json", "nan_robot.json"):
        cases[f"calibrate --robot-poses {poses}"] = ["calibrate", "--images", images, "--robot-poses",
                                                     root / poses, *board]
    for intrinsics in ("utf16_intrinsics.yaml", "deep_intrinsics.json"):
        cases[f"calibrate --intrinsics {intrinsics}"] = ["calibrate", "--images", images, "--robot-poses",
                                                         root / "cal_data.yaml", "--intrinsics", root / intrinsics,
                                                         *board]
    return {"root": root, "out": out, "cases": cases}


def test_every_command_refuses_the_malformed_corpus_cleanly(corpus):
    """Exit status 1, one `handeye: error:` line naming the input, no traceback, nothing on
    stdout, nothing written. The corpus runs two commands at a time."""
    cases = corpus["cases"]
    with ThreadPoolExecutor(max_workers=2) as pool:
        procs = dict(zip(cases, pool.map(lambda argv: run(argv, corpus["root"]), cases.values())))
    problems = []
    for label, proc in procs.items():
        errors = [line for line in proc.stderr.splitlines() if line.startswith("handeye: error:")]
        if (proc.returncode != 1 or len(errors) != 1 or "Traceback" in proc.stderr or "internal error" in proc.stderr
                or proc.stdout):
            problems.append(f"{label}: exit {proc.returncode}\nstdout: {proc.stdout[-500:]}\nstderr: "
                            f"{proc.stderr[-1500:]}")
        elif str(corpus["root"]) not in errors[0] and not errors[0].startswith("handeye: error: robot_poses["):
            # (values a reader cannot judge, e.g. a translation of 1e308 m, are refused by calibrate)
            problems.append(f"{label}: the error does not name the input: {errors[0]}")
    for _ in procs:
        record("command line (malformed corpus, subprocess)", "exit status 1")
    written = sorted(p.name for p in corpus["out"].iterdir())
    assert not problems, f"{len(problems)} of {len(procs)} runs:\n\n" + "\n\n".join(problems)
    assert written == [], f"files written despite the errors: {written}"
    assert len(procs) >= 45


def test_an_internal_error_is_reported_as_one_with_exit_status_3(tmp_path, monkeypatch, capsys):
    from handeye import cli

    path = tmp_path / "p.json"
    path.write_text(VALID_JSON)

    def broken(*args, **kwargs):
        raise KeyError("oops")

    monkeypatch.setattr(cli, "load_poses", broken)
    monkeypatch.delenv("HANDEYE_DEBUG", raising=False)
    assert cli.main(["calibrate", str(path)]) == 3
    err = capsys.readouterr().err
    assert err == ("handeye: internal error: KeyError: 'oops' (please report this with the command and the file)\n")
    monkeypatch.setenv("HANDEYE_DEBUG", "1")
    assert cli.main(["doctor", str(path)]) == 3
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and 'raise KeyError("oops")' in err
    assert err.rstrip().endswith("(please report this with the command and the file)")
    # A HandEyeError stays one error line, exit status 1, traceback or not.
    monkeypatch.setattr(cli, "load_poses", lambda *a, **k: (_ for _ in ()).throw(handeye.PoseFileError("f", "", "x")))
    assert cli.main(["calibrate", str(path)]) == 1
    assert capsys.readouterr().err == "handeye: error: f: x\n"


def test_the_library_s_internal_error_is_reported_as_a_bug_with_exit_status_3(tmp_path, monkeypatch, capsys):
    # handeye.InternalError (Error::Internal in the core) is a HandEyeError, but not bad input.
    from handeye import cli

    path = tmp_path / "p.json"
    path.write_text(VALID_JSON)
    text = "internal error: daniilidis produced a non-finite X; this is a bug in handeye, please report it"

    def broken(*args, **kwargs):
        raise handeye.InternalError(text)

    monkeypatch.setattr(cli, "calibrate", broken)
    monkeypatch.delenv("HANDEYE_DEBUG", raising=False)
    assert cli.main(["calibrate", str(path)]) == 3
    assert capsys.readouterr().err == f"handeye: {text} (the command and the file reproduce it)\n"
    error = handeye.InternalError(text)
    assert isinstance(error, handeye.HandEyeError) and isinstance(error, RuntimeError)
    assert not isinstance(error, (handeye.InvalidInputError, handeye.DegenerateMotionError, ValueError))


def test_the_installed_command_exits_3_on_an_internal_error(tmp_path):
    """The same through a real process (the console entry point's exit status)."""
    path = tmp_path / "p.json"
    path.write_text(VALID_JSON)
    code = ("import sys\nimport handeye.cli as cli\n"
            "def boom(*a, **k):\n    raise ZeroDivisionError('division by zero')\n"
            "cli.load_poses = boom\nsys.exit(cli.main(sys.argv[1:]))\n")
    for debug in ("", "1"):
        env = {**os.environ, "HANDEYE_DEBUG": debug}
        proc = subprocess.run([sys.executable, "-c", code, "calibrate", str(path)], capture_output=True, text=True,
                              timeout=120, env=env)
        assert proc.returncode == 3, proc.stderr
        assert proc.stderr.splitlines()[-1] == ("handeye: internal error: ZeroDivisionError: division by zero "
                                                "(please report this with the command and the file)")
        assert ("Traceback" in proc.stderr) == bool(debug)


def test_a_closed_pipe_on_stdout_is_not_an_error(tmp_path):
    """`handeye ... | head -1`: the reader goes away; the command stops quietly (status 141)."""
    proc = subprocess.Popen([sys.executable, "-m", "handeye", "methods"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 141, err
    assert b"Traceback" not in err and b"internal error" not in err
