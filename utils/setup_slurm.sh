#!/usr/bin/env bash
# A local one-node Slurm cluster, for the tests and for trying the Slurm backend (utils/slurm.sh);
# not for production. Installs Debian's slurm-wlm and munge where they are missing (as root), writes
# a slurm.conf for this host under <dir>, and starts munged, slurmctld and slurmd:
#   utils/setup_slurm.sh [<dir>]          start (or find running) the cluster of <dir>
#   utils/setup_slurm.sh --stop [<dir>]   stop its daemons
#   utils/setup_slurm.sh --install        only install the packages (tests/run.sh does, before pytest)
# <dir> defaults to $VSYNTH_SLURM_DIR or /tmp/vsynth-slurm. On success it prints the line
#   export SLURM_CONF=<dir>/slurm.conf
# which the Slurm commands (and utils/slurm.sh) need to find this cluster.
set -euo pipefail

stop=false
install_only=false
case "${1:-}" in
  --stop) stop=true; shift ;;
  --install) install_only=true; shift ;;
esac
dir=${1:-${VSYNTH_SLURM_DIR:-/tmp/vsynth-slurm}}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd -P)

stop_daemons() {  # both at once, then wait (up to 5 s) for them to go
  local name pids=()
  for name in slurmd slurmctld; do
    if [ -f "$dir/run/$name.pid" ]; then
      pids+=("$(cat "$dir/run/$name.pid")")
      kill "${pids[-1]}" 2>/dev/null || true
      rm -f "$dir/run/$name.pid"
    fi
  done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  done
}
if [ "$stop" = true ]; then
  stop_daemons
  echo "$0: stopped the cluster of $dir"
  exit 0
fi

if ! command -v slurmctld > /dev/null || ! command -v munged > /dev/null; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "$0: slurm-wlm and munge are not installed, and installing them needs root" >&2
    exit 1
  fi
  echo "$0: installing Debian's slurm-wlm and munge (about 20 s)" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y slurm-wlm munge > "$dir/apt.log" 2>&1 ||
    { apt-get update > "$dir/apt.log" 2>&1 && apt-get install -y slurm-wlm munge >> "$dir/apt.log" 2>&1; } ||
    { echo "$0: apt-get install slurm-wlm munge failed; see $dir/apt.log" >&2; exit 1; }
fi
[ "$install_only" = true ] && exit 0

# munge: one key, the daemon as the munge user.
if ! munge -n 2> /dev/null | unmunge > /dev/null 2>&1; then
  mkdir -p /etc/munge /run/munge /var/log/munge /var/lib/munge
  [ -f /etc/munge/munge.key ] || mungekey -c -k /etc/munge/munge.key
  chown -R munge: /etc/munge /run/munge /var/log/munge /var/lib/munge
  chmod 0700 /etc/munge /var/log/munge /var/lib/munge
  chmod 0400 /etc/munge/munge.key
  su -s /bin/sh munge -c "munged"
  for _ in $(seq 50); do munge -n 2> /dev/null | unmunge > /dev/null 2>&1 && break; sleep 0.1; done
  munge -n | unmunge > /dev/null || { echo "$0: munged does not answer" >&2; exit 1; }
fi

host=$(hostname -s)
cpus=$(nproc)
mem=$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)
mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/run"
conf=$dir/slurm.conf
cat > "$conf.tmp" <<EOF
# A one-node cluster for localhost, written by utils/setup_slurm.sh (not for production).
ClusterName=vsynth
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
ReturnToService=2
MpiDefault=none
SchedulerType=sched/backfill
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=${VSYNTH_SLURMCTLD_PORT:-6817}
SlurmdPort=${VSYNTH_SLURMD_PORT:-6818}
MaxArraySize=10001
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
mv "$conf.tmp" "$conf"
export SLURM_CONF=$conf

running() { [ -f "$dir/run/$1.pid" ] && kill -0 "$(cat "$dir/run/$1.pid")" 2>/dev/null; }
running slurmctld || slurmctld -f "$conf"
for _ in $(seq 100); do scontrol ping 2> /dev/null | grep -q UP && break; sleep 0.1; done
running slurmd || slurmd -f "$conf"
for _ in $(seq 200); do
  state=$(sinfo -h -N -o %T 2> /dev/null | head -n 1)
  case "$state" in idle*|mixed*|allocated*) break ;; esac
  sleep 0.1
done
case "${state:-}" in
  idle*|mixed*|allocated*) ;;
  *) echo "$0: the node did not come up (state '${state:-none}'); see $dir/log/" >&2; exit 1 ;;
esac
echo "export SLURM_CONF=$conf"
