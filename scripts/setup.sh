#!/usr/bin/env bash
# Installs what the tests need beyond the Rust toolchain, idempotently:
# - Debian packages: valgrind (leak check), gcc (the importer's C logger shim), the DejaVu
#   fonts (text in the plots), Chromium (the replay's browser test);
# - a Python venv in .venv with tests/requirements.txt (fmpy, libcosimpy, numpy, pytest,
#   playwright, pillow, maturin, pandas, pyarrow, nbclient) and the skipsim Python module
#   built from this checkout.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/debian-packages.sh --tests

python="${PYTHON:-python3}"
stamp=.venv/.requirements.sha256
want=$(sha256sum tests/requirements.txt | cut -d' ' -f1)
if [ ! -x .venv/bin/python ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    echo "setup: creating .venv from tests/requirements.txt"
    rm -rf .venv
    "$python" -m venv .venv
    .venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/requirements.txt
    echo "$want" >"$stamp"
fi

# the skipsim Python module (orchestrator/python): built with maturin into a wheel (abi3,
# CPython >= 3.9) from this checkout and installed into the venv, every time (cargo rebuilds
# only what changed); a user installs the same with `pip install ./orchestrator/python`
echo "setup: building the skipsim Python module"
.venv/bin/maturin build --release --quiet -m orchestrator/python/Cargo.toml -o target/wheels \
    --interpreter .venv/bin/python >/dev/null
.venv/bin/python -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps \
    "$(ls -t target/wheels/skipsim-*.whl | head -1)"
