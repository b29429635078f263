#!/usr/bin/env bash
# A real single-node Slurm cluster on this machine, from Debian's packages, for the cluster tests and for users
# who want to try `hacesak sweep --slurm` before they have a cluster.
#   scripts/setup/slurm-local.sh up       install slurm-wlm and munge if missing, write the configuration, start munged,
#                                   slurmctld and slurmd, and wait until the node takes jobs
#   scripts/setup/slurm-local.sh down     cancel this project's jobs (yours named hacesak-*, what `hacesak sweep
#                                   --slurm` submits) and stop the daemons `up` started (by the pids it recorded)
#   scripts/setup/slurm-local.sh status   whether it is up (sinfo)
# Needs root (or sudo without a password): it installs packages and writes /etc/slurm/slurm.conf. An existing
# slurm.conf that this script did not write is never replaced: `up` then stops with a message. A munged that
# already runs (the machine's own) is used and left running; other processes are never stopped by name.
# Left behind by `down`: the packages, /etc/slurm/slurm.conf, the munge key, /var/lib/hacesak-slurm (Slurm's
# state) and /var/log/hacesak-slurm (its logs).
# The configuration fits a container: no cgroups (proctrack/linuxproc, task/none), one partition `local` with
# every CPU of the machine, consumable cores (one run per CPU), no accounting (sacct has nothing to say).
set -euo pipefail
# The marker keeps the script's path before issue 31 moved it to scripts/setup/, so that a configuration written
# by an earlier copy is still recognised as this script's.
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
# The daemons `up` started, one "NAME PID" a line; `down` stops these and nothing else.
STARTED=$STATE/started

# Whether PID is a live process of the daemon NAME's binary (not a reused pid, nor another program of that name).
is_daemon() {
  local name=$1 pid=$2
  [[ $pid =~ ^[0-9]+$ ]] && [ "$(as_root readlink "/proc/$pid/exe" 2>/dev/null)" = "$(readlink -f "/usr/sbin/$name")" ]
}
# The pid in FILE, if the daemon NAME runs under it.
pid_of() {
  local name=$1 file=$2 pid
  pid=$(as_root cat "$file" 2>/dev/null | tr -dc 0-9) || true
  if is_daemon "$name" "$pid"; then echo "$pid"; fi
}
# Starts the daemon NAME (COMMAND...) unless it already runs under its pid FILE, and records its pid. One that
# already runs is recorded too when FILE is in $STATE (it runs this cluster's configuration), else left alone.
start() {
  local name=$1 file=$2 pid
  shift 2
  pid=$(pid_of "$name" "$file")
  if [ -n "$pid" ]; then
    if [[ $file == "$STATE"/* ]] && ! as_root grep -qx "$name $pid" "$STARTED" 2>/dev/null; then
      echo "$name $pid" | as_root tee -a "$STARTED" >/dev/null
    fi
    return 0
  fi
  "$@"
  for _ in $(seq 1 40); do
    pid=$(pid_of "$name" "$file")
    if [ -n "$pid" ]; then echo "$name $pid" | as_root tee -a "$STARTED" >/dev/null; return 0; fi
    sleep 0.25
  done
  echo "slurm-local: $name did not start; see $LOGS" >&2
  exit 1
}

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
  # munged's pid file is its default one, so a munged the machine already runs is found and used, not stopped.
  start munged /run/munge/munged.pid as_root runuser -u munge -- /usr/sbin/munged
  start slurmctld "$STATE/slurmctld.pid" as_root /usr/sbin/slurmctld -i
  start slurmd "$STATE/slurmd.pid" as_root /usr/sbin/slurmd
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
  # This project's jobs only: yours, named as `hacesak sweep --slurm` names them.
  if [ -n "$(pid_of slurmctld "$STATE/slurmctld.pid")" ]; then
    local jobs
    jobs=$(squeue -h --user="$(id -un)" -o '%F %j' 2>/dev/null | awk '$2 ~ /^hacesak-/ { print $1 }' | sort -u)
    if [ -n "$jobs" ]; then
      # shellcheck disable=SC2086 # one job id a word
      scancel --full --quiet $jobs 2>/dev/null || true
    fi
  fi
  # The daemons `up` started, by the pids it recorded (a pid since reused by another program is left alone).
  local name pid left=()
  if as_root test -f "$STARTED"; then
    while read -r name pid; do
      if is_daemon "$name" "$pid"; then as_root kill "$pid" 2>/dev/null || true; left+=("$name $pid"); fi
    done < <(tac <(as_root cat "$STARTED"))
    for _ in $(seq 1 60); do
      local alive=()
      for d in "${left[@]}"; do is_daemon $d && alive+=("$d"); done
      [ ${#alive[@]} -eq 0 ] && break
      left=("${alive[@]}")
      sleep 0.5
    done
    as_root rm -f "$STARTED"
  fi
  echo "slurm-local: down (left: the packages slurm-wlm and munge, $CONF, the munge key, $STATE, $LOGS)"
}

case ${1:-} in
  up) up ;;
  down) down ;;
  status) sinfo ;;
  *) echo "usage: scripts/setup/slurm-local.sh up|down|status" >&2; exit 2 ;;
esac
