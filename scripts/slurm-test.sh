#!/usr/bin/env bash
# A sweep on a real Slurm cluster: installs Slurm and munge (Debian packages slurm-wlm and
# munge), starts a private single-node cluster on this machine (its own munged, slurmctld
# and slurmd on 127.0.0.1, one partition, configuration written here), and then
#   1. submits a sweep of 4 array tasks plus its merge job with `ismh cluster submit`,
#   2. cancels one task mid-way with scancel: the merge job reports the missing shard,
#   3. re-submits that shard alone with `ismh cluster resubmit`,
#   4. checks that the merged results are byte-identical to `ismh sweep` on one machine,
#   5. measures the throughput (runs/s) of the same sweep with 1 and with 2 array tasks.
# Everything it started is stopped and everything it wrote is removed on exit; it gives
# up after SLURM_TEST_TIMEOUT seconds (default 900).
#
#   sudo scripts/slurm-test.sh [path/to/ismh]
# Without a path it builds ismh with cargo's test profile (optimised, and the build that
# `cargo test` has already made; the plain debug build is some 50 times slower).
set -euo pipefail

here=$(cd "$(dirname "$0")/.." && pwd)
limit=${SLURM_TEST_TIMEOUT:-900}
deadline=$((SECONDS + limit))
say() { printf 'slurm-test: %s\n' "$*"; }
fail() { say "FAILED: $*"; exit 1; }
[ "$(id -u)" = 0 ] || fail "run as root (it installs packages and starts the cluster's daemons)"

work=$(mktemp -d /tmp/ismh-slurm-test.XXXXXX)
conf=$work/slurm.conf
export SLURM_CONF=$conf
started=()
cleanup() {
  set +e
  if [ -f "$conf" ] && command -v scancel >/dev/null; then
    scancel --quiet --user=root >/dev/null 2>&1
    sleep 1
  fi
  # The daemons this script started, by the pids they wrote, newest first.
  for ((i = ${#started[@]} - 1; i >= 0; i--)); do
    pidfile=${started[i]}
    [ -s "$pidfile" ] || continue
    pid=$(cat "$pidfile")
    kill "$pid" 2>/dev/null
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null
  done
  if [ "${SLURM_TEST_KEEP:-0}" = 1 ]; then say "kept $work"; else rm -rf "$work"; fi
}
trap cleanup EXIT
trap 'exit 130' INT TERM

left() { echo $((deadline > SECONDS ? deadline - SECONDS : 1)); }
bounded() { timeout --kill-after=10 "$(left)" "$@" || fail "$* failed or timed out"; }
wait_until() { # wait_until WHAT COMMAND...: polls COMMAND until it succeeds or time is up
  local what=$1; shift
  until "$@"; do
    [ "$SECONDS" -lt "$deadline" ] || fail "timed out waiting for $what (logs in $work)"
    sleep 0.1
  done
}

# --- Install ---------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  say "installing slurm-wlm and munge"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
fi

# --- The program under test --------------------------------------------------------------
if [ $# -ge 1 ]; then
  ismh=$(realpath "$1")
else
  say "building ismh"
  (cd "$here" && cargo build -q -p ismh-cli --profile test)
  ismh=${CARGO_TARGET_DIR:-$here/target}/debug/ismh
  ismh=$(realpath "$ismh")
fi
[ -x "$ismh" ] || fail "no ismh program at $ismh"

# --- munge, with its own key and socket ---------------------------------------------------
mkdir -p "$work/munge" "$work/state" "$work/spool"
chmod 700 "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
munged --force --key-file="$work/munge/munge.key" --socket="$work/munge/munge.socket" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" \
  --seed-file="$work/munge/munged.seed"
started+=("$work/munge/munged.pid")
wait_until "munged" test -S "$work/munge/munge.socket"

# --- slurm.conf: one node (this machine), one partition ------------------------------------
host=$(hostname -s)
cpus=$(nproc)
mem_mb=$(awk '/MemTotal/ { printf "%d", $2 / 1024 - 512 }' /proc/meminfo)
cat >"$conf" <<EOF
ClusterName=ismhtest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
SwitchType=switch/none
ReturnToService=2
KillWait=5
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=ismh Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

say "starting slurmctld and slurmd on $host ($cpus CPUs)"
slurmctld -c -f "$conf"
started+=("$work/slurmctld.pid")
slurmd -f "$conf"
started+=("$work/slurmd.pid")
node_idle() { sinfo -h -o %T 2>/dev/null | grep -qx idle; }
wait_until "the node to be idle" node_idle

queue_empty() { [ -z "$(squeue -h -o %i 2>/dev/null)" ] && squeue >/dev/null 2>&1; }
job_state() { scontrol show job "$1" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | head -1; }

# --- The sweep -----------------------------------------------------------------------------
cd "$work"
# The paper's simulation 1 (10 s at h = 1e-5): a few tenths of a second a run.
cp "$here/scenarios/paper_sim1_ismh.toml" base.toml
# As many runs as make a shard last about 5 s on this machine (so that a task can be
# cancelled mid-way), measured on 4 runs: 3 grid values × S samples, S from 8 to 400.
t0=$EPOCHREALTIME
bounded "$ismh" --quiet sweep base.toml --samples 4 --threads 1 --out calibrate
per_run=$(awk -v a="$t0" -v b="$EPOCHREALTIME" 'BEGIN { print (b - a) / 4 }')
samples=$(awk -v t="$per_run" 'BEGIN { s = int(4 * 5 / t / 3) + 1; if (s < 8) s = 8; if (s > 400) s = 400; print s }')
runs=$((3 * samples))
say "$per_run s a run: $runs runs, $((runs / 4)) a shard"
sweep_args=(base.toml --set 'plant.k=90:110:10' --sample 'plant.J=normal(0.02,0.001)' --samples "$samples" --seed 3)

say "reference: the sweep on one machine"
bounded "$ismh" --quiet sweep "${sweep_args[@]}" --threads 1 --out local

say "submitting 4 array tasks and the merge job"
bounded "$ismh" --quiet cluster submit "${sweep_args[@]}" --shards 4 --threads 1 --out cl --submit
[ -f cl/cluster.json ] && [ -f cl/slurm/array.sbatch ] || fail "no scripts written"
array_job=$(sed -n 's/^array job \([0-9]*\).*/\1/p' cl/slurm/jobs.log | head -1)
merge_job=$(sed -n 's/.*merge job \([0-9]*\)$/\1/p' cl/slurm/jobs.log | head -1)
[ -n "$array_job" ] && [ -n "$merge_job" ] || fail "no job ids in cl/slurm/jobs.log"

# Cancel shard 1 when it has recorded some of its runs but not all.
lines() { [ -f "$1" ] && wc -l <"$1" || echo 0; }
mid_way() { local n; n=$(lines cl/shard-0001/results.jsonl); [ "$n" -ge 2 ]; }
wait_until "shard 1 to be mid-way" mid_way
n=$(lines cl/shard-0001/results.jsonl)
[ "$n" -lt $((runs / 4)) ] || fail "shard 1 finished before it could be cancelled"
scancel "${array_job}_1"
say "cancelled task 1 (shard 1/4) after $n of $((runs / 4)) runs"
wait_until "the array and the merge job to end" queue_empty
state=$(job_state "$merge_job")
[ "$state" = FAILED ] || fail "the merge job should fail with a shard missing, it is $state"
grep -q 'shard 1/4' cl/slurm/merge.log || fail "the merge job did not name the missing shard: $(cat cl/slurm/merge.log)"
say "merge job refused as it should: $(grep -o 'cannot merge[^;]*' cl/slurm/merge.log | head -1)"
"$ismh" cluster status cl | sed 's/^/  /'

say "re-submitting the failed shard"
bounded "$ismh" --quiet cluster resubmit cl --submit
grep -q "tasks 1)" cl/slurm/jobs.log || fail "the re-submission did not run task 1 alone: $(cat cl/slurm/jobs.log)"
wait_until "the re-submitted shard and merge job to end" queue_empty
merge2=$(sed -n 's/.*merge job \([0-9]*\)$/\1/p' cl/slurm/jobs.log | tail -1)
[ "$(job_state "$merge2")" = COMPLETED ] || fail "the second merge job did not complete: $(cat cl/slurm/merge.log)"
cmp local/results.jsonl cl/merged/results.jsonl || fail "merged results.jsonl differs from the one-machine sweep"
cmp local/results.csv cl/merged/results.csv || fail "merged results.csv differs from the one-machine sweep"
say "merged results are byte-identical to the one-machine sweep ($runs runs)"

# --- Scaling: the same sweep with 1 and 2 array tasks ----------------------------------------
rate() { "$ismh" cluster status "$1" --json | sed -n 's/^  "throughput": \([0-9.e+-]*\),*$/\1/p'; }
for tasks in 1 2; do
  bounded "$ismh" --quiet cluster submit "${sweep_args[@]}" --shards "$tasks" --threads 1 --out "scale$tasks" --submit
  wait_until "the $tasks-task sweep" queue_empty
  cmp local/results.jsonl "scale$tasks/merged/results.jsonl" || fail "$tasks-task sweep: other bytes"
done
r1=$(rate scale1)
r2=$(rate scale2)
awk -v a="$r1" -v b="$r2" 'BEGIN { printf "slurm-test: throughput: 1 array task %.2f runs/s, 2 array tasks %.2f runs/s (ratio %.2f)\n", a, b, b / a }'
say "PASSED in $SECONDS s"
