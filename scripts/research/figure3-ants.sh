#!/usr/bin/env bash
# Issue 33's Ant runs (experiments/figure3-ants.toml), part after part, each a resumable `hacesak sweep` with two
# runs at once at the lowest priority, watched by keep-as-they-finish.sh (each finished run kept into
# docs/data/ants, with its picture in docs/results/img/ants and its `hacesak inspect`):
#   1. Ant Four Rooms: hac-2l, hac-3l, hac-e-snn, hac-e-son, seeds 0-2;
#   2. Ant Reacher: the same;
#   3. both tasks: hac-e-sak (exploration revision 3), seeds 0-2;
#   4. both tasks, all five methods, seeds 3-4.
# Run it again after an interruption: finished runs are skipped, interrupted ones resume from their checkpoints.
# Afterwards (and between parts): scripts/research/figure3-report.sh.
#   scripts/research/figure3-ants.sh [HACESAK] [FIRST_PART]   (HACESAK: default target/release/hacesak)
# Copy the binary out of target/ first (e.g. to /work/bin/hacesak-REV) if you build while it runs.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${1:-target/release/hacesak}
first=${2:-1}
[ -x "$bin" ] || { echo "figure3-ants: no binary at $bin (cargo build --release)" >&2; exit 2; }
four=(--variant hac-2l --variant hac-3l --variant hac-e-snn --variant hac-e-son)
both=(--task ant-four-rooms --task ant-reacher)
part() { # part N ARGS...: one part of the plan, with its watcher
  local n=$1 p rc=0
  shift
  [ "$n" -ge "$first" ] || return 0
  echo "figure3-ants: part $n: $*"
  nice -n 19 "$bin" sweep experiments/figure3-ants.toml "$@" --jobs 2 >> runs/ants.log 2>&1 &
  p=$!
  scripts/research/keep-as-they-finish.sh "$p" figure3-ants docs/data/ants docs/results/img/ants "$bin" \
    >> runs/ants-keep.log 2>&1 || rc=$?
  wait "$p" || { echo "figure3-ants: part $n's sweep failed (runs/ants.log)" >&2; exit 1; }
  return "$rc"
}
mkdir -p runs
part 1 --task ant-four-rooms --seed 0-2 "${four[@]}"
part 2 --task ant-reacher --seed 0-2 "${four[@]}"
part 3 "${both[@]}" --seed 0-2 --variant hac-e-sak
part 4 "${both[@]}" --seed 3-4 "${four[@]}" --variant hac-e-sak
echo "figure3-ants: every part done"
