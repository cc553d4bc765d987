#!/usr/bin/env bash
# Joins the shards of a sweep once every array task succeeded (submitted by
# scripts/slurm/submit.sh with --dependency=afterok on the array): OUT/merged/sweep.csv,
# sweep.json and the plots.
#
#   sbatch --dependency=afterok:ARRAY_JOB scripts/slurm/merge.sbatch OUT
#SBATCH --job-name=skipsim-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%j.out
set -euo pipefail
out=${1:?usage: merge.sbatch OUT}
skipsim=${SKIPSIM:-${SLURM_SUBMIT_DIR:-.}/target/release/skipsim}
exec "$skipsim" merge --out "$out/merged" "$out"/shard-*/sweep.csv
