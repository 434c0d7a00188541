#!/usr/bin/env bash
# Starts munged, slurmctld and slurmd by hand (no systemd) for a one-node cluster named ci:
# node `localhost` with this machine's CPUs, partition `debug`, no accounting (so no sacct:
# check jobs with squeue, `scontrol show job` and their output files). State, logs and pid files
# go to $SLURM_CI_DIR (default /tmp/slurm-ci); stop everything with .ci/slurm/stop.sh.
set -euo pipefail
DIR=${SLURM_CI_DIR:-/tmp/slurm-ci}
mkdir -p "$DIR"/{state,spool,log}
CPUS=$(nproc)
HOST=$(hostname -s)

# munge: a key, a socket folder owned by munge, the daemon as user munge.
if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
fi
chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
mkdir -p /run/munge /var/log/munge /var/lib/munge
chown munge:munge /run/munge /var/log/munge /var/lib/munge
chmod 755 /run/munge
if ! munge -n >/dev/null 2>&1; then
    runuser -u munge -- /usr/sbin/munged
    for _ in $(seq 50); do munge -n >/dev/null 2>&1 && break; sleep 0.1; done
fi
# munged writes its own pid file once daemonized; copy it so stop.sh finds every daemon in $DIR.
if [ -s /run/munge/munged.pid ]; then
    cp /run/munge/munged.pid "$DIR/munged.pid"
else
    pgrep -u munge -x -n munged > "$DIR/munged.pid"
fi

mkdir -p /etc/slurm
cat > /etc/slurm/slurm.conf <<CONF
ClusterName=ci
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldTimeout=30
SlurmdTimeout=30
KillWait=10
MinJobAge=600
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$CPUS State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF

# A fresh cluster every time: jobs an earlier run left queued would otherwise be recovered
# and run beside the tests' own (seen when a killed test run's requeued task came back).
rm -rf "${DIR:?}/state" "${DIR:?}/spool"
mkdir -p "$DIR"/{state,spool}
slurmctld
slurmd -N localhost
# Ready when the node is idle.
for _ in $(seq 100); do
    if sinfo -h -o '%T' 2>/dev/null | grep -qx idle; then
        echo "slurm ready: $(sinfo -h -o '%N %c cpus %T')"
        exit 0
    fi
    sleep 0.2
done
echo "slurm did not come up; logs in $DIR/log" >&2
tail -20 "$DIR"/log/*.log >&2 || true
exit 1
