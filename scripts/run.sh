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
# Debian packages the build and the plots need (gcc for the importer's C shim, DejaVu fonts)
need=()
command -v cc >/dev/null || need+=(gcc)
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need+=(fonts-dejavu-core)
if [ ${#need[@]} -gt 0 ]; then
    echo "run: installing Debian packages: ${need[*]}"
    sudo_cmd=""
    [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
    $sudo_cmd apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${need[@]}" >/dev/null
fi
scripts/build-fmus.sh
cargo build --release --quiet -p orchestrator
for fmu in "$target"/fmu/*.fmu; do
    "$target/release/skipsim" check "$fmu"
done
"$target/release/skipsim" check "$target/ssp/rockskip.ssp"
echo
"$target/release/skipsim" run scenarios/default.toml --out results/default "$@"
