#!/usr/bin/env bash
# All tests: formatting and lints, the FMUs built and packaged, Rust unit and integration
# tests, the skipsim Python module built, the Python suite (fmpy, libcosimpy, the module, the
# notebook), and the valgrind leak check.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
step() { printf '\n== %s (%ss)\n' "$1" "$(( $(date +%s) - start ))"; }

step "setup (Debian packages, Python venv)"
SKIPSIM_SETUP_MODULE=0 scripts/setup.sh

step "cargo fmt --check"
cargo fmt --all --check

step "cargo clippy"
cargo clippy --workspace --all-targets --all-features --quiet -- -D warnings

step "build and package the FMUs"
scripts/build-fmus.sh

step "cargo test"
cargo test --workspace --all-features --release --quiet

step "build the skipsim Python module (on what cargo test compiled)"
scripts/build-python.sh

step "pytest"
set +e
.venv/bin/python -m pytest tests -q -p no:cacheprovider
rc=$?
set -e
case $rc in
    0) ;;
    1) echo "pytest: some tests failed" >&2; exit 1 ;;
    5) echo "pytest: no tests were collected (that is a failure here)" >&2; exit 1 ;;
    *) echo "pytest: could not run (exit code $rc: interrupted, internal or usage error)" >&2; exit 1 ;;
esac

step "Slurm: a sweep as a job array on a one-node cluster"
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    scripts/slurm/local-cluster.sh
else
    echo "skipped: installing Slurm needs root and apt (run scripts/slurm/local-cluster.sh where it can)"
fi

step "leak check (valgrind)"
scripts/leak-check.sh

step "all tests passed"
