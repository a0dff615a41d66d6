#!/usr/bin/env bash
# Stops the Slurm daemons scripts/slurm/setup.sh started (and only those),
# as listed in target/slurm/started.
set -uo pipefail
cd "$(dirname "$0")/../.."
sudo=$([ "$(id -u)" = 0 ] || echo sudo)
state=target/slurm/started
[ -e "$state" ] || exit 0
for daemon in slurmd slurmctld munged; do
  if grep -qx "$daemon" "$state"; then
    $sudo pkill -x "$daemon" && echo "slurm: stopped $daemon"
  fi
done
rm -f "$state"
