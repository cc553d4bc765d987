#!/usr/bin/env bash
# The main job. At this stage of the project: build and package every FMU, then show what each
# contains and check that it loads, initialises and steps (`skipsim info`, `skipsim check`).
# It becomes the full rock-skipping run when the arm, planner and master algorithm land.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-target}"
scripts/build-fmus.sh
cargo build --release --quiet -p orchestrator
for fmu in "$target"/fmu/*.fmu; do
    echo
    "$target/release/skipsim" info "$fmu"
    "$target/release/skipsim" check "$fmu"
done
echo
echo "FMUs written to $target/fmu/ (test FMUs in $target/test-fmu/); documentation/index.html inside each."
