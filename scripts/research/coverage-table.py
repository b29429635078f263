#!/usr/bin/env python3
"""Mean ± std of early coverage per variant from the TSV that scripts/research/coverage.sh writes (variant, seed,
coverage), as a Markdown table in the order of `hacesak variants`.
usage: scripts/research/coverage-table.py COVERAGE.tsv"""
import statistics
import sys

ORDER = ["hac-2l", "hac-3l", "hac-e-snn", "hac-e-son", "hac-e-sak", "hac-e-on", "hac-e-ak"]


def main(path):
    by = {}
    with open(path) as f:
        for line in f:
            parts = line.split("\t")
            if len(parts) == 3:
                by.setdefault(parts[0], []).append(float(parts[2]))
    print("| variant | seeds | coverage, mean ± std | min | max |")
    print("|---|---:|---:|---:|---:|")
    for v in sorted(by, key=lambda v: (ORDER.index(v) if v in ORDER else len(ORDER), v)):
        x = by[v]
        sd = statistics.stdev(x) if len(x) > 1 else 0.0
        print(f"| `{v}` | {len(x)} | {statistics.mean(x):.3f} ± {sd:.3f} | {min(x):.3f} | {max(x):.3f} |")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
