"""The long fuzz run (issue 19): every fuzz test of the suite (`pytest -m fuzz`: tests/test_fuzz_*.py
and the no-panic properties of tests/test_errors.py) with HANDEYE_FUZZ_SCALE times its default
budget, counting the inputs each reader and entry point received and how they ended: read (a
well-formed result) or refused with a HandEyeError; anything else fails the run.

The examples are derandomized (the same inputs on every run at a given scale); the test command
runs scale 1 (about 30 s), this script scale 20 by default (a few minutes on 2 cores).

    python benchmarks/fuzz.py [--scale 20] [--quick] [--write-docs]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import machine, replace_section

ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- fuzz:start -->", "<!-- fuzz:end -->"


def run(scale: float) -> tuple:
    """(pytest's exit status, its log {counts, outcomes}, wall seconds)."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "fuzz.json"
        env = {**os.environ, "HANDEYE_FUZZ_SCALE": str(scale), "HANDEYE_FUZZ_LOG": str(log)}
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "pytest", "-m", "fuzz", "-q", "-p", "no:cacheprovider", "tests"],
                              cwd=ROOT, env=env)
        seconds = time.perf_counter() - start
        data = json.loads(log.read_text()) if log.exists() else {"counts": {}, "outcomes": {}}
    return proc.returncode, data, seconds


def table(data: dict) -> list:
    rows = ["| target | inputs | read | refused with a HandEyeError | kinds of refusal |", "|---|---:|---:|---:|---:|"]
    for target, count in data["counts"].items():
        outcomes = data["outcomes"].get(target, {})
        read = outcomes.get("read", 0)
        kinds = len([k for k in outcomes if k != "read"])
        rows.append(f"| {target} | {count} | {read} | {count - read} | {kinds} |")
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scale", type=float, default=20.0, help="times each fuzz test's default budget")
    parser.add_argument("--quick", action="store_true", help="scale 1: the test command's budget")
    parser.add_argument("--write-docs", action="store_true", help="replace the fuzz section of docs/results.md")
    args = parser.parse_args()
    scale = 1.0 if args.quick else args.scale
    status, data, seconds = run(scale)
    total = sum(data["counts"].values())
    info = machine()
    command = "python benchmarks/fuzz.py" + (" --quick" if args.quick else f" --scale {scale:g}" if scale != 20 else "")
    lines = [
        f"Measured {info['date']}, handeye {info['handeye']}; `{command}`: `HANDEYE_FUZZ_SCALE={scale:g} pytest -m "
        f"fuzz tests`, {seconds / 60:.1f} min. Each target got random bytes, mutated valid files (flipped, truncated, "
        "repeated or deleted spans, swapped or special numbers, other encodings, deep brackets) and adversarial "
        "structures (deep nesting, huge counts, NaN/Inf, wrong types), or for the API arrays of random shape, dtype, "
        "layout and value, random options and edited calibration documents. \"Kinds of refusal\": distinct error "
        "messages once numbers and names are blanked.",
        "",
        *table(data),
        "",
        f"{total} inputs in all; "
        + ("every one was read into a well-formed result or refused with a HandEyeError (the command line: exit "
           "status 1, one `handeye: error:` line, nothing written)." if status == 0
           else f"THE RUN FAILED (pytest exit status {status}): see its output."),
    ]
    body = "\n".join(lines)
    print(body)
    if args.write_docs and status == 0:
        replace_section(ROOT / "docs" / "results.md", START, END, body, "Fuzzing the readers, the command line and "
                        "the API", create=True)
    return 0 if status == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
