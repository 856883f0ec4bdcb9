#!/usr/bin/env bash
# Every row of the performance table (issue 16) against its Python peer, in one run, with
# the ratios, qcar's peak memory and the machine's physical floor: bash bench/table.sh
# [--rows a,b] [--repeats N] [--markdown]. Like peers.sh it creates bench/.venv and
# pip-installs the peers (numpy, scipy, control) into it, and builds qcar in release mode.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON="${PYTHON:-python3}"
if [ ! -x bench/.venv/bin/python ]; then
    echo "== creating bench/.venv and installing numpy, scipy, control with pip"
    "$PYTHON" -m venv bench/.venv
fi
bench/.venv/bin/pip install --quiet --disable-pip-version-check numpy scipy control

echo "== cargo build --release"
cargo build --release --quiet

echo "== machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
bench/.venv/bin/python bench/table.py "$@"
