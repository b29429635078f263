#!/usr/bin/env python3
"""How each variant explored in training, from the metrics.csv of its run folders: per level, the shares of
decisions taken in Test, Explore and Free mode and the mean normalised perturbation ‖(a − π)/b‖₂ of perturbed
decisions, averaged over every metrics row (after the first) of every finished run; for surprise explorers also
Clark's held-out error. Markdown table on stdout, variants in the order of `hacesak variants`.
usage: scripts/research/explore-stats.py RUN_DATA_DIR TASK   (e.g. docs/data/revision2/revision2-variants point-four-rooms)"""
import csv
import json
import os
import statistics
import sys

ORDER = ["hac-2l", "hac-3l", "hac-e-snn", "hac-e-son", "hac-e-sak", "hac-e-on", "hac-e-ak"]


def main(root, task):
    by = {}
    for name in sorted(os.listdir(root)):
        d = os.path.join(root, name)
        if not name.startswith(task + "__") or not os.path.isfile(os.path.join(d, "metrics.csv")):
            continue
        try:
            with open(os.path.join(d, "summary.json")) as f:
                if not json.load(f).get("finished"):
                    continue
        except (OSError, ValueError):
            continue
        variant = name.split("__")[1]
        with open(os.path.join(d, "metrics.csv")) as f:
            rows = list(csv.DictReader(f))[1:]
        by.setdefault(variant, []).extend(rows)
    cols = [("mode_test_0", "Test₀"), ("mode_explore_0", "Explore₀"), ("mode_free_0", "Free₀"),
            ("perturbation_0", "perturbation₀"), ("perturbation_1", "perturbation₁"),
            ("clark_held_out_0", "Clark held-out₀")]
    print("| variant | rows | " + " | ".join(c[1] for c in cols) + " |")
    print("|---|---:|" + "---:|" * len(cols))
    for v in sorted(by, key=lambda v: ORDER.index(v) if v in ORDER else len(ORDER)):
        rows = by[v]
        cells = []
        for key, _ in cols:
            vals = [float(r[key]) for r in rows if key in r and r[key] not in ("", "NaN", "nan")]
            cells.append(f"{statistics.mean(vals):.3f}" if vals and any(vals) else "–")
        print(f"| `{v}` | {len(rows)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
