#!/usr/bin/env bash
# A real single-node Slurm for the opt-in end-to-end test (tests/cluster.rs,
# `real_slurm_runs_a_campaign_with_a_killed_task`; docs/CLUSTER.md): installs Debian's
# slurm-wlm and munge when missing, writes a minimal slurm.conf for this host (no cgroups,
# no accounting), starts munged, slurmctld and slurmd, and waits for the node to be idle.
# Needs root. `tests/slurm/setup.sh stop` shuts the daemons down again.
set -euo pipefail
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
STATE=/var/tmp/jamrheo-slurm
if [ "${1:-start}" = stop ]; then
  $SUDO scontrol shutdown >/dev/null 2>&1 || true
  sleep 1
  for p in slurmd slurmctld munged; do
    [ -f "$STATE/$p.pid" ] && $SUDO kill "$(cat "$STATE/$p.pid")" 2>/dev/null || true
  done
  exit 0
fi
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq slurm-wlm munge >/dev/null
fi
host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))
$SUDO mkdir -p "$STATE/spool/ctld" "$STATE/spool/d" "$STATE/log" /etc/slurm /run/munge /var/log/munge /var/lib/munge
$SUDO tee /etc/slurm/slurm.conf >/dev/null <<CONF
# written by jamrheo tests/slurm/setup.sh: one node, no cgroups, no accounting
ClusterName=jamrheo-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$STATE/spool/ctld
SlurmdSpoolDir=$STATE/spool/d
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$STATE/log/slurmctld.log
SlurmdLogFile=$STATE/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
KillWait=30
MaxArraySize=1001
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$host CPUs=$cpus RealMemory=$mem Features=jamrheo State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
CONF
# Slurm 22.05 (bookworm) has no CgroupPlugin=disabled; with ProctrackType=linuxproc and
# TaskPlugin=none the autodetected plugin only loads
printf '# written by jamrheo tests/slurm/setup.sh\nCgroupPlugin=autodetect\nIgnoreSystemd=yes\n' | $SUDO tee /etc/slurm/cgroup.conf >/dev/null
if [ ! -s /etc/munge/munge.key ]; then
  $SUDO dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
fi
$SUDO chown -R munge:munge /etc/munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
$SUDO chmod 0400 /etc/munge/munge.key
if ! pgrep -x munged >/dev/null; then
  $SUDO runuser -u munge -- /usr/sbin/munged --pid-file=/run/munge/munged.pid
  cp /run/munge/munged.pid "$STATE/munged.pid" 2>/dev/null || true
fi
pgrep -x slurmctld >/dev/null || $SUDO slurmctld
pgrep -x slurmd >/dev/null || $SUDO slurmd
for _ in $(seq 1 60); do
  if sinfo -h -o %t 2>/dev/null | grep -qE '^idle'; then
    sinfo
    exit 0
  fi
  sleep 1
done
echo "slurm did not come up; logs in $STATE/log" >&2
sinfo >&2 || true
tail -20 "$STATE/log/slurmctld.log" "$STATE/log/slurmd.log" >&2 || true
exit 1
