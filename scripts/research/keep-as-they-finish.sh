#!/usr/bin/env bash
# Watches a sweep's folder while it runs: each run that finishes gets its greedy-episode picture drawn at once
# (`hacesak plot-episode`, while its checkpoint exists: Ant checkpoints are too big to keep), its small files
# kept (`scripts/keep-runs.sh save`) and its levels' health beside them (`hacesak inspect`, into the kept run's
# inspect.txt). Stops when PID (the sweep) has ended and every finished run is done.
#   scripts/research/keep-as-they-finish.sh PID SWEEP STORE PICTURES [HACESAK]
# e.g. (issue 33): scripts/research/keep-as-they-finish.sh "$(pgrep -f figure3-ants.toml)" figure3-ants \
#        docs/data/ants docs/results/img/ants
# SWEEP is the sweep's folder name under runs/; STORE the keep store (KEEP_STORE of keep-runs.sh); PICTURES
# where RUN-episode.png go (an existing picture is never overwritten); HACESAK the binary (target/release/hacesak).
set -euo pipefail
cd "$(dirname "$0")/../.."
[ $# -ge 4 ] || { sed -n '2,10p' "$0" >&2; exit 2; }
pid=$1 sweep=$2 store=$3 pics=$4 bin=${5:-target/release/hacesak}
mkdir -p "$pics"
once() {
  local run name png kept
  KEEP_STORE=$store scripts/keep-runs.sh save "$sweep" | grep -v ' 0 files copied, 0 left' || true
  for run in runs/"$sweep"/*/; do
    run=${run%/}
    name=$(basename "$run")
    [ -f "$run/summary.json" ] && grep -q '"finished": true' "$run/summary.json" && [ -f "$run/checkpoint.bin" ] \
      || continue
    png=$pics/$name-episode.png
    if [ ! -e "$png" ]; then
      nice -n 19 "$bin" plot-episode "$run" --out "$png.tmp.$$.png" && mv -n "$png.tmp.$$.png" "$png" \
        && echo "keep-as-they-finish: drew $png"
      rm -f "$png.tmp.$$.png"
    fi
    kept=$store/$sweep/$name
    if [ -f "$kept/summary.json" ] && [ ! -e "$kept/inspect.txt" ]; then
      nice -n 19 "$bin" inspect "$run" > "$kept/inspect.txt.tmp.$$" \
        && mv -n "$kept/inspect.txt.tmp.$$" "$kept/inspect.txt" && echo "keep-as-they-finish: inspected $name"
      rm -f "$kept/inspect.txt.tmp.$$"
    fi
  done
}
while kill -0 "$pid" 2>/dev/null; do
  once
  sleep 120
done
once
