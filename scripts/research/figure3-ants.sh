#!/usr/bin/env bash
# Issue 33's Ant runs (experiments/figure3-ants.toml), part after part, each a resumable `hacesak sweep` with two
# runs at once at the lowest priority, watched by keep-as-they-finish.sh (each finished run kept into
# docs/data/ants, with its picture in docs/results/img/ants and its `hacesak inspect`):
#   1. Ant Four Rooms: hac-2l, hac-3l, hac-e-snn, hac-e-son, seeds 0-2;
#   2. Ant Reacher: the same;
#   3. both tasks: hac-e-sak (exploration revision 3), seeds 0-2;
#   4. the ablation experiments/figure3-ants-uniform0.toml (Ant Four Rooms, HAC-E-SNN and HAC-E-SON with γ_0 = 0,
#      seeds 0-2: does the synchronized explorers' dead low level come from their few uniform actions there?),
#      kept into docs/data/ants/figure3-ants-uniform0, pictures in docs/results/img/ants/figure3-ants-uniform0;
#   5. both tasks, all five methods, seeds 3-4.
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
part() { # part N NAME ARGS...: one part of the plan (experiments/NAME.toml), with its watcher
  local n=$1 name=$2 p pics rc=0
  shift 2
  [ "$n" -ge "$first" ] || return 0
  echo "figure3-ants: part $n: $name $*"
  nice -n 19 "$bin" sweep "experiments/$name.toml" "$@" --jobs 2 >> runs/ants.log 2>&1 &
  p=$!
  # Pictures are named by run, which the ablation's runs share with figure3-ants's: a folder of their own.
  pics=docs/results/img/ants
  [ "$name" = figure3-ants ] || pics=$pics/$name
  scripts/research/keep-as-they-finish.sh "$p" "$name" docs/data/ants "$pics" "$bin" \
    >> runs/ants-keep.log 2>&1 || rc=$?
  wait "$p" || { echo "figure3-ants: part $n's sweep failed (runs/ants.log)" >&2; exit 1; }
  return "$rc"
}
mkdir -p runs
part 1 figure3-ants --task ant-four-rooms --seed 0-2 "${four[@]}"
part 2 figure3-ants --task ant-reacher --seed 0-2 "${four[@]}"
part 3 figure3-ants "${both[@]}" --seed 0-2 --variant hac-e-sak
part 4 figure3-ants-uniform0
part 5 figure3-ants "${both[@]}" --seed 3-4 "${four[@]}" --variant hac-e-sak
echo "figure3-ants: every part done"
