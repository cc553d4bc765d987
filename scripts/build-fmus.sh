#!/usr/bin/env bash
# Builds every FMU library in release mode and packages target/fmu/<name>.fmu (product FMUs)
# and target/test-fmu/<name>.fmu (test FMUs exported through the same glue).
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-target}"
cargo build --release --quiet -p water-fmu -p arm-fmu -p planner-fmu -p dahlquist -p mass -p table -p fmu-package
"$target/release/fmu-package" --target "$target" "$@"
