"""The runnable examples of the docs: every fenced block whose info string is exactly `python`, in
order, in one namespace per file (blocks marked otherwise, such as `python ros2`, need a robot and
are shown, not run)."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import handeye
import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"
FILES = ["streaming.md", "next_pose.md"]
FENCE = re.compile(r"^```([^\n]*)\n(.*?)^```", re.M | re.S)


def blocks(path: Path):
    return [(info.strip(), code) for info, code in FENCE.findall(path.read_text(encoding="utf-8"))]


@pytest.mark.parametrize("name", FILES)
def test_the_examples_run(name, capsys):
    found = blocks(DOCS / name)
    runnable = [code for info, code in found if info == "python"]
    assert runnable, f"{name} has no runnable example"
    namespace: dict = {"__name__": f"docs_{name}"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        for k, code in enumerate(runnable):
            exec(compile(code, f"{name} example {k + 1}", "exec"), namespace)
    assert capsys.readouterr().out  # they print what they show


def test_the_ros2_snippet_is_there_and_compiles():
    snippets = [code for info, code in blocks(DOCS / "streaming.md") if info == "python ros2"]
    assert len(snippets) == 1
    compile(snippets[0], "streaming.md ROS 2 snippet", "exec")
    assert "handeye.Calibrator" in snippets[0] and "lookup_transform" in snippets[0]
