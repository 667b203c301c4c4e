#!/usr/bin/env bash
# A one-node Slurm cluster on localhost in a folder of its own (tests/slurm.rs).
#   cluster.sh start DIR   munged with a key made on the spot, slurmctld and
#                          slurmd with a minimal slurm.conf, all under DIR;
#                          waits until the node is idle. On any failure it stops
#                          what it started and exits 1 with the reason.
#   cluster.sh stop DIR    stops the three daemons (by the pids in DIR).
# Clients find the cluster with SLURM_CONF=DIR/slurm.conf.
set -euo pipefail
cmd=${1:?usage: cluster.sh start|stop DIR}
dir=$(realpath -m "${2:?usage: cluster.sh start|stop DIR}")
# Ports of this cluster (not the Slurm defaults, so a real one beside it is left alone).
ctld_port=${ITIRE_SLURMCTLD_PORT:-16817}
slurmd_port=${ITIRE_SLURMD_PORT:-16818}

stop() {
  for d in slurmd slurmctld munged; do
    local pidfile="$dir/$d.pid"
    [ -s "$pidfile" ] || continue
    local pid
    pid=$(cat "$pidfile")
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
    rm -f "$pidfile"
  done
}

fail() {
  echo "cluster.sh: $*" >&2
  for log in munged slurmctld slurmd; do
    [ -s "$dir/$log.log" ] && { echo "--- $dir/$log.log (last lines)" >&2; tail -n 15 "$dir/$log.log" >&2; }
  done
  stop
  exit 1
}

case "$cmd" in
stop) stop; exit 0 ;;
start) ;;
*) echo "usage: cluster.sh start|stop DIR" >&2; exit 2 ;;
esac

for b in munged slurmctld slurmd sinfo sbatch; do
  command -v "$b" >/dev/null || PATH="$PATH:/usr/sbin"
  command -v "$b" >/dev/null || fail "$b not found (Debian packages slurm-wlm and munge; .ci/run installs them)"
done
trap 'fail "failed at line $LINENO: $BASH_COMMAND"' ERR
mkdir -p "$dir/state" "$dir/spool"
chmod 700 "$dir"
user=$(id -un)
host=$(hostname -s)

# Munge: a fresh key, its own socket.
dd if=/dev/urandom of="$dir/munge.key" bs=1024 count=1 status=none
chmod 400 "$dir/munge.key"
munged --force --key-file="$dir/munge.key" --socket="$dir/munge.socket" \
  --pid-file="$dir/munged.pid" --log-file="$dir/munged.log" --seed-file="$dir/munged.seed" \
  || fail "munged did not start"
for _ in $(seq 50); do [ -S "$dir/munge.socket" ] && break; sleep 0.1; done
[ -S "$dir/munge.socket" ] || fail "munged made no socket"

cpus=$(nproc)
cat > "$dir/slurm.conf" <<CONF
ClusterName=itire-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SlurmdTimeout=60
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$dir/slurm.conf"
slurmctld -f "$SLURM_CONF" || fail "slurmctld did not start"
slurmd -f "$SLURM_CONF" || fail "slurmd did not start"
# The node answers idle within 30 s, or the cluster is no good.
for _ in $(seq 60); do
  state=$(sinfo -h -N -o '%T' 2>/dev/null | head -n 1 || true)
  [ "$state" = idle ] && { echo "cluster.sh: node $host idle ($cpus CPUs), SLURM_CONF=$SLURM_CONF"; exit 0; }
  [ -s "$dir/slurmd.pid" ] && ! kill -0 "$(cat "$dir/slurmd.pid")" 2>/dev/null && fail "slurmd exited"
  sleep 0.5
done
fail "the node is not idle after 30 s (state: ${state:-none})"
