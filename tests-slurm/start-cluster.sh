#!/usr/bin/env bash
# Start a one-node SLURM cluster on this host (slurmctld + slurmd + munged),
# for the launcher tests. No systemd needed: the daemons are started directly.
# Must run as root. Idempotent: a second run finds the daemons up and the
# node idle and does nothing more.
#
# Environment:
#   TVR_SLURM_CPUS  CPUs declared for the node (default: max(8, real CPUs)),
#                   more than the real ones so that N+1 ranks fit on 2 cores.
set -euo pipefail

say() { printf 'start-cluster: %s\n' "$*"; }
die() { printf 'start-cluster: error: %s\n' "$*" >&2; exit 1; }

[ "$(id -u)" -eq 0 ] || die "must run as root"

CONF=/etc/slurm/slurm.conf
MARK="# written by translucentvr tests-slurm/start-cluster.sh"
STATE=/var/spool/slurmctld
SPOOL=/var/spool/slurmd
LOGS=/var/log/slurm
RUN=/run/tvr-slurm

# 1. Packages (only what is missing).
need=()
for p in slurmctld slurmd slurm-client munge; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || need+=("$p")
done
# Slurm's mpi/pmix plugin dlopens /usr/lib/x86_64-linux-gnu/pmix2/lib/libpmix.so,
# the unversioned name that only libpmix-dev ships (Debian's slurm packages do
# not depend on it); without it `srun --mpi=pmix` fails with "pmi/pmix: can not
# load PMIx library".
compgen -G '/usr/lib/*/pmix2/lib/libpmix.so' >/dev/null || need+=(libpmix-dev)
if [ ${#need[@]} -gt 0 ]; then
    say "installing ${need[*]} (apt-get)"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    # slurm-wlm-basic-plugins (mpi/pmix, select/cons_tres, ...) comes with slurmd.
    apt-get install -y -q --no-install-recommends "${need[@]}" >/tmp/tvr-slurm-apt.log 2>&1 \
        || { tail -20 /tmp/tvr-slurm-apt.log >&2; die "apt-get install failed (log /tmp/tvr-slurm-apt.log)"; }
else
    say "packages present: slurmctld slurmd slurm-client munge libpmix-dev"
fi

# 2. munge key and munged.
if [ ! -s /etc/munge/munge.key ]; then
    say "creating /etc/munge/munge.key"
    mkdir -p /etc/munge
    if command -v mungekey >/dev/null; then mungekey --create --keyfile=/etc/munge/munge.key --force
    else dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none; fi
fi
chown -R munge:munge /etc/munge
chmod 0700 /etc/munge
chmod 0400 /etc/munge/munge.key
mkdir -p /run/munge /var/lib/munge /var/log/munge
chown munge:munge /run/munge /var/lib/munge /var/log/munge
chmod 0755 /run/munge
if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    say "munged already running"
else
    say "starting munged"
    runuser -u munge -- /usr/sbin/munged --force
    for _ in $(seq 1 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.2; done
    munge -n | unmunge >/dev/null || die "munged does not answer (see /var/log/munge/munged.log)"
fi

# 3. slurm.conf for this host.
host=$(hostname -s)
real_cpus=$(slurmd -C 2>/dev/null | sed -n 's/.*CPUs=\([0-9]*\).*/\1/p' | head -1)
real_cpus=${real_cpus:-$(nproc)}
cpus=${TVR_SLURM_CPUS:-$(( real_cpus > 8 ? real_cpus : 8 ))}
mem=$(slurmd -C 2>/dev/null | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' | head -1)
mem=${mem:-1000}
if [ -e "$CONF" ] && ! head -1 "$CONF" | grep -qF "$MARK"; then
    die "$CONF exists and was not written by this script; not touching a real cluster's config"
fi
mkdir -p /etc/slurm "$STATE" "$SPOOL" "$LOGS" "$RUN"
new=$(mktemp)
cat >"$new" <<CONFEOF
$MARK
# One node, this host. CPUs=$cpus is declared on purpose (the host has
# $real_cpus): config_overrides makes slurmd accept it, so that N+1 MPI ranks
# fit on a small machine.
ClusterName=tvr
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SlurmdParameters=config_overrides
ReturnToService=2
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
StateSaveLocation=$STATE
SlurmdSpoolDir=$SPOOL
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=$LOGS/slurmctld.log
SlurmdLogFile=$LOGS/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
SlurmctldPort=6817
SlurmdPort=6818
InactiveLimit=0
KillWait=5
MinJobAge=30
Waittime=0
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
CONFEOF
changed=0
if ! cmp -s "$new" "$CONF" 2>/dev/null; then
    install -m 0644 "$new" "$CONF"
    changed=1
    say "wrote $CONF (NodeName=$host CPUs=$cpus, real $real_cpus)"
else
    say "$CONF up to date"
fi
rm -f "$new"

alive() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

# 4. Daemons. A config change restarts them.
if [ "$changed" = 1 ]; then
    for pf in "$RUN/slurmd.pid" "$RUN/slurmctld.pid"; do
        if alive "$pf"; then say "restarting for the new config: stopping pid $(cat "$pf")"; kill "$(cat "$pf")"; fi
    done
    sleep 1
fi
if alive "$RUN/slurmctld.pid"; then
    say "slurmctld already running (pid $(cat "$RUN/slurmctld.pid"))"
else
    say "starting slurmctld (log $LOGS/slurmctld.log)"
    /usr/sbin/slurmctld -c    # -c: start clean, no jobs from an earlier run
fi
for _ in $(seq 1 60); do scontrol ping 2>/dev/null | grep -q UP && break; sleep 0.5; done
scontrol ping | grep -q UP || { tail -20 "$LOGS/slurmctld.log" >&2; die "slurmctld does not answer"; }
if alive "$RUN/slurmd.pid"; then
    say "slurmd already running (pid $(cat "$RUN/slurmd.pid"))"
else
    say "starting slurmd (log $LOGS/slurmd.log)"
    /usr/sbin/slurmd
fi

# 5. Wait (bounded) for the node to be idle.
state=""
for _ in $(seq 1 60); do
    state=$(sinfo -h -n "$host" -o '%T' 2>/dev/null | head -1)
    case "$state" in
        idle|mixed|allocated) break ;;
        down*|drain*|fail*) scontrol update NodeName="$host" State=RESUME 2>/dev/null || true ;;
    esac
    sleep 1
done
case "$state" in
    idle|mixed|allocated) ;;
    *) tail -20 "$LOGS/slurmd.log" >&2; tail -20 "$LOGS/slurmctld.log" >&2
       die "node $host is '$state' after 60 s (logs in $LOGS)";;
esac
say "cluster up: $(sinfo -h -o '%P %a %D %T %N %c CPUs')"
say "srun --mpi=list: $(srun --mpi=list 2>&1 | tr '\n' ' ')"
