#!/usr/bin/env bash
# A real single-node Slurm cluster on this machine, from Debian's packages, for the cluster tests and for users
# who want to try `hacesak sweep --slurm` before they have a cluster.
#   scripts/slurm-local.sh up       install slurm-wlm and munge if missing, write the configuration, start munged,
#                                   slurmctld and slurmd, and wait until the node takes jobs
#   scripts/slurm-local.sh down     cancel this cluster's jobs and stop its daemons
#   scripts/slurm-local.sh status   whether it is up (sinfo)
# Needs root (or sudo without a password): it installs packages and writes /etc/slurm/slurm.conf. An existing
# slurm.conf that this script did not write is never replaced: `up` then stops with a message.
# The configuration fits a container: no cgroups (proctrack/linuxproc, task/none), one partition `local` with
# every CPU of the machine, consumable cores (one run per CPU), no accounting (sacct has nothing to say).
set -euo pipefail
MARK="# written by hacesak scripts/slurm-local.sh"
CONF=/etc/slurm/slurm.conf
STATE=/var/lib/hacesak-slurm
LOGS=/var/log/hacesak-slurm
SUDO=()
if [ "$(id -u)" -ne 0 ]; then
  if sudo -n true 2>/dev/null; then SUDO=(sudo -n); else
    echo "slurm-local: needs root or sudo without a password (it installs slurm-wlm and munge and writes $CONF)" >&2
    exit 77
  fi
fi
as_root() { "${SUDO[@]}" "$@"; }

up() {
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    echo "slurm-local: installing slurm-wlm and munge from Debian ..." >&2
    as_root env DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 update -qq
    as_root env DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 install -y -qq \
      slurm-wlm munge >/dev/null
  fi
  if [ -e "$CONF" ] && ! grep -qF "$MARK" "$CONF"; then
    echo "slurm-local: $CONF exists and was not written by this script; leaving it (and this machine's Slurm) alone" >&2
    exit 1
  fi
  local node host
  host=$(hostname -s)
  node=$(slurmd -C | head -1)
  as_root mkdir -p "$STATE/ctld" "$STATE/d" "$LOGS" /etc/slurm
  as_root tee "$CONF" >/dev/null <<EOF
$MARK
ClusterName=hacesak-local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
JobRequeue=1
# A requeued job waits cred_expire seconds before it may start again (its old credential is revoked on the
# node until then; the default is 120 s). Short here, so that the cluster tests run in minutes.
AuthInfo=cred_expire=10
KillWait=30
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/d
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$LOGS/slurmctld.log
SlurmdLogFile=$LOGS/slurmd.log
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
$node
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  # munge: its key comes with the package; the daemon runs as the munge user.
  if [ ! -s /etc/munge/munge.key ]; then as_root /usr/sbin/mungekey --create >/dev/null 2>&1 || true; fi
  as_root mkdir -p /run/munge && as_root chown munge:munge /run/munge
  if ! pgrep -x munged >/dev/null; then as_root runuser -u munge -- /usr/sbin/munged; fi
  if ! pgrep -x slurmctld >/dev/null; then as_root /usr/sbin/slurmctld -i; fi
  if ! pgrep -x slurmd >/dev/null; then as_root /usr/sbin/slurmd; fi
  for _ in $(seq 1 60); do
    if sinfo -h -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
      echo "slurm-local: up ($(sinfo -h -o '%P %D nodes, %c CPUs, %t'))"
      return 0
    fi
    as_root scontrol update nodename="$host" state=resume >/dev/null 2>&1 || true
    sleep 1
  done
  echo "slurm-local: the node did not come up; see $LOGS/slurmctld.log and $LOGS/slurmd.log" >&2
  exit 1
}

down() {
  if [ -e "$CONF" ] && ! grep -qF "$MARK" "$CONF"; then
    echo "slurm-local: $CONF was not written by this script; not stopping this machine's Slurm" >&2
    exit 1
  fi
  if pgrep -x slurmctld >/dev/null; then as_root scancel --full --quiet --user="$(id -un)" 2>/dev/null || true; fi
  for d in slurmd slurmctld munged; do as_root pkill -x "$d" 2>/dev/null || true; done
  for _ in $(seq 1 30); do
    pgrep -x slurmd >/dev/null || pgrep -x slurmctld >/dev/null || pgrep -x munged >/dev/null || break
    sleep 0.5
  done
  echo "slurm-local: down"
}

case ${1:-} in
  up) up ;;
  down) down ;;
  status) sinfo ;;
  *) echo "usage: scripts/slurm-local.sh up|down|status" >&2; exit 2 ;;
esac
