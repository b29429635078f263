#!/usr/bin/env bash
# Early coverage of point-four-rooms for every variant: `hacesak explore --episodes 50` (learning on) per variant
# and seed, the share of the rooms' free 0.2 × 0.2 cells visited at least once. Appends `variant, seed,
# coverage` rows to OUT.tsv and skips the pairs already there, so running it again only does what is missing.
# usage: scripts/research/coverage.sh OUT.tsv SEEDS [JOBS] [-- explore options without spaces in them, e.g.
#   --set hac.exploration_revision=1]
#   SEEDS: a count (seeds 0..SEEDS-1). The heat maps go beside OUT.tsv, in OUT/.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:?usage: scripts/research/coverage.sh OUT.tsv SEEDS [JOBS] [-- explore options]}
seeds=${2:?SEEDS}
jobs=${3:-2}
shift $(( $# < 3 ? $# : 3 ))
[ "${1:-}" = "--" ] && shift
cargo build --release -q -p hacesak
bin=$(mktemp "${TMPDIR:-/tmp}/hacesak-coverage.XXXXXX")
cp target/release/hacesak "$bin"
chmod +x "$bin"
trap 'rm -f "$bin"' EXIT
maps=${out%.tsv}
mkdir -p "$maps"
touch "$out"
opts="$*"
export bin out maps opts
for variant in $("$bin" variants | awk '/^hac-/ {print $1}'); do
  for seed in $(seq 0 $((seeds - 1))); do
    grep -q "^$variant	$seed	" "$out" || echo "$variant $seed"
  done
done | xargs -r -P "$jobs" -L 1 sh -c '
  v=$1; s=$2
  c=$(nice -n 19 "$bin" explore --variant "$v" --seed "$s" --episodes 50 --out "$maps/${v}__$s.png" $opts \
      | sed -n "s/.*coverage \([0-9.]*\).*/\1/p")
  if [ -n "$c" ]; then printf "%s\t%s\t%s\n" "$v" "$s" "$c" >> "$out"; else echo "FAILED $v $s" >&2; fi' sh
sort -o "$out" "$out"
echo "coverage: $out"
