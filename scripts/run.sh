#!/usr/bin/env bash
# The main job: build and package the FMUs and the rock-skipping SSP, check each FMU, then run
# the default scenario (scenarios/default.toml: the iiwa7 drags the rock to the table corner,
# grasps it, loads up and throws it into the water) with the skipsim master algorithm.
# Results: results/default/results.csv and summary.json.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-target}"
scripts/build-fmus.sh
cargo build --release --quiet -p orchestrator
for fmu in "$target"/fmu/*.fmu; do
    "$target/release/skipsim" check "$fmu"
done
echo
"$target/release/skipsim" run scenarios/default.toml --out results/default "$@"
python3 - results/default/summary.json <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
f = s["final"]
print(f"summary: {s['system']}: {s['end']} at t = {s['end_s']:.3f} s; {s['steps']} steps, "
      f"wall {s['wall_s']:.1f} s (real-time factor {s['real_time_factor']:.1f})")
keys = ["planner.phase", "planner.plan.ok", "planner.release.time"] + \
       [f"planner.release.planned_v[{i}]" for i in (1, 2, 3)] + \
       [f"arm.rock.p[{i}]" for i in (1, 2, 3)]
for k in keys:
    if k in f:
        print(f"  {k} = {f[k]}")
PY
