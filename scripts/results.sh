#!/usr/bin/env bash
# Runs every study of docs/results.md and regenerates that page: the default throw, the
# paper's experiments (seed), the 1000-throw sweep of the default throw, the best throws (skipsim optimize), the launcher sweep,
# the WSG 50's throw, the water model against the experiments, the accuracy study, Clanet's check, what spin buys the default throw, the two hands and the thrower's spinner. About 9 minutes on 2 cores (the optimiser's problems 6 of them; 3 before issue 12, 15-20 before the throw
# optimiser was rewritten).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build-fmus.sh >/dev/null
cargo build --release --workspace --bin skipsim
S=target/release/skipsim
$S run scenarios/default.toml --out results/default
if [ -x .venv/bin/python ] && [ -x /usr/bin/chromium ]; then
    # the replay's pictures in docs/replay.md and README.md (scripts/setup.sh installs both)
    .venv/bin/python scripts/replay-screenshot.py results/default docs/results/replay-default.png \
        --event "contact 1" --after 0.12
    .venv/bin/python scripts/replay-screenshot.py results/default docs/results/replay-default-release.png \
        --event release --after 0.05 --follow
fi
$S run scenarios/default.toml --no-events --no-replay --out results/default-fixed
$S run scenarios/default.toml --no-events --no-replay --step 5e-5 --out results/default-fine
$S run scenarios/wsg50.toml --no-replay --out results/wsg50
$S experiments --out results/experiments
$S run scenarios/seed.toml --out results/seed-run
$S sweep sweeps/seed.toml --out results/seed
$S sweep sweeps/seed-launch.toml --out results/seed-launch
$S sweep sweeps/hands.toml --out results/hands
$S sweep sweeps/hands-limits.toml --out results/hands-limits
$S sweep sweeps/hands-fast.toml --out results/hands-fast
$S sweep sweeps/spinner.toml --out results/spinner
$S sweep sweeps/hand-spin.toml --out results/hand-spin
$S sweep sweeps/default.toml --out results/sweep-default
# the best throws (docs/optimize.md): each problem's search, then its best thrown as a scenario
$S optimize optimize/default.toml --out results/optimize-default --fresh --quiet \
    --grid results/sweep-default/sweep.csv --compare-random
for p in thrower-spin stone arms; do
    $S optimize "optimize/$p.toml" --out "results/optimize-$p" --fresh --quiet
done
for p in default thrower-spin stone arms; do
    $S run "results/optimize-$p/best.toml" --out "results/optimize-$p/best-run" --quiet
done
if [ -x .venv/bin/python ] && [ -x /usr/bin/chromium ]; then
    .venv/bin/python scripts/replay-screenshot.py results/optimize-default/best-run \
        docs/results/replay-best-default.png --event "contact 1" --after 0.12
fi
$S sweep sweeps/launcher.toml --out results/sweep-launcher
$S accuracy --out results/accuracy
$S clanet --out results/clanet
$S spin --out results/spin
python3 scripts/gen-results-doc.py
