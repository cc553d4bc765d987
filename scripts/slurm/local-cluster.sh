#!/usr/bin/env bash
# The Slurm scripts on a real Slurm: installs Debian's Slurm and MUNGE packages if missing
# (needs root and apt), starts a one-node cluster on this machine (configuration, state and
# logs in a temporary folder; daemons on loopback only), submits a sweep through
# scripts/slurm/submit.sh as a job array of two shards plus the merge job, waits for them,
# and checks that the merged table equals the single-machine run of the same sweep (every
# cell but the wall time). Stops every daemon it started, whatever happens.
#
#   scripts/slurm/local-cluster.sh [SWEEP]     (default: sweeps/launcher.toml, 330 throws)
#
# Needs the FMUs and skipsim built (scripts/build-fmus.sh builds both).
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$(pwd)
sweep=${1:-sweeps/launcher.toml}
skipsim=${SKIPSIM:-$root/target/release/skipsim}
[ -x "$skipsim" ] || { echo "local-cluster: $skipsim missing: scripts/build-fmus.sh builds it" >&2; exit 1; }
start=$(date +%s)

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    echo "local-cluster: installing slurm-wlm and munge (apt)" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq slurm-wlm munge >/dev/null
fi

dir=$(mktemp -d /tmp/skipsim-slurm.XXXXXX)
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    sleep 1
    for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
    rm -rf "$dir"
}
trap cleanup EXIT

# MUNGE: its own key and socket in the temporary folder
mkdir -p "$dir/munge"
dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
chmod 700 "$dir/munge"; chmod 400 "$dir/munge/munge.key"
munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/socket" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/seed"
pids+=("$(cat "$dir/munge/munged.pid")")

cpus=$(nproc)
mkdir -p "$dir/state" "$dir/spool"
cat >"$dir/slurm.conf" <<CONF
ClusterName=skipsim-local
SlurmctldHost=localhost(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
MpiDefault=none
ReturnToService=2
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$dir/slurm.conf"
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF" -N localhost
sleep 2
pids+=("$(cat "$dir/slurmctld.pid")" "$(cat "$dir/slurmd.pid")")
for _ in $(seq 1 30); do
    sinfo -h -o %T 2>/dev/null | grep -qE "idle|mixed" && break
    sleep 1
done
sinfo -h -o "%P %D %T %C" >&2

out="$dir/out"
ids=$(SKIPSIM="$skipsim" scripts/slurm/submit.sh "$sweep" "$out" 2 1)
echo "local-cluster: submitted $ids" >&2
merge=${ids##* }
for _ in $(seq 1 600); do
    state=$(scontrol show job "$merge" 2>/dev/null | grep -o "JobState=[A-Z_]*" | cut -d= -f2 || true)
    case "$state" in
        COMPLETED) break ;;
        FAILED|CANCELLED|TIMEOUT|NODE_FAIL|OUT_OF_MEMORY) echo "local-cluster: merge job $state" >&2; tail -n 20 "$out"/slurm-*.out >&2; exit 1 ;;
    esac
    sleep 1
done
[ "$state" = COMPLETED ] || { echo "local-cluster: the jobs did not finish (merge $state)" >&2; exit 1; }

"$skipsim" sweep "$sweep" --out "$dir/single" --quiet >/dev/null
python3 - "$out/merged/sweep.csv" "$dir/single/sweep.csv" <<'PY'
import csv, sys
def table(p):
    rows = list(csv.reader(open(p)))
    w = rows[0].index("wall_s")
    return [[c for i, c in enumerate(r) if i != w] for r in rows]
a, b = table(sys.argv[1]), table(sys.argv[2])
if a != b:
    sys.exit(f"local-cluster: the merged table differs from the single-machine run ({len(a) - 1} vs {len(b) - 1} rows)")
print(f"local-cluster: the merged table of the Slurm run equals the single-machine run: {len(a) - 1} throws")
PY
echo "local-cluster: done in $(( $(date +%s) - start )) s" >&2
