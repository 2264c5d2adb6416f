"""Pieces shared by the benchmark scripts: the machine description and the marked-section writer."""

from __future__ import annotations

import datetime
import os
import platform
import re
import subprocess
from pathlib import Path

import cv2
import handeye
import numpy as np
from handeye.io.export import write_atomic


def machine() -> dict:
    """CPU, cores, OS, library versions and the UTC date, for the header of a results table."""
    model = platform.processor() or platform.machine()
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=5).stdout
        found = re.search(r"^Model name:\s*(.+)$", out, re.M)
        model = found.group(1).strip() if found else model
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "handeye": handeye.__version__,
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
