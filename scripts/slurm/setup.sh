#!/usr/bin/env bash
# Starts a one-node Slurm cluster on this machine for the Slurm check
# (tests/slurm.rs, issue 20): installs Debian's slurmctld, slurmd,
# slurm-client and munge, writes a slurm.conf with this host as controller
# and only node (its cores, no cgroups, no accounting database), and starts
# munged, slurmctld and slurmd. What it started is written to
# target/slurm/started, which scripts/slurm/stop.sh reads to stop exactly
# those. Run by .ci/run before the tests; fails loudly if the cluster does
# not come up.
set -euo pipefail
cd "$(dirname "$0")/../.."
sudo=$([ "$(id -u)" = 0 ] || echo sudo)
packages="slurmctld slurmd slurm-client munge"
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  $sudo apt-get install -y -q $packages >&2 ||
    { $sudo apt-get update -q >&2 && $sudo apt-get install -y -q $packages >&2; } || {
    echo "slurm: FAILED to install $packages (apt-get)" >&2
    exit 1
  }
fi
mkdir -p target/slurm
state=target/slurm/started
: >"$state"
host=$(hostname -s)
cores=$(nproc)

# munge: a key, and its daemon as its own user.
if [ ! -s /etc/munge/munge.key ]; then
  $sudo sh -c 'dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null'
fi
$sudo chown munge:munge /etc/munge/munge.key
$sudo chmod 400 /etc/munge/munge.key
$sudo mkdir -p /run/munge /var/log/munge /var/lib/munge
$sudo chown munge:munge /run/munge /var/log/munge /var/lib/munge
if ! pgrep -x munged >/dev/null; then
  $sudo runuser -u munge -- /usr/sbin/munged
  echo munged >>"$state"
fi

$sudo mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
$sudo tee /etc/slurm/slurm.conf >/dev/null <<CONF
# Written by rig's scripts/slurm/setup.sh: a one-node cluster for CI.
ClusterName=rig-ci
SlurmctldHost=$host
AuthType=auth/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
MinJobAge=5
NodeName=$host CPUs=$cores State=UNKNOWN
PartitionName=rig Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
if ! pgrep -x slurmctld >/dev/null; then
  $sudo slurmctld
  echo slurmctld >>"$state"
fi
if ! pgrep -x slurmd >/dev/null; then
  $sudo slurmd
  echo slurmd >>"$state"
fi
for _ in $(seq 1 60); do
  if sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
    echo "slurm: one-node cluster up on $host ($cores CPUs): $(sinfo --version)"
    exit 0
  fi
  sleep 0.5
done
echo "slurm: FAILED: the node did not come up (sinfo: $(sinfo -h 2>&1 | head -3))" >&2
tail -5 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2 || true
exit 1
