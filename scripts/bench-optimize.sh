#!/usr/bin/env bash
# The optimiser's benchmark (issue 32's targets; not a test: it measures): on the default
# problem (optimize/default.toml, 200 throws), the default search (Bayesian optimisation;
# METHOD=cmaes for CMA-ES) and random search with the same budget over seeds 1-5, each against the 1000-throw grid sweep's best (sweeps/default.toml, run
# first if results/sweep-default has no table). Prints one line per seed and writes
# results/optimize-bench/bench.csv. About 5 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --bin skipsim >/dev/null
S=target/release/skipsim
grid=results/sweep-default/sweep.csv
[ -f "$grid" ] || $S sweep sweeps/default.toml --out results/sweep-default --quiet
out=results/optimize-bench
mkdir -p "$out"
for seed in 1 2 3 4 5; do
    $S optimize optimize/default.toml --method "${METHOD:-bayes}" --seed "$seed" --compare-random --grid "$grid" \
        --out "$out/seed-$seed" --fresh --quiet >/dev/null
done
python3 - "$out" <<'PY'
import json, sys, pathlib
out = pathlib.Path(sys.argv[1])
rows = ["seed,method,skips_min,skips_mean,distance_mean_m,score,grid_score_perturbed,as_good_as_grid,wall_s"]
wins = {}
for seed in range(1, 6):
    s = json.loads((out / f"seed-{seed}" / "optimize.json").read_text())
    g = s["grid_best_perturbed"]["score"]
    for method, key in [(s["search"]["method"], "best"), ("random", "random_best")]:
        b = s[key]
        good = b["score"] >= g
        wins[method] = wins.get(method, 0) + good
        rows.append(f"{seed},{method},{b['skips_min']},{b['skips_mean']:.2f},"
                    f"{b['distance_mean_m']:.3f},{b['score']:.4f},{g:.4f},{good},{s['wall_s']:.1f}")
        print(f"seed {seed} {method:6}: skips {b['skips_min']}-{b['skips_max']} "
              f"(mean {b['skips_mean']:.2f}), {b['distance_mean_m']:.3f} m, score "
              f"{b['score']:.4f} vs the grid's best perturbed {g:.4f}: "
              f"{'as good' if good else 'worse'}")
(out / "bench.csv").write_text("\n".join(rows) + "\n")
print("as good as the 1000-throw grid's best within 200 throws: "
      + ", ".join(f"{m} {n}/5" for m, n in wins.items()))
PY
