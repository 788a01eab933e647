#!/usr/bin/env bash
# A single-node Slurm from nothing, for tests/slurm/run.sh (issue 15): munged, slurmctld and
# slurmd started by hand (no systemd), everything under one private folder (config, state,
# spool, logs, the munge socket and key), on free ports; stopped by the pids it wrote.
#   tests/slurm/cluster.sh start DIR    writes DIR/slurm.conf, starts the daemons, waits for the
#                                       node to show idle in sinfo; prints `export SLURM_CONF=...`
#   tests/slurm/cluster.sh stop DIR     stops what `start` started (by pid), nothing else
# The daemons run as the calling user (root in CI: slurmd must be root to start jobs as others;
# here every job is the caller's own). The node has the machine's cores and memory.
set -euo pipefail

die() { echo "slurm-cluster: $*" >&2; exit 1; }

# A free TCP port on localhost (the kernel's pick; a test must not clash with a real Slurm).
free_port() {
  /usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

write_conf() {
  local dir=$1 node cpus mem_mb
  node=$(hostname -s)
  cpus=$(nproc)
  # Slurm refuses a node that reports less memory than configured: leave it 5 % and 256 MiB.
  mem_mb=$(awk '/MemTotal/ {printf "%d", $2 / 1024 * 0.95 - 256}' /proc/meminfo)
  mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/munge"
  cat > "$dir/slurm.conf.tmp" <<EOF
# Written by tests/slurm/cluster.sh: one node, this machine.
ClusterName=avdtest
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$(free_port)
SlurmdPort=$(free_port)
SlurmUser=$(id -un)
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
MinJobAge=300
KillWait=5
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=avd Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
  mv "$dir/slurm.conf.tmp" "$dir/slurm.conf"
}

start_munge() {
  local dir=$1
  if [ ! -f "$dir/munge/munge.key" ]; then
    # A key of its own (mungekey from munge 0.5.14 on; dd as the fallback), readable by the owner
    # only, as munged demands.
    if command -v mungekey >/dev/null; then
      mungekey --create --keyfile="$dir/munge/munge.key" --force
    else
      dd if=/dev/urandom of="$dir/munge/munge.key" bs=1 count=1024 status=none
    fi
    chmod 0400 "$dir/munge/munge.key"
  fi
  chmod 0700 "$dir/munge"
  # --force: munged distrusts a socket folder outside /run it did not create with its own owner
  # and group rules; here the folder is the test's own.
  munged --force --socket="$dir/munge/munge.socket" --key-file="$dir/munge/munge.key" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" \
    --seed-file="$dir/munge/munged.seed"
  for _ in $(seq 50); do
    [ -S "$dir/munge/munge.socket" ] && return 0
    sleep 0.1
  done
  die "munged did not create its socket (log: $dir/log/munged.log)"
}

wait_idle() {
  local dir=$1 state
  for _ in $(seq 120); do
    state=$(SLURM_CONF="$dir/slurm.conf" sinfo --noheader --nodes="$(hostname -s)" -o '%T' 2>/dev/null || true)
    case "$state" in
      idle*) return 0 ;;
    esac
    sleep 0.5
  done
  echo "--- slurmctld.log" >&2; tail -20 "$dir/log/slurmctld.log" >&2 || true
  echo "--- slurmd.log" >&2; tail -20 "$dir/log/slurmd.log" >&2 || true
  die "the node did not come up idle in 60 s (sinfo says '${state:-nothing}')"
}

start() {
  local dir
  mkdir -p "$1"
  dir=$(cd "$1" && pwd)
  command -v slurmctld >/dev/null && command -v munged >/dev/null ||
    die "no Slurm here: scripts/install-deps.sh --slurm"
  [ -f "$dir/slurmctld.pid" ] && stop "$dir"
  write_conf "$dir"
  start_munge "$dir"
  # -c: a clean controller (no state from an earlier run of the test); -i: ignore what is left.
  slurmctld -c -i -f "$dir/slurm.conf"
  slurmd -f "$dir/slurm.conf"
  wait_idle "$dir"
  echo "export SLURM_CONF=$dir/slurm.conf"
}

# The pids the daemons wrote: TERM, then KILL after 10 s; pid files removed.
stop_pid() {
  local file=$1 pid
  [ -f "$file" ] || return 0
  pid=$(cat "$file")
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 100); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    kill -9 "$pid" 2>/dev/null || true
  fi
  rm -f "$file"
}

stop() {
  local dir=$1
  stop_pid "$dir/slurmd.pid"
  stop_pid "$dir/slurmctld.pid"
  stop_pid "$dir/munge/munged.pid"
}

case "${1:-}" in
  start) [ $# -eq 2 ] || die "usage: cluster.sh start DIR"; start "$2" ;;
  stop) [ $# -eq 2 ] || die "usage: cluster.sh stop DIR"; stop "$(cd "$2" && pwd)" ;;
  *) echo "usage: tests/slurm/cluster.sh start|stop DIR" >&2; exit 2 ;;
esac
