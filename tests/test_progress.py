"""handeye.progress on a stream that is not a terminal (a line per tenth, a final line, silence with
HANDEYE_PROGRESS=0, unknown totals), and benchmarks/run_all.py's list of studies."""

from __future__ import annotations

import importlib.util
import io
import subprocess
import sys
from pathlib import Path

import pytest
from handeye.progress import Progress, progress

REPO = Path(__file__).resolve().parent.parent
BENCHMARKS = REPO / "benchmarks"


def lines_of(stream: io.StringIO) -> list:
    return stream.getvalue().splitlines()


def test_a_line_per_tenth_and_none_after(monkeypatch):
    monkeypatch.delenv("HANDEYE_PROGRESS", raising=False)
    out = io.StringIO()
    assert list(progress(range(20), label="work", stream=out)) == list(range(20))
    lines = lines_of(out)
    assert len(lines) == 10  # 2/20, 4/20, ..., 20/20; closing adds nothing after 100%
    assert [line.split()[1] for line in lines] == [f"{k}/20" for k in range(2, 21, 2)]
    assert all(line.startswith("work: ") for line in lines)
    assert "(10%," in lines[0] and "left" in lines[0]
    assert "(100%," in lines[-1] and "left" not in lines[-1]
    assert "\r" not in out.getvalue() and "\033" not in out.getvalue()


def test_fewer_steps_than_tenths_and_a_final_line_when_stopped_early(monkeypatch):
    monkeypatch.delenv("HANDEYE_PROGRESS", raising=False)
    out = io.StringIO()
    list(progress([1, 2, 3], label="three", stream=out))
    assert [line.split()[1] for line in lines_of(out)] == ["1/3", "2/3", "3/3"]
    out = io.StringIO()
    with Progress(10, "early", stream=out) as bar:
        for _ in range(4):
            bar.update()
    lines = lines_of(out)
    assert [line.split()[1] for line in lines] == ["1/10", "2/10", "3/10", "4/10", "4/10"]  # the last on close
    out = io.StringIO()
    with Progress(100, "steps", stream=out) as bar:
        bar.update(55)
    assert [line.split()[1] for line in lines_of(out)] == ["55/100", "55/100"]


def test_silent_with_handeye_progress_0(monkeypatch):
    monkeypatch.setenv("HANDEYE_PROGRESS", "0")
    out = io.StringIO()
    assert list(progress(range(50), label="quiet", stream=out)) == list(range(50))
    with Progress(None, "quiet", stream=out) as bar:
        bar.update()
    assert out.getvalue() == ""
    monkeypatch.setenv("HANDEYE_PROGRESS", "1")
    out = io.StringIO()
    list(progress(range(5), stream=out))
    assert len(lines_of(out)) == 5


def test_unknown_total_reports_the_count_once_at_the_end(monkeypatch):
    monkeypatch.delenv("HANDEYE_PROGRESS", raising=False)
    out = io.StringIO()
    items = list(progress((k for k in range(7)), label="gen", stream=out))
    assert items == list(range(7))
    lines = lines_of(out)
    assert len(lines) == 1 and lines[0].startswith("gen: 7 done, ")
    out = io.StringIO()
    list(progress([], label="empty", stream=out))  # a total of 0 behaves like an unknown one
    assert lines_of(out)[0].startswith("empty: 0 done")


def test_writes_to_stderr_by_default(monkeypatch, capsys):
    monkeypatch.delenv("HANDEYE_PROGRESS", raising=False)
    list(progress(range(3), label="default"))
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.splitlines()[-1].startswith("default: 3/3")


# ---------------------------------------------------------------- benchmarks/run_all.py

@pytest.fixture
def run_all():
    if not (BENCHMARKS / "run_all.py").is_file():
        pytest.skip("not a source checkout: no benchmarks/ next to tests/")
    pytest.importorskip("cv2")  # benchmarks/_common.py imports it
    sys.path.insert(0, str(BENCHMARKS))
    try:
        spec = importlib.util.spec_from_file_location("run_all", BENCHMARKS / "run_all.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(BENCHMARKS))
    return module


def test_run_all_help(run_all):
    proc = subprocess.run([sys.executable, str(BENCHMARKS / "run_all.py"), "--help"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "--only" in proc.stdout and "--skip" in proc.stdout
    proc = subprocess.run([sys.executable, str(BENCHMARKS / "run_all.py"), "--only", "no_such_study"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "unknown studies no_such_study" in proc.stderr


def test_run_all_runs_every_study(run_all):
    from handeye.cli import benchmark_scripts

    scripts = set(benchmark_scripts(BENCHMARKS))
    # Not studies: this runner, the helpers (_kinhec), and seed 000's SQP baseline (a library module).
    studies = {name for name in scripts if not name.startswith("_")} - {"run_all", "sqp_baseline"}
    assert sorted(run_all.STUDIES) == sorted(studies)
    assert len(set(run_all.STUDIES)) == len(run_all.STUDIES)
