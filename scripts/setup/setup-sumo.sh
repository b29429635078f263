#!/usr/bin/env bash
# Installs SUMO 1.15 (Debian packages `sumo` and `sumo-tools`, with TraCI's Python client) when it is missing.
# SUMO is only the reference the traffic tests compare the native simulation with; nothing at run time needs it.
# Idempotent, and safe to run several times at once (cargo runs tests in parallel): one copy installs while
# holding a lock on this script file, the others wait for it. Needs apt-get as root, or sudo without a password.
# Exit status: 0 when SUMO is there; 77 when it is missing and cannot be installed here (not root, no sudo
# without a password): the tests that need it (the slow tier's, crates/traffic/tests/sumo.rs) then fail with a
# message saying so; 1 when an installation failed.
set -euo pipefail
have() { command -v sumo >/dev/null && [ -d /usr/share/sumo/tools/traci ]; }
have && exit 0
if [ "$(id -u)" = 0 ]; then
  sudo=()
elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
  sudo=(sudo -n)
else
  echo "setup-sumo: SUMO is not installed, and installing it needs root or sudo without a password:" \
    "as root, run scripts/setup/setup-sumo.sh (or apt-get install sumo sumo-tools)" >&2
  exit 77
fi
# The lock: this script's own file, readable by every user who can run it (nothing is created in /tmp).
exec 9<"$0"
if command -v flock >/dev/null; then
  flock 9
else
  echo "setup-sumo: flock (util-linux) not found; installing without a lock" >&2
fi
have && exit 0
echo "setup-sumo: installing the Debian packages sumo and sumo-tools" >&2
# Wait for dpkg's own lock too, should another apt-get be running; never ask questions.
apt=("${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 -y -q)
if ! { "${apt[@]}" install sumo sumo-tools >&2 || { "${apt[@]}" update >&2 && "${apt[@]}" install sumo sumo-tools >&2; }; }; then
  echo "setup-sumo: apt-get could not install sumo and sumo-tools" >&2
  exit 1
fi
have || { echo "setup-sumo: sumo was installed but sumo or /usr/share/sumo/tools/traci is still missing" >&2; exit 1; }
