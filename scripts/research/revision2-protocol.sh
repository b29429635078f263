#!/usr/bin/env bash
# Issue 14's protocol under revision 2, resumable across sessions and machines. Each step skips what is finished:
# finished runs are kept in the repository (docs/data/revision2, scripts/keep-runs.sh) and restored here
# first, so a fresh clone goes on where the last one stopped.
#   1. the seven variants x seeds 0-4, then 5-9, on point-four-rooms and pendulum (experiments/revision2/variants.toml)
#   2. the five Figure-3 methods on ur5-reacher, seeds 0-4
#   3. the five ablations (experiments/revision2/ablation-*.toml), 5 seeds on the two cheap tasks
#   4. ur5-reacher seeds 5-9
#   5. early coverage, 10 seeds (scripts/research/coverage.sh)
# Everything runs at nice 19, JOBS runs at a time (default: 2). After each run, `scripts/keep-runs.sh save`
# copies what finished into the repository; commit it. `scripts/research/revision2-report.sh` makes the tables.
# usage: scripts/research/revision2-protocol.sh [JOBS]
set -euo pipefail
cd "$(dirname "$0")/../.."
# With the kernel's autogroup scheduling (Debian's default), `nice` ranks processes only within their session:
# the protocol gets a session of its own, whose group is then niced, so that interactive work keeps the cores.
if [ -z "${HACESAK_OWN_SESSION:-}" ] && command -v setsid >/dev/null; then
  HACESAK_OWN_SESSION=1 exec setsid "$0" "$@"
fi
if [ -w /proc/self/autogroup ]; then echo 19 > /proc/self/autogroup 2>/dev/null || true; fi
jobs=${1:-2}
cargo build --release -q -p hacesak
scripts/keep-runs.sh restore
# A private copy of the binary, so that rebuilding meanwhile cannot mix two builds in one table.
mkdir -p runs/bin
cp target/release/hacesak runs/bin/hacesak-protocol
bin=runs/bin/hacesak-protocol
sweep() { nice -n 19 "$bin" sweep "$@" --jobs "$jobs" || true; scripts/keep-runs.sh save; }
for seeds in 0-4 5-9; do
  sweep experiments/revision2/variants.toml --task point-four-rooms --task pendulum --seed "$seeds"
done
# UR5 seeds 5-9 come after the ablations: the issue asks for at least 5 UR5 seeds, and for the ablations.
sweep experiments/revision2/variants.toml --task ur5-reacher --seed 0-4
for f in experiments/revision2/ablation-*.toml; do
  sweep "$f"
done
sweep experiments/revision2/variants.toml --task ur5-reacher --seed 5-9
[ -f docs/research/revision2-coverage.tsv ] && [ ! -f runs/revision2-coverage.tsv ] && cp docs/research/revision2-coverage.tsv runs/revision2-coverage.tsv
scripts/research/coverage.sh runs/revision2-coverage.tsv 10 "$jobs"
cp runs/revision2-coverage.tsv docs/research/revision2-coverage.tsv
echo "revision2-protocol: done; scripts/research/revision2-report.sh makes the tables"
