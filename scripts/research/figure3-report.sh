#!/usr/bin/env bash
# Figure 3 as it stands, all five tasks in one report, made from the run data kept in the repository:
#   UR5 Reacher     HAC-E-SAK under revision 3 (docs/data/revision3/revision3-reporting-ur5), the four other
#                   methods' revision-2 runs (docs/data/revision2/revision2-variants; they explore the same under
#                   revisions 2 and 3)
#   Ring, Highway   docs/data/traffic/traffic-figure3 (HAC-E-SAK there under reading 2: labelled so)
#   Ant Reacher,    docs/data/ants/figure3-ants (experiments/figure3-ants.toml, revision 3), with HAC's authors'
#   Ant Four Rooms  logged 2-level Ant Four Rooms curve drawn beside (docs/data/references/hac-authors.csv), and
#                   the γ_0 = 0 ablation's runs where kept (docs/data/ants/figure3-ants-uniform0)
# into docs/results/figure3-report/, then puts its tables into docs/results/figure3.md between the markers
# `<!-- figure3:NAME -->` and `<!-- /figure3:NAME -->` (speed: the learning-speed table, which judges each task
# on its own measure; verdicts: the claims' verdicts), so that those tables are the report's, never typed in.
# usage: scripts/research/figure3-report.sh [HACESAK]   (default: target/release/hacesak, built if absent)
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${1:-target/release/hacesak}
[ -x "$bin" ] || cargo build --release -q -p hacesak
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir "$tmp/ur5"
for v in hac-2l hac-3l hac-e-snn hac-e-son; do
  cp -r docs/data/revision2/revision2-variants/ur5-reacher__"$v"__* "$tmp/ur5/"
done
cp -r docs/data/revision3/revision3-reporting-ur5/ur5-reacher__hac-e-sak__* "$tmp/ur5/"
cp -r docs/data/traffic/traffic-figure3 "$tmp/traffic"
if [ -d docs/data/ants/figure3-ants ]; then cp -r docs/data/ants/figure3-ants "$tmp/ants"; fi
# The ablation of γ_0 (experiments/figure3-ants-uniform0.toml): labelled with its setting in the report.
if [ -d docs/data/ants/figure3-ants-uniform0 ]; then cp -r docs/data/ants/figure3-ants-uniform0 "$tmp/ants-uniform0"; fi
rm -rf docs/results/figure3-report
"$bin" report "$tmp" --out docs/results/figure3-report --baselines docs/data/traffic/traffic-baselines.csv \
  --references docs/data/references/hac-authors.csv
sed -i "1s|.*|# Report: Figure 3's five tasks as they stand (scripts/research/figure3-report.sh)|" \
  docs/results/figure3-report/report.md
python3 - <<'EOF'
import re

report = open("docs/results/figure3-report/report.md").read()
page_path = "docs/results/figure3.md"
page = open(page_path).read()


def table_after(heading):
    i = report.find("\n## " + heading)
    if i < 0:
        return "(no such section in the report yet)"
    rows, started = [], False
    for line in report[i + 1:].splitlines()[1:]:
        if line.startswith("|"):
            rows.append(line)
            started = True
        elif started or line.startswith("## "):
            break
    return "\n".join(rows) if rows else "(no rows yet)"


for name, heading in [("speed", "Learning speed"), ("verdicts", "Verdicts")]:
    pat = re.compile(r"(<!-- figure3:%s -->)\n.*?(<!-- /figure3:%s -->)" % (name, name), re.S)
    if not pat.search(page):
        raise SystemExit(f"figure3-report: {page_path} has no markers for `{name}`")
    page = pat.sub(lambda m: m.group(1) + "\n" + table_after(heading) + "\n" + m.group(2), page)
open(page_path, "w").write(page)
EOF
echo "figure3-report: docs/results/figure3-report/report.md; the tables of docs/results/figure3.md are up to date"
