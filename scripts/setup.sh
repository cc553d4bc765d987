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


# the skipsim Python module, built from this checkout into the venv (scripts/test.sh builds it
# later itself, after `cargo test` has compiled what it shares: SKIPSIM_SETUP_MODULE=0)
if [ "${SKIPSIM_SETUP_MODULE:-1}" != 0 ]; then
    scripts/build-python.sh
fi
