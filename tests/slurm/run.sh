#!/usr/bin/env bash
# The Slurm path, end to end: starts a one-node Slurm cluster on this machine (munge + slurmctld + slurmd on
# localhost, from Debian's packages), submits a small Monte Carlo study and a small sweep through
# scripts/slurm-array.sh as 4-task job arrays with the merge as a dependent job, waits for them (bounded), and
# checks the merged outputs byte for byte against unsplit runs (every file but run.json, which records where and
# when each ran). Stops its daemons and removes its files on every exit. Run as root (CI is); needs
# target/release/forcesweep.
#
# Prints "slurm: 2 passed, 0 failed" (the study and the sweep) and exits 0 when both merged outputs agree.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$(pwd)
bin=$repo/target/release/forcesweep
[ -x "$bin" ] || { echo "slurm test: build first (cargo build --release)" >&2; exit 1; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  echo "installing slurm-wlm and munge"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
fi

work=$(mktemp -d /tmp/forcesweep-slurm.XXXXXX)
conf=$work/slurm.conf
export SLURM_CONF=$conf
pids=()
cleanup() {
  for f in "$work"/slurmd.pid "$work"/slurmctld.pid "$work"/munged.pid; do
    [ -f "$f" ] && kill "$(cat "$f")" 2>/dev/null || true
  done
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  sleep 0.5
  [ -n "${FORCESWEEP_SLURM_KEEP:-}" ] && echo "kept $work" >&2 || rm -rf "$work"
}
trap cleanup EXIT INT TERM

# munge, with its own key, socket and pid file (no system service touched)
mkdir -p "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 700 "$work/munge"
chmod 400 "$work/munge/munge.key"
munged --force --key-file="$work/munge/munge.key" --socket="$work/munge/munge.socket" \
  --pid-file="$work/munged.pid" --log-file="$work/munged.log" --seed-file="$work/munge/seed"
export MUNGE_SOCKET=$work/munge/munge.socket

host=$(hostname -s)
port=$((20000 + RANDOM % 20000))
mkdir -p "$work/state" "$work/spool"
cat >"$conf" <<EOF
ClusterName=forcesweep-ci
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
MpiDefault=none
DependencyParameters=kill_invalid_depend
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
EOF
slurmctld -f "$conf"
slurmd -f "$conf"
for _ in $(seq 1 60); do
  sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)' && break
  sleep 0.5
done
sinfo -h -o %t | grep -qE '^(idle|mix|alloc)' || { echo "slurm test: the node did not come up" >&2; cat "$work"/slurm*.log >&2; exit 1; }

export FORCESWEEP=$bin XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}
cd "$work"
cat >study.toml <<EOF
rollouts = 12
duration = 0.6
batch = 4
EOF
study=(montecarlo --config "$work/study.toml" --cpu)
sweep=(sweep --arm paper:5 --target 0.5,2.5 --at 2:1 --at 4:0.5 --grid 24,20,16 --cpu)

ids=()
read -r a m < <("$repo/scripts/slurm-array.sh" 4 "$work/study" "${study[@]}")
ids+=("$a" "$m")
read -r a m < <("$repo/scripts/slurm-array.sh" 4 "$work/sweep" "${sweep[@]}")
ids+=("$a" "$m")

# the unsplit runs, meanwhile
"$bin" "${study[@]}" --out "$work/study-whole" 2>/dev/null
"$bin" "${sweep[@]}" --out "$work/sweep-whole" 2>/dev/null

deadline=$((SECONDS + 90))
while squeue -h -j "$(IFS=,; echo "${ids[*]}")" 2>/dev/null | grep -q .; do
  if [ $SECONDS -gt $deadline ]; then
    echo "slurm test: jobs still queued after 90 s" >&2
    squeue >&2
    exit 1
  fi
  sleep 0.5
done

passed=0 failed=0
for name in study sweep; do
  if [ -d "$work/$name" ] && diff -r --exclude=run.json "$work/$name-whole" "$work/$name" >"$work/$name.diff"; then
    passed=$((passed + 1))
  else
    failed=$((failed + 1))
    echo "slurm test: the merged $name differs from the unsplit run (or is missing):" >&2
    [ -f "$work/$name.diff" ] && head -20 "$work/$name.diff" >&2
    cat "$work/$name.shards"/*.log >&2 2>/dev/null || true
  fi
done
echo "slurm: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
