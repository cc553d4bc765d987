#!/usr/bin/env bash
# One shard of a skipsim sweep, as one task of a Slurm job array (scripts/slurm/submit.sh
# submits it): task i of n runs `skipsim sweep SWEEP --shard i/n` on the cores Slurm gave it,
# into OUT/shard-i (resumable: a re-queued task continues from its journal).
#
#   sbatch --array=0-$((N-1)) --cpus-per-task=C scripts/slurm/sweep.sbatch SWEEP OUT
#
# SKIPSIM: the skipsim binary (default: target/release/skipsim under the submit folder); the
# FMUs and the SSP are built once (scripts/build-fmus.sh) on a filesystem every node sees.
#SBATCH --job-name=skipsim-sweep
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
sweep=${1:?usage: sweep.sbatch SWEEP OUT}
out=${2:?usage: sweep.sbatch SWEEP OUT}
skipsim=${SKIPSIM:-${SLURM_SUBMIT_DIR:-.}/target/release/skipsim}
i=$((SLURM_ARRAY_TASK_ID + 1))
n=${SLURM_ARRAY_TASK_COUNT:?not a job array task}
exec "$skipsim" sweep "$sweep" --shard "$i/$n" --out "$out/shard-$i" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" --quiet
