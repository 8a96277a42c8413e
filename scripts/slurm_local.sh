#!/usr/bin/env bash
# A real one-node SLURM cluster on this machine, for the tests marked `slurm` (issue 31).
#
#   scripts/slurm_local.sh start    install slurm-wlm and munge if missing (apt, as root), write a one-node
#                                   slurm.conf, start munged, slurmctld and slurmd, wait for the node to be idle
#   scripts/slurm_local.sh stop     stop the daemons this script started (by their pid files)
#   scripts/slurm_local.sh status   print the node's state; exit 0 when it takes jobs
#
# Idempotent: `start` on a running cluster with the same configuration changes nothing. The daemons' state,
# logs and pid files live in $MVCAP_SLURM_DIR (default /tmp/mvcap-slurm), outside the repository; the
# configuration is /etc/slurm/slurm.conf (where sinfo, sbatch and srun look), written only when it is absent
# or was written by this script. The node is this machine's short hostname at 127.0.0.1; the controller is
# reached at 127.0.0.1 (SLURM 22.05 has no setting for the address its daemons listen on: they listen on
# every address of the machine, ports 6817 and 6818). Finished jobs are logged in $MVCAP_SLURM_DIR/jobcomp.log
# (there is no accounting database, so no sacct).
set -euo pipefail

DIR=${MVCAP_SLURM_DIR:-/tmp/mvcap-slurm}
CONF=/etc/slurm/slurm.conf
MARK="# mvcap-local-slurm: written by scripts/slurm_local.sh"
NODE=$(hostname -s)
WAIT_S=${MVCAP_SLURM_WAIT_S:-120}

die() { echo "slurm_local: $*" >&2; exit 1; }

alive() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

install_packages() {
  command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null && return 0
  [ "$(id -u)" = 0 ] || die "slurm-wlm and munge are not installed; run as root (apt-get install slurm-wlm munge)"
  command -v apt-get >/dev/null || die "slurm-wlm and munge are not installed and there is no apt-get to install them"
  echo "slurm_local: installing slurm-wlm and munge (apt-get)" >&2
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >/dev/null \
    || { apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >/dev/null; } \
    || die "apt-get install slurm-wlm munge failed"
}

write_conf() {
  local mem_mb real
  mem_mb=$(awk '/^MemTotal:/ {print int($2 / 1024)}' /proc/meminfo)
  real=$((mem_mb - 1024))  # a bit under the machine's, as slurmd measures it
  cat <<EOF
$MARK
ClusterName=mvcap-local
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
MpiDefault=none
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=5
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$DIR/jobcomp.log
JobRequeue=1
MinJobAge=30
KillWait=5
InactiveLimit=0
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$(nproc) RealMemory=$real State=UNKNOWN
PartitionName=debug Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
}

start_munge() {
  if pgrep -x munged >/dev/null && munge -n </dev/null | unmunge >/dev/null 2>&1; then
    return 0  # a munged answers (this script's or the system's)
  fi
  mkdir -p /run/munge && chown munge:munge /run/munge && chmod 0755 /run/munge
  [ -s /etc/munge/munge.key ] || { /usr/sbin/mungekey --create 2>/dev/null || /usr/sbin/create-munge-key -f; }
  chown munge:munge /etc/munge/munge.key && chmod 0400 /etc/munge/munge.key
  runuser -u munge -- /usr/sbin/munged
  for _ in $(seq 50); do munge -n </dev/null | unmunge >/dev/null 2>&1 && return 0; sleep 0.2; done
  die "munged started but does not answer (see /var/log/munge/munged.log)"
}

node_state() { sinfo -h -n "$NODE" -o %T 2>/dev/null | head -n 1; }

wait_idle() {
  local t0=$SECONDS state=""
  while [ $((SECONDS - t0)) -lt "$WAIT_S" ]; do
    state=$(node_state || true)
    case "$state" in
      idle|mixed|allocated|completing) echo "slurm_local: node $NODE is $state"; return 0 ;;
      down*|drain*|drained*)
        scontrol update nodename="$NODE" state=resume >/dev/null 2>&1 || true ;;
    esac
    sleep 1
  done
  die "node $NODE is not up after ${WAIT_S} s (state '${state:-none}'; see $DIR/slurmctld.log and $DIR/slurmd.log)"
}

start() {
  install_packages
  [ "$(id -u)" = 0 ] || die "starting the daemons needs root"
  mkdir -p "$DIR/state" "$DIR/spool" /etc/slurm
  local want
  want=$(write_conf)
  if [ -e "$CONF" ] && ! grep -qxF "$MARK" "$CONF"; then
    die "$CONF exists and was not written by this script; not touching this machine's SLURM"
  fi
  if [ "$(cat "$CONF" 2>/dev/null)" != "$want" ]; then
    printf '%s\n' "$want" >"$CONF"
    stop_daemons  # a changed configuration: restart
  fi
  start_munge
  alive "$DIR/slurmctld.pid" || /usr/sbin/slurmctld
  alive "$DIR/slurmd.pid" || /usr/sbin/slurmd
  wait_idle
}

stop_daemons() {
  local f
  for f in "$DIR/slurmd.pid" "$DIR/slurmctld.pid"; do
    if alive "$f"; then
      kill "$(cat "$f")"
      for _ in $(seq 50); do alive "$f" || break; sleep 0.2; done
    fi
  done
}

status() {
  local state
  state=$(node_state || true)
  echo "slurm_local: node $NODE: ${state:-no answer from slurmctld}"
  case "$state" in idle|mixed|allocated|completing) return 0 ;; *) return 1 ;; esac
}

case "${1:-}" in
  start) start ;;
  stop) stop_daemons; echo "slurm_local: stopped (munged left running)" ;;
  status) status ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
