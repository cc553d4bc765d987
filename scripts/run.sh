#!/usr/bin/env bash
# The main job: build and package the FMUs and the rock-skipping SSP, check each FMU, then run
# the default scenario (scenarios/default.toml: the iiwa7, limits enforced, drags a stone to
# the table corner, grasps it, loads up and throws it so that it skips) with the skipsim
# master algorithm, printing the phase timeline, the planned and achieved release, the skips
# and the distance. Results: results/default/results.csv, summary.json and the plots
# (rock_path, release, phases, joint_positions, joint_velocities; PNG and SVG).
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-target}"
scripts/debian-packages.sh
scripts/build-fmus.sh  # the FMUs, and the skipsim program with them
for fmu in "$target"/fmu/*.fmu; do
    "$target/release/skipsim" check "$fmu"
done
"$target/release/skipsim" check "$target/ssp/rockskip.ssp"
echo
"$target/release/skipsim" run scenarios/default.toml --out results/default "$@"
