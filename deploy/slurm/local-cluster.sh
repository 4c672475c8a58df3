#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, from Debian's slurm-wlm and munge
# (after ../shared/notes/slurm-single-node.md), for tests and CI.
#
#   deploy/slurm/local-cluster.sh up      install (if missing) and start munged, slurmctld, slurmd
#   deploy/slurm/local-cluster.sh down    stop what `up` started (by pid), nothing else
#   deploy/slurm/local-cluster.sh status  exit 0 when a partition is up with an idle node
#
# `up` needs root (and apt-get when the packages are missing); it exits 3 when
# it cannot start a cluster and says why on its last line. It is idempotent: a
# cluster that already answers is left alone, and `down` then stops nothing.
# Pid files and a record of what was started live in $STATE (default /run/fluxpin-slurm).
set -uo pipefail
STATE=${FLUXPIN_SLURM_STATE:-/run/fluxpin-slurm}
CONF=/etc/slurm/slurm.conf
MARK="# fluxpin local-cluster"

say() { echo "local-cluster: $*"; }
fail() { say "$*"; exit 3; }

ready() {
  command -v sinfo >/dev/null 2>&1 || return 1
  timeout 10 sinfo -h -o '%a %T' 2>/dev/null | grep -Eq '^up (idle|mixed|allocated)'
}

alive() { [ -f "$1" ] && kill -0 "$(cat "$1" 2>/dev/null)" 2>/dev/null; }

up() {
  if ready; then say "a cluster is already up; leaving it alone"; return 0; fi
  [ "$(id -u)" = 0 ] || fail "needs root to start munged/slurmctld/slurmd (uid $(id -u))"
  if ! command -v slurmctld >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
    command -v apt-get >/dev/null 2>&1 || fail "slurm-wlm is not installed and there is no apt-get"
    say "installing slurm-wlm and munge (apt-get)"
    export DEBIAN_FRONTEND=noninteractive
    timeout 300 apt-get update -qq >/dev/null 2>&1 || fail "apt-get update failed or timed out"
    timeout 600 apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null 2>&1 \
      || fail "apt-get install slurm-wlm munge failed or timed out"
  fi
  mkdir -p "$STATE" /etc/munge /var/log/munge /var/lib/munge /run/munge \
    /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /etc/slurm
  if ! alive /run/munge/munged.pid; then
    [ -f /etc/munge/munge.key ] || dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
    chown -R munge:munge /etc/munge /var/log/munge /var/lib/munge /run/munge
    chmod 400 /etc/munge/munge.key
    runuser -u munge -- /usr/sbin/munged --force || fail "munged did not start"
    touch "$STATE/munged.started"
  fi
  if [ -f "$CONF" ] && ! grep -q "^$MARK" "$CONF"; then
    fail "$CONF exists and is not ours; not touching it"
  fi
  local h cpus mem
  h=$(hostname -s)
  cpus=$(nproc)
  mem=$(( $(awk '/MemTotal/{print int($2/1024)}' /proc/meminfo) - 1024 ))
  [ "$mem" -gt 256 ] || mem=256
  cat > "$CONF" <<CONF
$MARK (deploy/slurm/local-cluster.sh); safe to delete.
ClusterName=local
SlurmctldHost=$h
SlurmUser=root
SlurmdUser=root
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MinJobAge=600
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
NodeName=$h CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$h Default=YES MaxTime=INFINITE State=UP
CONF
  if ! alive "$STATE/slurmctld.pid"; then slurmctld -i || fail "slurmctld did not start"; touch "$STATE/slurmctld.started"; fi
  sleep 2
  if ! alive "$STATE/slurmd.pid"; then slurmd || fail "slurmd did not start"; touch "$STATE/slurmd.started"; fi
  for _ in $(seq 1 60); do
    if ready; then say "up: $(sinfo -h -o '%P %a %T %N' | head -1)"; return 0; fi
    scontrol update nodename="$h" state=resume >/dev/null 2>&1 || true
    sleep 1
  done
  fail "the node did not become idle within 60 s (see /var/log/slurm/)"
}

down() {
  local stopped=
  if [ -f "$STATE/slurmctld.started" ] || [ -f "$STATE/slurmd.started" ]; then
    timeout 20 scontrol shutdown >/dev/null 2>&1 || true
    for d in slurmd slurmctld; do
      for _ in $(seq 1 20); do alive "$STATE/$d.pid" || break; sleep 0.5; done
      if alive "$STATE/$d.pid"; then kill "$(cat "$STATE/$d.pid")" 2>/dev/null || true; fi
      rm -f "$STATE/$d.started"
    done
    stopped="slurmctld slurmd"
  fi
  if [ -f "$STATE/munged.started" ]; then
    if alive /run/munge/munged.pid; then kill "$(cat /run/munge/munged.pid)" 2>/dev/null || true; fi
    rm -f "$STATE/munged.started"
    stopped="$stopped munged"
  fi
  say "down${stopped:+: stopped $stopped}${stopped:-: nothing of ours was running}"
}

case "${1:-}" in
  up) up ;;
  down) down ;;
  status) ready ;;
  *) echo "usage: $0 up|down|status" >&2; exit 2 ;;
esac
