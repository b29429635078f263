#!/usr/bin/env bash
# The exploration protocol of docs/results/history-revision1.md: every variant × seeds 0..4 on point-four-rooms and
# pendulum with the default budgets, JOBS runs at a time (default 2), then coverage of the first 50 training episodes
# for every variant and seed. Finished runs are skipped, so running it again only does what is missing.
# usage: scripts/research/variants-protocol.sh [JOBS]   (runs go to runs/curves/, coverage to runs/coverage.tsv)
set -euo pipefail
cd "$(dirname "$0")/../.."
jobs=${1:-2}
cargo build --release -q -p hacesak
# a private copy, so that rebuilding while the protocol runs cannot mix two builds in one table
mkdir -p runs
cp target/release/hacesak runs/hacesak-protocol
variants=$(./runs/hacesak-protocol variants | awk '{print $1}')
todo=()
for env in point-four-rooms pendulum; do
  for variant in $variants; do
    for seed in 0 1 2 3 4; do
      dir=runs/curves/${env}__${variant}__${seed}
      if [ ! -f "$dir/summary.json" ] || ! grep -q '"finished": true' "$dir/summary.json"; then
        todo+=("$env $variant $seed")
      fi
    done
  done
done
echo "${#todo[@]} runs to do"
printf '%s\n' "${todo[@]}" | xargs -P "$jobs" -L 1 sh -c '
  dir=runs/curves/$0__$1__$2; rm -rf "$dir"
  ./runs/hacesak-protocol train --env "$0" --variant "$1" --seed "$2" --out "$dir" >/dev/null 2>&1 \
    && echo "done $0 $1 $2" || echo "FAILED $0 $1 $2"'
mkdir -p runs/coverage
cov=runs/coverage.tsv
touch "$cov"
for variant in $variants; do
  for seed in 0 1 2 3 4; do
    grep -q "^$variant	$seed	" "$cov" || echo "$variant $seed"
  done
done | xargs -P "$jobs" -L 1 sh -c '
  c=$(./runs/hacesak-protocol explore --variant "$0" --seed "$1" --episodes 50 --out "runs/coverage/$0__$1.png" \
      | sed -n "s/.*coverage \([0-9.]*\).*/\1/p")
  [ -n "$c" ] && printf "%s\t%s\t%s\n" "$0" "$1" "$c" >> runs/coverage.tsv'
echo "coverage: $cov"
