#!/usr/bin/env bash
# The issue-4 Ant runs: 2-level HAC, the preset (1 500 episodes), seeds 0-2 on ant-reacher and ant-four-rooms,
# into runs/ant/TASK__hac-2l__S (logs runs/ant/TASK-S.log), JOBS at a time (default 2), at the lowest priority.
# Resumable: finished runs are skipped, interrupted ones resume from their checkpoints. Afterwards:
#   target/release/hacesak report runs/ant --out docs/research/revision1-ant
# usage: scripts/research/ant-runs.sh [JOBS]   (needs target/release/hacesak: cargo build --release)
set -euo pipefail
cd "$(dirname "$0")/../.."
jobs=${1:-2}
bin=target/release/hacesak
mkdir -p runs/ant
one() {
  local t=$1 s=$2 d=runs/ant/$1__hac-2l__$2
  if [ -f "$d/summary.json" ] && grep -q '"finished": true' "$d/summary.json"; then return; fi
  if [ -f "$d/checkpoint.bin" ]; then
    nice -n 19 "$bin" train --resume "$d" >> "runs/ant/$t-$s.log" 2>&1
  else
    rm -rf "$d"
    nice -n 19 "$bin" train --env "$t" --seed "$s" --threads 1 --out "$d" > "runs/ant/$t-$s.log" 2>&1
  fi
}
export -f one
export bin
printf '%s\n' "ant-reacher 0" "ant-four-rooms 0" "ant-reacher 1" "ant-four-rooms 1" "ant-reacher 2" "ant-four-rooms 2" \
  | xargs -P "$jobs" -L 1 bash -c 'one "$0" "$1"'
