#!/usr/bin/env python3
"""Puts the generated revision-2 tables into docs/results/synchronized.md, between markers `<!-- rev2:NAME -->` and
`<!-- /rev2:NAME -->`, so that the tables there are always the script's, never typed in:
  speed      the report's "Learning speed" table   (docs/results/revision2-report/report.md)
  claims     the report's claims table
  verdicts   the report's verdicts, per claim and task
  ablations  the report's ablation table
  final      the report's final success_hac table
  coverage   docs/research/revision2-coverage.md
  explore    scripts/research/explore-stats.py on the variants' point-four-rooms runs
usage: scripts/research/revision2-tables.py   (run by scripts/research/revision2-report.sh)"""
import re
import subprocess
import sys

REPORT = "docs/results/revision2-report/report.md"
RESULTS = "docs/results/synchronized.md"


def section_table(md, heading):
    """The first Markdown table after the heading that starts with `heading`."""
    i = md.find("\n## " + heading)
    if i < 0:
        return "(no such section in the report yet)"
    lines = md[i + 1 :].splitlines()[1:]
    table, started = [], False
    for line in lines:
        if line.startswith("|"):
            table.append(line)
            started = True
        elif started:
            break
        elif line.startswith("## "):
            break
    return "\n".join(table) if table else "(no rows yet)"


def main():
    md = open(REPORT).read()
    blocks = {
        "final": section_table(md, "Final success_hac"),
        "speed": section_table(md, "Learning speed"),
        "claims": section_table(md, "The report's claims"),
        "verdicts": section_table(md, "Verdicts"),
        "ablations": section_table(md, "Ablations"),
        # the table alone, without the research-note banner above it
        "coverage": "\n".join(l for l in open("docs/research/revision2-coverage.md").read().splitlines()
                              if l.startswith("|")),
        "explore": subprocess.run(
            ["scripts/research/explore-stats.py", "docs/data/revision2/revision2-variants", "point-four-rooms"],
            check=True, capture_output=True, text=True).stdout.strip(),
    }
    text = open(RESULTS).read()
    for name, table in blocks.items():
        pat = re.compile(r"<!-- rev2:%s -->.*?<!-- /rev2:%s -->" % (name, name), re.S)
        block = "<!-- rev2:%s -->\n%s\n<!-- /rev2:%s -->" % (name, table, name)
        text, n = pat.subn(lambda m: block, text)
        if n == 0:
            print(f"revision2-tables: no marker for {name} in {RESULTS}", file=sys.stderr)
    open(RESULTS, "w").write(text)


if __name__ == "__main__":
    main()
