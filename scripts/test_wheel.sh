#!/usr/bin/env bash
# Installs a wheel built by scripts/build_wheel.sh into a fresh virtual environment with no cargo or
# rustc on PATH, and runs the bundled example there, as a user without Rust would.
#
#   ./scripts/test_wheel.sh WHEEL [VENV]      (VENV defaults to a new temporary directory)
set -euo pipefail
WHEEL="$(cd "$(dirname "${1:?usage: scripts/test_wheel.sh WHEEL [VENV]}")" && pwd)/$(basename "$1")"
VENV="${2:-$(mktemp -d)/venv}"
PYTHON="${PYTHON:-python3}"
# PATH without any directory that holds cargo or rustc.
clean=""
IFS=: read -ra dirs <<<"$PATH"
for d in "${dirs[@]}"; do
    if [ -n "$d" ] && [ ! -e "$d/cargo" ] && [ ! -e "$d/rustc" ]; then
        clean="${clean:+$clean:}$d"
    fi
done
interpreter=$(command -v "$PYTHON")
cd "$(mktemp -d)"  # not the checkout: nothing may be imported from its source tree
env PATH="$clean" sh -c '! command -v cargo && ! command -v rustc' >/dev/null \
    || { echo "test_wheel: cargo or rustc is still on PATH" >&2; exit 1; }
env PATH="$clean" "$interpreter" -m venv "$VENV"
# Binary wheels only: nothing may be compiled (numpy comes from its own wheel).
env PATH="$VENV/bin:$clean" "$VENV/bin/python" -m pip install --quiet --only-binary :all: "$WHEEL"
env PATH="$VENV/bin:$clean" "$VENV/bin/python" -c \
    'import handeye, pathlib; assert "site-packages" in pathlib.Path(handeye.__file__).parts, handeye.__file__'
env PATH="$VENV/bin:$clean" handeye calibrate --example
