#!/usr/bin/env bash
# Runs every test of the project: ruff, rustfmt and clippy checks, the Rust crate's property, integration
# and doc tests, then the Python suite (API contract, errors, CLI end to end, and the comparisons
# with OpenCV).
# It installs what the tests need into the current Python environment first (the package itself,
# built from this checkout by maturin, plus pytest, hypothesis, scipy and opencv-python-headless).
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
"$PYTHON" -m pip install --quiet --upgrade pip
"$PYTHON" -m pip install --quiet ".[test]"
"$PYTHON" -m ruff check python tests benchmarks   # Python lint (pyproject.toml [tool.ruff])
"$PYTHON" -m mypy.stubtest handeye._core         # python/handeye/_core.pyi against the built extension
cargo fmt --all -- --check          # formatting (rustfmt.toml)
cargo clippy -p handeye -p handeye-py --tests --examples -- -D warnings
cargo test -p handeye --release
"$PYTHON" -m pytest -q tests
