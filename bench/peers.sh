#!/usr/bin/env bash
# qcar against numpy (batched dense solve), scipy (sparse LU per frequency) and
# python-control (frequency_response) on the same generated models, in one run; prints
# the times and the ratios. Run from anywhere: bash bench/peers.sh
#
# It installs its Python peers itself: a virtual environment in bench/.venv (ignored by
# git) with numpy, scipy and control from PyPI. It builds qcar in release mode.
# QCAR_BENCH_REPEATS (default 5) sets the runs per measurement, QCAR_BENCH_CASES (e.g.
# "0,2") a subset of the cases.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON="${PYTHON:-python3}"
if [ ! -x bench/.venv/bin/python ]; then
    echo "== creating bench/.venv and installing numpy, scipy, control with pip"
    "$PYTHON" -m venv bench/.venv
fi
echo "== pip install numpy scipy control (into bench/.venv)"
bench/.venv/bin/pip install --quiet --disable-pip-version-check numpy scipy control

echo "== cargo build --release"
cargo build --release --quiet

echo "== machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
echo "== models: models/paper/antiresonant_5dof.qcar; models/tire/quarter_car_chain_tire.qcar --set N=... (a for loop)"
bench/.venv/bin/python bench/peers.py
