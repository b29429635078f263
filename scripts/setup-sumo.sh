#!/usr/bin/env bash
# Installs SUMO 1.15 (Debian packages `sumo` and `sumo-tools`, with TraCI's Python client) when it is missing.
# SUMO is only the reference the traffic tests compare the native simulation with; nothing at run time needs it.
# Idempotent. Needs apt-get (as root, or through sudo).
set -euo pipefail
if command -v sumo >/dev/null && [ -d /usr/share/sumo/tools/traci ]; then
  exit 0
fi
echo "setup-sumo: installing the Debian packages sumo and sumo-tools" >&2
if [ "$(id -u)" = 0 ]; then sudo=""; else sudo="sudo"; fi
$sudo apt-get install -y -q sumo sumo-tools >&2 || { $sudo apt-get update -q >&2 && $sudo apt-get install -y -q sumo sumo-tools >&2; }
