#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for trying `drdp study --slurm` without a cluster:
# MUNGE and Slurm's two daemons as background processes, with their key, state, spool and logs
# all under one folder (nothing in /etc is touched).
#
#   scripts/slurm-local.sh up DIR     # start; prints `export SLURM_CONF=DIR/slurm.conf`
#   scripts/slurm-local.sh down DIR   # stop every daemon started from DIR
#   scripts/slurm-local.sh status DIR # sinfo + squeue
#
# Needs Debian's packages: apt-get install slurm-wlm munge. Runs as root (the daemons, and the
# jobs, run as the user who starts them; SlurmUser is that user). Ports: $DRDP_SLURM_PORT and
# the next one (default 16817, 16818), so a real Slurm on 6817/6818 is left alone.
set -euo pipefail

cmd=${1:-}
dir=${2:-}
if [[ -z "$cmd" || -z "$dir" ]]; then
    echo "usage: $0 up|down|status DIR" >&2
    exit 2
fi
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
conf="$dir/slurm.conf"
export SLURM_CONF="$conf"

missing=()
for tool in munged mungekey slurmctld slurmd sbatch sinfo squeue scontrol; do
    command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
done

running() { [[ -f "$1" ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

stop_pid() {
    local f=$1
    if [[ -f "$f" ]]; then
        local pid
        pid=$(cat "$f")
        if kill -0 "$pid" 2>/dev/null; then
            kill "$pid" 2>/dev/null || true
            for _ in $(seq 50); do
                kill -0 "$pid" 2>/dev/null || break
                sleep 0.1
            done
            kill -9 "$pid" 2>/dev/null || true
        fi
        rm -f "$f"
    fi
}

case "$cmd" in
up)
    if ((${#missing[@]})); then
        echo "slurm-local: missing ${missing[*]}: apt-get install slurm-wlm munge" >&2
        exit 1
    fi
    mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/log"
    chmod 700 "$dir/munge"
    host=$(hostname -s)
    user=$(id -un)
    cpus=$(nproc)
    mem_mb=$(awk '/MemTotal/ {print int($2 / 1024)}' /proc/meminfo)
    # Leave the OS some room; Slurm refuses a node that reports less than it was told.
    mem_mb=$((mem_mb > 4096 ? mem_mb - 2048 : mem_mb / 2))
    port=${DRDP_SLURM_PORT:-16817}

    [[ -f "$dir/munge/munge.key" ]] || mungekey --create --keyfile="$dir/munge/munge.key" >/dev/null
    chmod 600 "$dir/munge/munge.key"
    if ! running "$dir/munge/munged.pid"; then
        munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.sock" \
            --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" \
            --seed-file="$dir/munge/munged.seed"
    fi

    cat >"$conf" <<EOF
# Written by scripts/slurm-local.sh: one node ($host, $cpus CPUs, $mem_mb MB), one partition.
ClusterName=drdplocal
SlurmctldHost=$host
SlurmUser=$user
SlurmdUser=$user
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.sock
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
# No cgroups in a container: track job processes by parent id, no task binding.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
SchedulerType=sched/backfill
MpiDefault=none
SwitchType=switch/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
ReturnToService=2
KillWait=10
MinJobAge=600
SlurmdTimeout=60
NodeName=$host CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

    # -c: a fresh controller state (no jobs left over from an earlier `up` in this folder).
    running "$dir/slurmctld.pid" || slurmctld -c -f "$conf"
    running "$dir/slurmd.pid" || slurmd -f "$conf"

    for _ in $(seq 100); do
        state=$(sinfo -h -N -o '%T' 2>/dev/null | head -n1 || true)
        if [[ "$state" == idle* || "$state" == mixed* || "$state" == allocated* ]]; then
            echo "slurm-local: up — node $host ($cpus CPUs, $mem_mb MB) $state; logs in $dir/log" >&2
            echo "export SLURM_CONF=$conf"
            exit 0
        fi
        sleep 0.2
    done
    echo "slurm-local: the node did not come up (state '${state:-none}'); see $dir/log/slurmctld.log and slurmd.log" >&2
    tail -n 5 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 2>/dev/null || true
    exit 1
    ;;
down)
    # Jobs first (their processes are the daemons' children), then the daemons.
    if [[ -f "$conf" ]] && command -v scancel >/dev/null 2>&1; then
        scancel --quiet --full -u "$(id -un)" 2>/dev/null || true
    fi
    stop_pid "$dir/slurmd.pid"
    stop_pid "$dir/slurmctld.pid"
    stop_pid "$dir/munge/munged.pid"
    echo "slurm-local: down ($dir)" >&2
    ;;
status)
    sinfo
    squeue
    ;;
*)
    echo "usage: $0 up|down|status DIR" >&2
    exit 2
    ;;
esac
