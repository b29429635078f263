#!/usr/bin/env bash
# The tables and plots of docs/results.md's "Exploration revision 2", made from the run data kept in the
# repository (docs/revision2/run-data, see scripts/keep-runs.sh) and the coverage TSV:
#   docs/revision2/report/   `hacesak report` over every revision-2 sweep (variants, UR5, ablations)
#   docs/revision2/coverage.md  early coverage per variant (scripts/coverage.sh's TSV)
# usage: scripts/revision2-report.sh   (first `scripts/keep-runs.sh save` to take in what runs/ has finished)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p hacesak
rm -rf docs/revision2/report
./target/release/hacesak report docs/revision2/run-data --out docs/revision2/report
[ -f runs/revision2-coverage.tsv ] && cp runs/revision2-coverage.tsv docs/revision2/coverage.tsv
if [ -f docs/revision2/coverage.tsv ]; then
  scripts/coverage-table.py docs/revision2/coverage.tsv > docs/revision2/coverage.md
fi
echo "revision2-report: docs/revision2/report/report.md, docs/revision2/coverage.md"
scripts/revision2-tables.py
echo "revision2-report: the tables in docs/results.md are up to date"
