#!/usr/bin/env bash
# The tables and plots of docs/results/surprise.md's "Exploration revision 3", made from the run data kept in the
# repository (docs/data/revision3 and docs/data/revision2, see scripts/keep-runs.sh):
#   docs/results/revision3-report/     `hacesak report` over every revision-3 sweep (diagnostics, screening,
#                                      reporting)
#   docs/results/revision3-reporting/  `hacesak report` over the reporting runs (HAC-E-SAK and HAC-E-AK under
#                                      revision 3, seeds 0-9) beside every revision-2 variant run of the same
#                                      tasks: the claims, their verdicts and the game table
# The second pools three sweep folders, copied into a temporary folder each under its own name (their run
# names are the same: point-four-rooms__hac-e-sak__0 is a run of each).
# usage: scripts/research/revision3-report.sh [HACESAK]   (default: target/release/hacesak, built if absent;
#        first `KEEP_STORE=docs/data/revision3 scripts/keep-runs.sh save revision3-…` to take in finished runs)
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${1:-target/release/hacesak}
[ -x "$bin" ] || cargo build --release -q -p hacesak
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
rm -rf docs/results/revision3-report docs/results/revision3-reporting
"$bin" report docs/data/revision3 --out docs/results/revision3-report
cp -r docs/data/revision2/revision2-variants docs/data/revision3/revision3-reporting \
  docs/data/revision3/revision3-reporting-ur5 "$tmp"/
"$bin" report "$tmp" --out docs/results/revision3-reporting
# The report names the folder it read; name the kept data instead of the temporary copy.
sed -i "1s|.*|# Report: docs/data/revision2/revision2-variants, docs/data/revision3/revision3-reporting{,-ur5}|" \
  docs/results/revision3-reporting/report.md
echo "revision3-report: docs/results/revision3-{report,reporting}/report.md (Figure 3 as it stands: scripts/research/figure3-report.sh)"
