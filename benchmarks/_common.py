"""Pieces shared by the benchmark scripts: the machine description, the marked-section writer and the
header of docs/results.md that benchmarks/run_all.py writes."""

from __future__ import annotations

import datetime
import importlib.metadata
import json
import os
import platform
import re
import subprocess
import sys
from pathlib import Path
from typing import Optional, Sequence

import cv2
import handeye
import numpy as np
from handeye.io.export import write_atomic

ROOT = Path(__file__).resolve().parent.parent
#: The real recordings (outside the repository, each with a converted.json) the real-data studies read:
#: ../shared/datasets beside the checkout, or where HANDEYE_DATASETS says.
DATASETS = Path(os.environ.get("HANDEYE_DATASETS", ROOT.parent / "shared" / "datasets"))
RECORDINGS = ["moveit_calibration", "hand_eye_calibration/robot_arm_real", "industrial_calibration/test_set_charuco"]
MACHINE_START, MACHINE_END = "<!-- machine:start -->", "<!-- machine:end -->"


def load_recording(folder: str) -> Optional[tuple]:
    """(robot_poses, camera_poses, setup) of a real recording's converted.json under DATASETS, or None
    (with a note on stderr) when it is not there."""
    path = DATASETS / folder / "converted.json"
    if not path.exists():
        print(f"note: {path} not found, skipped", file=sys.stderr)
        return None
    d = json.loads(path.read_text(encoding="utf-8"))
    return np.array(d["robot_poses"], dtype=float), np.array(d["camera_poses"], dtype=float), d["setup"]


def _version(distribution: str) -> Optional[str]:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def git_commit(root: Path = ROOT) -> tuple:
    """(the checkout's commit as a short hash, whether tracked files other than the studies' outputs,
    docs/results.md and README.md, differ from it); (None, False) outside a git checkout or without git."""
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0 or not head.stdout.strip():
            return None, False
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "--", ".",
                                ":(exclude)docs/results.md", ":(exclude)README.md"],
                               capture_output=True, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None, False
    return head.stdout.strip(), bool(dirty)


def machine() -> dict:
    """CPU, cores, OS, library versions (scipy and kinhec None where not installed), the git commit of
    the checkout (None if unknown; "dirty" if tracked files differ from it) and the UTC date, for the
    header of a results table."""
    model = platform.processor() or platform.machine()
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=5).stdout
        found = re.search(r"^Model name:\s*(.+)$", out, re.M)
        model = found.group(1).strip() if found else model
    except (OSError, subprocess.SubprocessError):
        pass
    commit, dirty = git_commit()
    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "handeye": handeye.__version__,
        "scipy": _version("scipy"),
        "kinhec": _version("kinhec"),
        "commit": commit,
        "dirty": dirty,
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
    }


def replace_section(path: Path, start: str, end: str, body: str, heading: str, create: bool) -> bool:
    """Put body between the start and end markers of path.

    If the file or its markers are missing and create is true, the section is appended at the end
    (creating "# Results" if needed) under "## heading". Returns False if nothing was written.
    """
    section = f"{start}\n{body}\n{end}"
    if not path.exists():
        if not create:
            return False
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, f"# Results\n\n## {heading}\n\n{section}\n")
        return True
    text = path.read_text(encoding="utf-8")
    i, j = text.find(start), text.find(end)
    if i < 0 or j < i:
        if not create:
            return False
        write_atomic(path, text.rstrip("\n") + f"\n\n## {heading}\n\n{section}\n")
        return True
    write_atomic(path, text[:i] + section + text[j + len(end):])
    return True


def machine_header(info: dict, runs: Sequence[dict], command: str, complete: bool = True) -> str:
    """The block at the top of docs/results.md: machine, versions, commit, and per study its command and
    wall time. runs: {"study", "command", "seconds"} in the order they ran; complete: every study ran
    (else the text says that only the sections of those in the table were regenerated)."""
    versions = [f"Python {info['python']}", f"numpy {info['numpy']}"]
    versions += [f"scipy {info['scipy']}"] if info.get("scipy") else []
    versions += [f"OpenCV {info['opencv']}"]
    versions += [f"KinHEC {info['kinhec']}"] if info.get("kinhec") else []
    versions += [f"handeye {info['handeye']}"]
    commit = (f"commit `{info['commit']}`" + (" with uncommitted changes" if info.get("dirty") else "")
              if info.get("commit") else "an unknown commit (no git checkout)")
    total = sum(r["seconds"] for r in runs)
    lines = [
        f"Machine: {info['cpu']}, {info['cores']} cores, {info['os']}  ",
        ", ".join(versions) + f"; {commit}  ",
        "The sections of the studies in the table below were"
        + f" regenerated by `{command}` at that commit on this machine, finished {info['date']} "
        f"({_minutes(total)} in all, one study after the other)"
        + ("" if complete else "; the other sections are from earlier runs") + "; a section rerun on its own since "
        "then, or of a study not in the table, is from that later run; each section gives its own run date and "
        "settings.",
        "",
        "| study | command | wall time |",
        "|---|---|---:|",
        *(f"| {r['study']} | `{r['command']}` | {_minutes(r['seconds'])} |" for r in runs),
    ]
    return "\n".join(lines)


def _minutes(seconds: float) -> str:
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes} min {secs:02d} s" if minutes else f"{secs} s"


def write_machine_header(path: Path, body: str) -> None:
    """Put body between the machine markers of path: in place if they are there, else right after its
    "# Results" title (which is added at the top if missing)."""
    if replace_section(path, MACHINE_START, MACHINE_END, body, "", create=False):
        return
    block = f"{MACHINE_START}\n{body}\n{MACHINE_END}"
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    title = re.search(r"^# Results[ \t]*\n", text, re.M)
    if title is None:
        text = "# Results\n\n" + block + "\n\n" + text.lstrip("\n")
    else:
        rest = text[title.end():].lstrip("\n")
        text = text[:title.end()] + "\n" + block + "\n\n" + rest
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, text.rstrip("\n") + "\n")
