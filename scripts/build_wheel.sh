#!/usr/bin/env bash
# Builds the wheel for users without a Rust toolchain: one abi3 manylinux wheel of handeye for every
# CPython >= 3.9 on Linux x86_64 (glibc 2.17 or newer), written to OUTDIR.
#
#   ./scripts/build_wheel.sh OUTDIR
#
# Needs cargo (the machine that builds), not Docker: maturin links the extension with zig (PyPI's
# ziglang package) against glibc 2.17's symbols (--compatibility manylinux2014), so the wheel is
# manylinux by construction; auditwheel then checks the tag it claims. maturin, ziglang and auditwheel
# go into a virtual environment of their own (target/wheel-tools) and the build into target/wheel, so
# the development build in target/ stays as it is. Prints the wheel's path last.
set -euo pipefail
OUT="${1:?usage: scripts/build_wheel.sh OUTDIR}"
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
TOOLS="target/wheel-tools"
if [ ! -x "$TOOLS/bin/maturin" ]; then
    "$PYTHON" -m venv "$TOOLS"
    "$TOOLS/bin/python" -m pip install --quiet --upgrade pip
    "$TOOLS/bin/python" -m pip install --quiet "maturin>=1.7,<2" "ziglang>=0.13,<0.18" "auditwheel>=6,<7"
fi
mkdir -p "$OUT"
log=$(mktemp)
# maturin runs zig as `python -m ziglang` with the python first on PATH: the tools' own.
PATH="$PWD/$TOOLS/bin:$PATH" CARGO_TARGET_DIR=target/wheel \
    "$TOOLS/bin/maturin" build --release --zig --compatibility manylinux2014 --interpreter "$PYTHON" --out "$OUT" \
    2>&1 | tee "$log"
# maturin's last word names the file: "Built wheel for abi3 Python >= 3.9 to PATH".
wheel=$(sed -n 's/.*Built wheel.* to \(.*\.whl\)$/\1/p' "$log" | tail -n 1)
rm -f "$log"
if [ ! -f "$wheel" ]; then
    echo "build_wheel: maturin did not say which wheel it built" >&2
    exit 1
fi
case "$(basename "$wheel")" in
    handeye-*-cp39-abi3-manylinux*_x86_64*.whl) ;;
    *) echo "build_wheel: $wheel is not a cp39-abi3 manylinux x86_64 wheel" >&2; exit 1 ;;
esac
report=$("$TOOLS/bin/auditwheel" show "$wheel")
echo "$report"
if ! grep -q 'consistent with the following platform tag' <<<"$report" || ! grep -q 'manylinux_2_17_x86_64' <<<"$report"; then
    echo "build_wheel: auditwheel does not confirm manylinux_2_17 (manylinux2014) for $wheel" >&2
    exit 1
fi
echo "$wheel"
