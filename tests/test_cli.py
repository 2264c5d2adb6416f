"""The `handeye` command, end to end: the installed console script and `python -m handeye`."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import handeye
import numpy as np
import pytest
from posefiles import shuffled_columns, write_csv, write_json
from rigs import frobenius, make_rig
from scipy.spatial.transform import Rotation


def console_script() -> str:
    found = shutil.which("handeye")
    if found is None:
        candidate = Path(sys.executable).parent / "handeye"
        assert candidate.exists(), "the handeye console script is not installed next to the interpreter"
        found = str(candidate)
    return found


ENTRY_POINTS = {
    "module": lambda: [sys.executable, "-m", "handeye"],
    "script": lambda: [console_script()],
}


def run(args, entry="module", cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(ENTRY_POINTS[entry]() + [str(a) for a in args], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


@pytest.fixture(params=sorted(ENTRY_POINTS))
def entry(request):
    return request.param


def assert_clean_failure(proc, code=1):
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert "Traceback" not in proc.stdout


def test_console_script_is_the_installed_command():
    path = Path(console_script())
    assert path.exists()
    assert path.parent == Path(sys.executable).parent or shutil.which("handeye") == str(path)


def test_example(entry, tmp_path):
    proc = run(["calibrate", "--example"], entry, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "within" in proc.stdout
    assert "OUTSIDE" not in proc.stdout
    assert "base_T_camera" in proc.stdout
    assert "Traceback" not in proc.stderr


def test_example_json(entry, moveit_reference, tmp_path):
    proc = run(["calibrate", "--example", "--format", "json"], entry, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)  # exactly one JSON document on stdout
    assert isinstance(out, dict)
    X = np.array(out["X"], dtype=float)
    assert X.shape == (4, 4)
    assert len(out["X"]) == 4 and all(len(row) == 4 for row in out["X"])
    rot, trans = handeye.transform_difference(X, moveit_reference["X"])
    assert rot < 0.5 and trans < 2.0
    assert out["setup"] == "eye_to_hand"
    assert out["method"] == "robust" and out["robust"]["inner_method"] == "daniilidis"
    assert out["robust"]["pose_inliers"] == [True] * 50
    assert out["n_poses"] == 50 and out["n_motions"] == 1225
    assert out["reference"]["rotation_deg"] == pytest.approx(rot, abs=1e-9)
    assert out["reference"]["translation_mm"] == pytest.approx(trans, abs=1e-9)
    # The output is a Calibration document.
    cal = handeye.Calibration.from_dict(out)
    assert np.array_equal(cal.X, X)


def test_example_json_compact(tmp_path):
    proc = run(["calibrate", "--example", "--format", "json", "--compact"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.strip().splitlines()) == 1
    assert np.array(json.loads(proc.stdout)["X"]).shape == (4, 4)


@pytest.mark.parametrize("kind", ["json", "csv"])
@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_calibrate_file_zhang_consecutive(tmp_path, entry, kind, setup):
    rig = make_rig(31, 7, setup)
    path = tmp_path / f"poses.{kind}"
    if kind == "json":
        write_json(path, rig, "mm")
    else:
        write_csv(path, rig, columns=shuffled_columns())
    proc = run(["calibrate", path, "--method", "zhang", "--pairs", "consecutive", "--format", "json"], entry,
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["method"] == "zhang"
    assert out["setup"] == setup
    assert out["n_poses"] == 7
    assert out["n_motions"] == 6
    assert out["motion_pairs"] == [[i, i + 1] for i in range(6)]
    assert isinstance(out["iterations"], int)
    assert out["source"] == str(path)
    assert frobenius(np.array(out["X"]), rig.X) < 1e-9


@pytest.mark.parametrize("kind", ["json", "csv"])
def test_calibrate_file_text_output(tmp_path, kind):
    rig = make_rig(32, 6, "eye_in_hand")
    path = tmp_path / f"poses.{kind}"
    (write_json if kind == "json" else write_csv)(path, rig)
    proc = run(["calibrate", path, "--method", "zhang", "--pairs", "consecutive"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "flange_T_camera" in proc.stdout
    assert "zhang" in proc.stdout
    assert "5 motions" in proc.stdout
    t = rig.X[:3, 3] * 1000
    assert f"x {t[0]:+.3f}" in proc.stdout


def test_setup_option_overrides_the_file(tmp_path):
    rig = make_rig(33, 6, "eye_to_hand")
    path = write_json(tmp_path / "p.json", rig, setup=False)
    proc = run(["calibrate", path, "--setup", "eye_to_hand", "--format", "json"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert frobenius(np.array(json.loads(proc.stdout)["X"]), rig.X) < 1e-9


def test_file_without_setup_needs_the_option(tmp_path, entry):
    rig = make_rig(34, 6, "eye_in_hand")
    path = write_json(tmp_path / "nosetup.json", rig, setup=False)
    proc = run(["calibrate", path], entry, cwd=tmp_path)
    assert proc.returncode != 0
    assert "--setup" in proc.stderr
    assert "nosetup.json" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_csv_without_units_needs_the_option(tmp_path):
    rig = make_rig(35, 6, "eye_in_hand")
    path = write_csv(tmp_path / "nounits.csv", rig)
    path.write_text("\n".join(ln for ln in path.read_text().splitlines() if not ln.startswith("# units")) + "\n")
    proc = run(["calibrate", path], cwd=tmp_path)
    assert_clean_failure(proc)
    assert "units" in proc.stderr
    ok = run(["calibrate", path, "--units", "m", "--format", "json"], cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    assert frobenius(np.array(json.loads(ok.stdout)["X"]), rig.X) < 1e-9


@pytest.mark.parametrize("content, name", [
    ('{"units": "m", "robot_poses": [', "broken.json"),
    ('{"units": "m", "robot_poses": [[[1, 0, 0, 0]]], "camera_poses": []}', "shape.json"),
    ("# units: m\nrobot_x,robot_y\n1,2\n", "columns.csv"),
])
def test_malformed_file(tmp_path, entry, content, name):
    path = tmp_path / name
    path.write_text(content)
    proc = run(["calibrate", path, "--setup", "eye_in_hand"], entry, cwd=tmp_path)
    assert_clean_failure(proc, 1)
    assert proc.stderr.startswith("handeye: error:")
    assert str(path) in proc.stderr
    assert proc.stdout == ""


def test_degenerate_data_is_a_clean_error(tmp_path):
    rig = make_rig(36, 2, "eye_in_hand")
    path = write_json(tmp_path / "two.json", rig)
    proc = run(["calibrate", path], cwd=tmp_path)
    assert_clean_failure(proc, 1)
    assert proc.stderr.startswith("handeye: error:")
    assert "3" in proc.stderr


def test_missing_file_is_a_clean_error(tmp_path):
    proc = run(["calibrate", tmp_path / "absent.json", "--setup", "eye_in_hand"], cwd=tmp_path)
    assert_clean_failure(proc, 1)
    assert "absent.json" in proc.stderr


def test_no_file_and_no_example(tmp_path):
    proc = run(["calibrate"], cwd=tmp_path)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert "--example" in proc.stderr


def test_methods(entry, tmp_path):
    proc = run(["methods"], entry, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for name in handeye.METHODS:
        assert name in proc.stdout
    names = [line.split()[0] for line in proc.stdout.splitlines() if line.strip()]
    assert names == list(handeye.METHODS)


def test_unknown_method_is_refused_by_the_parser(tmp_path):
    proc = run(["calibrate", "--example", "--method", "tsai"], cwd=tmp_path)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "daniilidis" in proc.stderr


def test_version(tmp_path):
    proc = run(["--version"], cwd=tmp_path)
    assert proc.returncode == 0
    assert handeye.__version__ in proc.stdout


# ---------------------------------------------------------------- handeye bench

REPO = Path(__file__).resolve().parent.parent
BENCHMARKS = REPO / "benchmarks"
#: A benchmark whose --quick run takes about 2 s and writes nothing (synthetic data only).
QUICK_BENCHMARK = "accuracy_vs_opencv"


@pytest.fixture
def checkout():
    if not (BENCHMARKS / "_common.py").is_file():
        pytest.skip("not a source checkout: no benchmarks/ next to tests/")
    return REPO


def expected_benchmarks():
    return sorted(p.stem for p in BENCHMARKS.glob("*.py") if not p.name.startswith("_"))


def test_bench_lists_the_benchmarks(entry, checkout):
    proc = run(["bench"], entry, cwd=checkout)
    assert proc.returncode == 0, proc.stderr
    listed = [line.split()[0] for line in proc.stdout.splitlines()[1:] if line.strip()]
    assert listed == expected_benchmarks()
    assert "_common" not in proc.stdout and "_kinhec" not in proc.stdout
    from handeye.cli import benchmark_scripts
    for name, first_line in benchmark_scripts(BENCHMARKS).items():
        assert first_line, f"benchmarks/{name}.py has no docstring"
        assert any(line.split()[0] == name and line.rstrip().endswith(first_line.rstrip())
                   for line in proc.stdout.splitlines()[1:] if line.strip())


def test_bench_unknown_name(checkout):
    proc = run(["bench", "no_such_benchmark", "--quick"], cwd=checkout)
    assert_clean_failure(proc, 2)
    assert proc.stderr.startswith("handeye: error: unknown benchmark 'no_such_benchmark'")
    for name in expected_benchmarks():
        assert name in proc.stderr
    assert proc.stdout == ""
    proc = run(["bench", "_common"], cwd=checkout)  # the shared helpers are not a benchmark
    assert_clean_failure(proc, 2)


def test_bench_runs_a_quick_benchmark(checkout):
    proc = run(["bench", QUICK_BENCHMARK, "--quick"], cwd=checkout)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "(--quick)" in proc.stdout  # the flag reached the script
    assert "Traceback" not in proc.stderr


def test_bench_passes_arguments_and_exit_code_through(tmp_path, monkeypatch, capfd):
    from handeye import cli

    folder = tmp_path / "benchmarks"
    folder.mkdir()
    (folder / "_common.py").write_text('"""Shared helpers."""\n')
    (folder / "echo.py").write_text('"""Prints its arguments.\n\nMore text."""\nimport json, sys\n'
                                    'print(json.dumps(sys.argv[1:]))\nsys.exit(3)\n')
    monkeypatch.setattr(cli, "benchmark_folders", lambda: [tmp_path / "elsewhere", folder])
    assert cli.main(["bench"]) == 0
    out = capfd.readouterr().out
    assert "echo" in out and "Prints its arguments." in out and "More text" not in out and "_common" not in out
    assert cli.main(["bench", "echo", "--quick", "-n", "3", "--help", "x y"]) == 3
    assert json.loads(capfd.readouterr().out) == ["--quick", "-n", "3", "--help", "x y"]
    assert cli.main(["bench", "echo.py"]) == 3


def test_bench_without_a_checkout_is_a_clear_error(tmp_path, monkeypatch, capsys):
    from handeye import cli

    monkeypatch.setattr(cli, "benchmark_folders", lambda: [tmp_path / "benchmarks"])
    assert cli.main(["bench", QUICK_BENCHMARK]) == 1
    err = capsys.readouterr().err
    assert err.startswith("handeye: error: no benchmarks folder found")
    assert "source checkout" in err and str(tmp_path / "benchmarks") in err


def test_streams_in_exports_and_report_out(tmp_path):
    """Unsynchronised streams paired by time, then X exported in every format and a report."""
    from test_timesync import streams

    robot, camera, _ = streams(0.02, seed=5)

    def write(path, s):
        rows = []
        for t, m in zip(s.times, s.poses):
            q = Rotation.from_matrix(m[:3, :3]).as_quat()
            rows.append(" ".join(f"{v:.12g}" for v in [t, *m[:3, 3], *q]))
        path.write_text("\n".join(rows) + "\n")
    write(tmp_path / "robot.txt", robot)
    write(tmp_path / "camera.txt", camera)
    out = subprocess.run(
        [sys.executable, "-m", "handeye", "calibrate", "--robot-stream", str(tmp_path / "robot.txt"),
         "--camera-stream", str(tmp_path / "camera.txt"), "--stream-units", "m", "--setup", "eye_in_hand",
         "--every", "5", "--export", str(tmp_path / "x.urdf"), "--export", str(tmp_path / "x.yaml"),
         "--export", str(tmp_path / "cmd.txt:ros2"), "--parent-frame", "flange", "--report",
         str(tmp_path / "r.html"), "--format", "json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "time offset +0.02" in json.loads(out.stdout)["source"]
    assert '<parent link="flange"/>' in (tmp_path / "x.urdf").read_text()
    assert (tmp_path / "cmd.txt").read_text().startswith("ros2 run tf2_ros static_transform_publisher")
    assert "<svg" in (tmp_path / "r.html").read_text()
    missing = subprocess.run([sys.executable, "-m", "handeye", "calibrate", "--robot-stream", "r.txt",
                              "--camera-stream", "c.txt", "--setup", "eye_in_hand"],
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode != 0 and "--stream-units" in missing.stderr


def test_repeated_stream_stamps_are_noted_on_stderr(tmp_path, capsys):
    """A stream with repeated stamps calibrates; the note says what was merged (issue 14, item 6)."""
    from handeye import cli
    from test_timesync import streams

    robot, camera, x = streams(0.02, seed=5)
    lines = {}
    for name, s in (("robot", robot), ("camera", camera)):
        rows = [" ".join(f"{v:.12g}" for v in [t, *m[:3, 3], *Rotation.from_matrix(m[:3, :3]).as_quat()])
                for t, m in zip(s.times, s.poses)]
        lines[name] = rows
    robot_rows = [r for k, r in enumerate(lines["robot"]) for _ in range(2 if k % 100 == 1 else 1)]
    (tmp_path / "robot.txt").write_text("\n".join(robot_rows) + "\n")
    (tmp_path / "camera.txt").write_text("\n".join(lines["camera"]) + "\n")
    code = cli.main(["calibrate", "--robot-stream", str(tmp_path / "robot.txt"), "--camera-stream",
                     str(tmp_path / "camera.txt"), "--stream-units", "m", "--setup", "eye_in_hand", "--time-offset",
                     "0.02", "--every", "5", "--method", "daniilidis", "--format", "json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    repeats = len(robot_rows) - len(lines["robot"])
    assert repeats == 10
    assert f"handeye: note: {tmp_path / 'robot.txt'}: {repeats} rows repeating the time stamp and pose of another " \
           "dropped\n" in err
    assert str(tmp_path / "camera.txt") not in err  # no note for a stream without repeats
    assert handeye.transform_difference(np.array(json.loads(out)["X"]), x)[0] < 0.05


def test_calibrate_from_board_images(tmp_path):
    """The real ChArUco recording (tests/data/test_set_charuco) from images to X on the command line."""
    data = Path(__file__).resolve().parent / "data" / "test_set_charuco"
    out = subprocess.run(
        [sys.executable, "-m", "handeye", "calibrate", "--images", str(data / "images"), "--robot-poses",
         str(data / "cal_data.yaml"), "--board", "charuco:5x7:0.036195:0.018256:DICT_6X6_250", "--intrinsics",
         str(data / "cal_data.yaml"), "--setup", "eye_to_hand", "--format", "json",
         "--export", str(tmp_path / "x.json")], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    x = np.array(json.loads(out.stdout)["X"])
    # The same answer as the Python API's default on the same files.
    from handeye.vision import calibrate_from_images
    from handeye.vision.pairing import image_pose_pairs

    paths, robot = image_pose_pairs(data / "cal_data.yaml", data / "images")
    ref, _ = calibrate_from_images(paths, robot, "charuco:5x7:0.036195:0.018256:DICT_6X6_250",
                                   data / "cal_data.yaml", setup="eye_to_hand")
    rot, trans = handeye.transform_difference(x, ref.X)
    assert rot < 1e-6 and trans < 1e-5, (rot, trans)
    assert json.loads(out.stdout)["reprojection"]["intrinsics_refined"]
    assert np.allclose(json.loads((tmp_path / "x.json").read_text())["matrix"], x)
    bad = subprocess.run([sys.executable, "-m", "handeye", "calibrate", "--images", str(data / "images"),
                          "--robot-poses", str(data / "cal_data.yaml"), "--setup", "eye_to_hand"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode != 0 and "--board" in bad.stderr
