#!/usr/bin/env bash
# Installs a single-node SLURM (controller, node daemon, client) and munge from Debian packages;
# about 20 s. Idempotent: does nothing when they are already there.
set -euo pipefail
if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v sbatch >/dev/null \
    && command -v munged >/dev/null; then
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
