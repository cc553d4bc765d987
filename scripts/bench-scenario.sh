#!/usr/bin/env bash
# Benchmark of the whole default scenario (issues 6 and 18): its real-time factor with the
# scenario's stepping (1 ms steps with event location at the water) against plain fixed 1 ms
# steps (`--no-events`), RUNS runs of each interleaved (this machine's speed drifts by a third
# between runs; minimums and medians), and the same throw with a fixed 0.1 ms step. Needs the
# FMUs (scripts/build-fmus.sh) and a release build of skipsim.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-target}"
skipsim="$target/release/skipsim"
runs="${RUNS:-7}"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for i in $(seq "$runs"); do
    "$skipsim" run scenarios/default.toml --no-replay --out "$out/ev" --json >"$out/ev-$i.json"
    "$skipsim" run scenarios/default.toml --no-replay --no-events --out "$out/fx" --json >"$out/fx-$i.json"
done
"$skipsim" run scenarios/default.toml --no-replay --no-events --step 1e-4 --out "$out/fine" --json >"$out/fine.json"
python3 - "$out" "$runs" <<'PY'
import json, statistics, sys
out, runs = sys.argv[1], int(sys.argv[2])
def load(name):
    return json.load(open(f"{out}/{name}.json"))
for label, key in [("event location (the scenario)", "ev"), ("fixed 1 ms (--no-events)", "fx")]:
    r = [load(f"{key}-{i}") for i in range(1, runs + 1)]
    walls = [s["wall_s"] for s in r]
    s = r[0]
    ev = s.get("events") or {}
    print(f"default scenario, {label}: {s['steps']} steps (+{ev.get('trial_steps', 0)} trial), "
          f"{s['sim_s']:.2f} s simulated in {min(walls):.3f} s min / {statistics.median(walls):.3f} s "
          f"median wall over {runs} runs: real-time factor {s['sim_s'] / min(walls):.1f} (best); "
          f"skips {s.get('skips')}, distance {s.get('distance_m'):.4f} m")
ev = min(load(f"ev-{i}")["wall_s"] for i in range(1, runs + 1))
fx = min(load(f"fx-{i}")["wall_s"] for i in range(1, runs + 1))
print(f"event location / fixed 1 ms: {ev / fx:.3f} (minimums)")
s = load("fine")
print(f"default scenario, fixed 0.1 ms: {s['steps']} steps in {s['wall_s']:.2f} s wall "
      f"(real-time factor {s['real_time_factor']:.2f}); skips {s.get('skips')}, distance {s.get('distance_m'):.4f} m")
PY
