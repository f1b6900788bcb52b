#!/usr/bin/env bash
# Starts a one-node Slurm cluster on this (Debian or Ubuntu) machine from the
# distribution's slurm-wlm and munge packages: this host, all its cores, partition
# `local`. For trying the sweep's job array locally and for CI. Run as root; idempotent;
# prints the node state last (e.g. "local* idle 2").
#
# Stop it with `scontrol shutdown` (slurmctld and slurmd) and by ending munged by its pid
# (/run/munge/munged.pid).
set -euo pipefail
if ! command -v slurmctld >/dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi
host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm \
    /run/munge /var/lib/munge /var/log/munge /etc/munge
cat > /etc/slurm/slurm.conf <<CONF
ClusterName=local
SlurmctldHost=$host
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmUser=root
SlurmdUser=root
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ReturnToService=2
MpiDefault=none
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
[ -s /etc/munge/munge.key ] || dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
chown -R munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge 2>/dev/null || true
chmod 400 /etc/munge/munge.key
munge_ok() { munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1; }
munge_ok || su -s /bin/sh munge -c "/usr/sbin/munged" || /usr/sbin/munged --force
for _ in $(seq 1 10); do munge_ok && break; sleep 0.5; done
scontrol ping 2>/dev/null | grep -q UP || /usr/sbin/slurmctld
for _ in $(seq 1 20); do scontrol ping 2>/dev/null | grep -q UP && break; sleep 0.5; done
sinfo -h -o '%T' 2>/dev/null | grep -qE 'idle|mixed|alloc' || /usr/sbin/slurmd
for _ in $(seq 1 30); do sinfo -h -o '%T' 2>/dev/null | grep -qE 'idle|mixed|alloc' && break; sleep 1; done
sinfo -h -o '%P %T %c'
