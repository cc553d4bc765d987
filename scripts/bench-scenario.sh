#!/usr/bin/env bash
# Benchmark of the whole default scenario (issue 6): its real-time factor at the scenario's
# 1 ms communication step, and the cost of the same throw with a fixed 0.1 ms step. Needs the
# FMUs (scripts/build-fmus.sh) and a release build of skipsim.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-target}"
skipsim="$target/release/skipsim"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for step in 1e-3 1e-4; do
    "$skipsim" run scenarios/default.toml --step "$step" --out "$out/$step" --json >"$out/$step.json"
    python3 - "$out/$step.json" "$step" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"default scenario, fixed {float(sys.argv[2]) * 1e3:g} ms step: {s['steps']} steps, "
      f"{s['sim_s']:.2f} s simulated in {s['wall_s']:.2f} s wall: real-time factor "
      f"{s['real_time_factor']:.2f}, {1e6 * s['wall_s'] / s['steps']:.0f} us per step; "
      f"skips {s.get('skips')}, release {s.get('release_achieved_mps', float('nan')):.3f} m/s")
PY
done
