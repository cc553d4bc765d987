#!/usr/bin/env bash
# Builds every FMU library in release mode and packages target/fmu/<name>.fmu (product FMUs)
# and target/test-fmu/<name>.fmu (test FMUs exported through the same glue).
#
# It builds the whole workspace (the skipsim program and the Python module's library too):
# cargo resolves the dependencies' features from the packages a build selects, so building
# the FMU crates alone compiles rapier, nalgebra and the rest with other features than
# `cargo build --workspace` or `cargo test --workspace` does, and each of those then compiles
# them all again (measured in CI: 150 s twice). One selection everywhere (scripts/run.sh,
# scripts/test.sh, scripts/leak-check.sh) compiles each dependency once.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-target}"
cargo build --release --quiet --workspace
"$target/release/fmu-package" --target "$target" "$@"
