#!/usr/bin/env bash
# Submits a skipsim sweep to Slurm: a job array of TASKS shards with CPUS cores each, and a
# merge job that runs once all of them succeeded. Prints the two job ids.
#
#   scripts/slurm/submit.sh SWEEP OUT TASKS [CPUS] [extra sbatch options...]
#
# Run from the repository (its target/release/skipsim and target/ssp are used, so they must be
# on a filesystem the nodes share), or set SKIPSIM. docs/sweeps.md explains.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
sweep=${1:?usage: submit.sh SWEEP OUT TASKS [CPUS]}
out=${2:?usage: submit.sh SWEEP OUT TASKS [CPUS]}
tasks=${3:?usage: submit.sh SWEEP OUT TASKS [CPUS]}
cpus=${4:-1}
shift $(( $# < 4 ? $# : 4 ))
mkdir -p "$out"
array=$(sbatch --parsable --array="0-$((tasks - 1))" --cpus-per-task="$cpus" \
    --output="$out/slurm-%A_%a.out" "$@" "$here/sweep.sbatch" "$sweep" "$out")
merge=$(sbatch --parsable --dependency="afterok:$array" --output="$out/slurm-merge-%j.out" \
    "$@" "$here/merge.sbatch" "$out")
echo "array $array merge $merge"
