#!/usr/bin/env bash
# Builds the skipsim Python module (orchestrator/python) with maturin into a wheel (abi3,
# CPython >= 3.9) in target/wheels and installs it into the project's venv (.venv, made by
# scripts/setup.sh), every time: cargo rebuilds only what changed. A user installs the same
# with `pip install ./orchestrator/python`.
set -euo pipefail
cd "$(dirname "$0")/.."
echo "build-python: building the skipsim Python module"
.venv/bin/maturin build --release --quiet -m orchestrator/python/Cargo.toml -o target/wheels \
    --interpreter .venv/bin/python 2>&1 | grep -v -e '^🍹' -e '^🔗' -e '^🐍' -e '^📡' || true
wheel=$(ls -t target/wheels/skipsim-*.whl | head -1)
.venv/bin/python -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps "$wheel"
echo "build-python: installed $wheel"
