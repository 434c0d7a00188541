#!/usr/bin/env bash
# Stops the daemons started by start.sh, by the pids they recorded (never by name).
set -uo pipefail
DIR=${SLURM_CI_DIR:-/tmp/slurm-ci}
for d in slurmd slurmctld munged; do
    f="$DIR/$d.pid"
    [ -s "$f" ] || continue
    pid=$(cat "$f")
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    rm -f "$f"
done
