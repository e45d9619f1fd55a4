#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for trying and testing campaign job arrays:
#
#   tools/slurm/local-cluster.sh start    # installs slurm-wlm and munge if missing (apt-get)
#   export SLURM_CONF=/tmp/feasible-slurm/slurm.conf
#   sbatch ...; squeue; ...
#   tools/slurm/local-cluster.sh status
#   tools/slurm/local-cluster.sh stop
#
# Everything lives in FEASIBLE_SLURM_DIR (default /tmp/feasible-slurm): slurm.conf, the
# state and spool folders, the logs and the pid files. munged runs as the `munge` user with
# the key the package installed, on a socket in that folder; slurmctld and slurmd run as
# root in the background. `stop` ends the three by their pid files and nothing else.
# Needs root (slurmd starts jobs as their user; apt-get installs).
set -euo pipefail

dir="${FEASIBLE_SLURM_DIR:-/tmp/feasible-slurm}"
conf="$dir/slurm.conf"
sock="$dir/munge/munge.socket"

log() { echo "local-cluster: $*" >&2; }

install_packages() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null \
        && command -v sbatch >/dev/null && command -v munged >/dev/null; then
        return
    fi
    log "installing slurm-wlm and munge (apt-get)"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
}

running() { # pid file -> whether its process is alive
    [[ -s "$1" ]] && kill -0 "$(cat "$1")" 2>/dev/null
}

write_conf() {
    local cpus mem
    cpus=$(nproc)
    # slurmd refuses a node that claims more memory than it has: leave some headroom.
    mem=$(awk '/MemTotal/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)
    cat >"$conf" <<CONF
ClusterName=feasible
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sock
SlurmctldPort=16817
SlurmdPort=16818
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
# No cgroups in a container: track a job's processes through /proc, bind nothing.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
# Without accounting storage sacct has nothing; squeue and the output files are enough.
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
MinJobAge=300
KillWait=10
Waittime=0
NodeName=localhost CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
}

start_munge() {
    if running "$dir/munge/munged.pid"; then
        return
    fi
    mkdir -p "$dir/munge"
    chown munge:munge "$dir/munge"
    # Clients (slurmctld, slurmd, sbatch as root) reach the socket through this folder.
    chmod 0711 "$dir/munge"
    runuser -u munge -- /usr/sbin/munged \
        --socket="$sock" \
        --pid-file="$dir/munge/munged.pid" \
        --log-file="$dir/munge/munged.log" \
        --seed-file="$dir/munge/munged.seed" \
        --key-file=/etc/munge/munge.key
    # munged daemonizes once its socket is ready.
}

wait_node_idle() {
    local i
    for i in $(seq 1 150); do
        if SLURM_CONF="$conf" sinfo -h -n localhost -o '%T' 2>/dev/null | grep -qx 'idle'; then
            return 0
        fi
        sleep 0.2
    done
    log "the node did not become idle within 30 s:"
    SLURM_CONF="$conf" sinfo -N -l >&2 || true
    tail -n 20 "$dir/slurmctld.log" "$dir/slurmd.log" >&2 || true
    return 1
}

start() {
    local t0
    t0=$(date +%s%N)
    install_packages
    mkdir -p "$dir/state" "$dir/spool"
    write_conf
    start_munge
    if ! running "$dir/slurmctld.pid"; then
        SLURM_CONF="$conf" /usr/sbin/slurmctld -f "$conf" -i
    fi
    if ! running "$dir/slurmd.pid"; then
        SLURM_CONF="$conf" /usr/sbin/slurmd -f "$conf"
    fi
    wait_node_idle
    log "up in $((($(date +%s%N) - t0) / 1000000)) ms; export SLURM_CONF=$conf"
}

stop_one() { # name pid-file
    local pid i
    if ! running "$2"; then
        return
    fi
    pid=$(cat "$2")
    kill "$pid" 2>/dev/null || true
    for i in $(seq 1 50); do
        kill -0 "$pid" 2>/dev/null || return 0
        sleep 0.1
    done
    log "$1 (pid $pid) did not stop within 5 s; killing it"
    kill -KILL "$pid" 2>/dev/null || true
}

stop() {
    stop_one slurmd "$dir/slurmd.pid"
    stop_one slurmctld "$dir/slurmctld.pid"
    stop_one munged "$dir/munge/munged.pid"
    log "stopped"
}

status() {
    local ok=0 p
    for p in "munged:$dir/munge/munged.pid" "slurmctld:$dir/slurmctld.pid" "slurmd:$dir/slurmd.pid"; do
        if running "${p#*:}"; then
            echo "${p%%:*}: running (pid $(cat "${p#*:}"))"
        else
            echo "${p%%:*}: not running"
            ok=1
        fi
    done
    if [[ $ok == 0 ]]; then
        SLURM_CONF="$conf" sinfo
    fi
    return $ok
}

case "${1:-}" in
start) start ;;
stop) stop ;;
status) status ;;
*)
    echo "usage: $0 start|stop|status" >&2
    exit 2
    ;;
esac
