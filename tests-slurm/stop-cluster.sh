#!/usr/bin/env bash
# Stop the one-node test cluster that start-cluster.sh started (slurmd,
# slurmctld, munged). Idempotent: daemons that are not running are skipped.
# Leaves /etc/slurm/slurm.conf and the packages in place.
set -uo pipefail

say() { printf 'stop-cluster: %s\n' "$*"; }
RUN=/run/tvr-slurm

stop_pidfile() { # NAME PIDFILE
    local name=$1 pf=$2 pid
    if [ -s "$pf" ] && pid=$(cat "$pf") && kill -0 "$pid" 2>/dev/null; then
        say "stopping $name (pid $pid)"
        kill "$pid"
        for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
        if kill -0 "$pid" 2>/dev/null; then
            say "$name did not stop in 10 s; SIGKILL"
            kill -9 "$pid" 2>/dev/null
        fi
        rm -f "$pf"
    else
        say "$name not running"
    fi
}

# Cancel what is left so that slurmd's steps end with it.
if [ -s "$RUN/slurmctld.pid" ] && kill -0 "$(cat "$RUN/slurmctld.pid")" 2>/dev/null; then
    scancel --full --quiet --user=root 2>/dev/null || true
fi
stop_pidfile slurmd "$RUN/slurmd.pid"
stop_pidfile slurmctld "$RUN/slurmctld.pid"
stop_pidfile munged /run/munge/munged.pid
exit 0
