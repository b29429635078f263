#!/usr/bin/env bash
# The tables and plots of docs/results/synchronized.md's "Exploration revision 2", made from the run data kept in the
# repository (docs/data/revision2, see scripts/keep-runs.sh) and the coverage TSV:
#   docs/results/revision2-report/   `hacesak report` over every revision-2 sweep (variants, UR5, ablations)
#   docs/research/revision2-coverage.md  early coverage per variant (scripts/research/coverage.sh's TSV)
# usage: scripts/research/revision2-report.sh   (first `scripts/keep-runs.sh save` to take in what runs/ has finished)
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release -q -p hacesak
rm -rf docs/results/revision2-report
./target/release/hacesak report docs/data/revision2 --out docs/results/revision2-report
[ -f runs/revision2-coverage.tsv ] && cp runs/revision2-coverage.tsv docs/research/revision2-coverage.tsv
if [ -f docs/research/revision2-coverage.tsv ]; then
  { echo '> **Research note (history)**: a record of the work that led to a choice, not a current result; what holds now is in [results](../results/README.md) and the [reference](../reference/).'
    echo; scripts/research/coverage-table.py docs/research/revision2-coverage.tsv; } > docs/research/revision2-coverage.md
fi
echo "revision2-report: docs/results/revision2-report/report.md, docs/research/revision2-coverage.md"
scripts/research/revision2-tables.py
echo "revision2-report: the tables in docs/results/synchronized.md are up to date"
