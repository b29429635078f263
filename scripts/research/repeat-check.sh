#!/usr/bin/env bash
# Checks that the current build repeats kept runs exactly: each kept run named below is trained again from its
# own config.toml for its first EPISODES episodes, and every metrics.csv row up to there must equal the kept one
# in every column both files have but the wall-clock one (a newer build writes columns an older one did not).
# For refactors that must not change behaviour (issues 18 and 32).
#   scripts/research/repeat-check.sh [EPISODES] [STORE/SWEEP/RUN ...]
# A run is named by its path under docs/data (e.g. traffic/traffic-figure3/ring__hac-3l__0); a bare SWEEP/RUN
# is one of docs/data/revision2. The default (100 episodes) covers every explorer and both level counts:
# Gaussian (synchronized and independent levels), Ornstein-Uhlenbeck (both), the surprise explorer under
# revisions 2 and 3 (both), 2 and 3 levels, the four native and MuJoCo tasks and both traffic roads.
# REVISION=3 trains each run instead from its task, variant and seed under revision 3 of the exploration rule
# (the default), after checking that the configuration this gives differs from the kept one only in
# hac.exploration_revision and the surprise explorer's keys: revision 3 must repeat a kept revision-2 run of a
# variant whose explorer is not surprise bit for bit (issue 29).
set -euo pipefail
cd "$(dirname "$0")/../.."
episodes=${1:-100}
shift || true
runs=("$@")
if [ ${#runs[@]} -eq 0 ]; then
  runs=(revision2/revision2-variants/pendulum__hac-e-sak__0
        revision2/revision2-variants/pendulum__hac-3l__0
        revision2/revision2-variants/point-four-rooms__hac-e-son__0
        revision2/revision2-variants/point-four-rooms__hac-e-snn__1
        revision2/revision2-variants/point-four-rooms__hac-2l__0
        revision2/revision2-variants/pendulum__hac-e-on__0
        revision2/revision2-variants/pendulum__hac-e-ak__0
        revision2/revision2-variants/ur5-reacher__hac-2l__0
        revision3/revision3-reporting/point-four-rooms__hac-e-sak__0
        revision3/revision3-reporting/point-four-rooms__hac-e-ak__0
        revision3/revision3-reporting-ur5/ur5-reacher__hac-e-sak__0
        traffic/traffic-figure3/ring__hac-e-son__0
        traffic/traffic-figure3/highway__hac-3l__0)
fi
cargo build --release -q -p hacesak
bin=${CARGO_TARGET_DIR:-target}/release/hacesak
out=$(mktemp -d "${TMPDIR:-/tmp}/repeat-check.XXXXXX")
fail=0
for r in "${runs[@]}"; do
  case $r in
    */*/*) kept=docs/data/$r ;;
    *) kept=docs/data/revision2/$r ;;
  esac
  [ -f "$kept/config.toml" ] || { echo "repeat-check: no kept run $kept" >&2; exit 2; }
  dir=$out/$(basename "$r")
  if [ "${REVISION:-}" = 3 ]; then
    IFS=_ read -r env _ variant _ seed <<<"$(basename "$r")"
    "$bin" train --env "$env" --variant "$variant" --seed "$seed" --episodes "$episodes" --out "$dir" >/dev/null 2>&1
    python3 - "$kept/config.toml" "$dir/config.toml" <<'PY' || { echo "repeat-check: $r: configurations differ" >&2; fail=1; continue; }
import sys, tomllib
kept, new = (tomllib.load(open(p, "rb")) for p in sys.argv[1:3])
for c in (kept, new):
    c["train"].pop("episodes")
    c["hac"].pop("exploration_revision")
    c["hac"].pop("surprise")
# Keys the kept file has (keys added since it was written have their old meaning by default).
def diff(k, n, path=""):
    for key, v in k.items():
        if isinstance(v, dict):
            yield from diff(v, n.get(key, {}), f"{path}{key}.")
        elif n.get(key) != v:
            yield f"{path}{key}: {v!r} kept, {n.get(key)!r} now"
d = list(diff(kept, new))
if d:
    sys.exit(f"the configurations differ beyond the revision: {d}")
PY
  else
    "$bin" train --config "$kept/config.toml" --episodes "$episodes" --out "$dir" >/dev/null 2>&1
  fi
  # Drop the wall-clock column (the third) and keep the rows the shorter run has.
  if python3 - "$kept/metrics.csv" "$dir/metrics.csv" <<'PY'
import csv, sys
kept, new = (list(csv.reader(open(p))) for p in sys.argv[1:3])
shared = [h for h in new[0] if h in kept[0] and h != "wall_s"]
if [h for h in kept[0] if h != "wall_s" and h not in shared]:
    sys.exit(f"the new run lacks columns of the kept one: {[h for h in kept[0] if h not in new[0]]}")
strip = lambda rows: [[row[rows[0].index(h)] for h in shared] for row in rows]
kept, new = strip(kept), strip(new)
for row in new[1:]:
    match = [k for k in kept[1:] if k[0] == row[0]]
    if not match:
        sys.exit(f"kept run has no row at {row[0]} episodes")
    if match[0] != row:
        diff = [(h, a, b) for h, a, b in zip(new[0], match[0], row) if a != b]
        sys.exit(f"row {row[0]} differs: {diff}")
print(f"{len(new) - 1} rows equal")
PY
  then echo "repeat-check: $r: same"; else echo "repeat-check: $r: DIFFERS" >&2; fail=1; fi
done
rm -rf "$out"
exit $fail
