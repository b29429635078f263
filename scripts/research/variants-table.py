#!/usr/bin/env python3
"""Tabulates greedy success (mean ± std over the seeds present) of every run folder under runs/curves/ named
{env}__{variant}__{seed}, per task and variant, at a few training-episode marks; and the final row's mean.
usage: scripts/research/variants-table.py [ENV]   (runs come from scripts/research/learning-curves.sh or `hacesak train --out`)"""
import csv, glob, json, os, statistics, sys

want_env = sys.argv[1] if len(sys.argv) > 1 else None
runs = {}
for d in sorted(glob.glob("runs/curves/*__*__*")):
    env, variant, seed = os.path.basename(d).split("__")
    if want_env and env != want_env or not os.path.exists(f"{d}/summary.json"):
        continue
    if not json.load(open(f"{d}/summary.json")).get("finished"):
        continue  # a run still in progress
    rows = list(csv.DictReader(open(f"{d}/metrics.csv")))
    runs.setdefault((env, variant), []).append((seed, {int(r["train_episodes"]): float(r["success_hac"]) for r in rows}))
for env in sorted({e for e, _ in runs}):
    variants = [v for e, v in runs if e == env]
    marks = sorted(set().union(*[set(c) for v in variants for _, c in runs[(env, v)]]))
    marks = [m for i, m in enumerate(marks) if i % 2 == 0 or m == marks[-1]]
    print(f"\n{env}: greedy success_hac, mean ± std over seeds\n")
    print("| variant | seeds | " + " | ".join(str(m) for m in marks) + " |")
    print("|---|---|" + "---:|" * len(marks))
    for v in sorted(variants):
        rs = runs[(env, v)]
        cells = []
        for m in marks:
            vals = [c[m] for _, c in rs if m in c]
            if not vals:
                cells.append("")
            elif len(vals) == 1:
                cells.append(f"{vals[0]:.2f}")
            else:
                cells.append(f"{statistics.mean(vals):.2f} ± {statistics.stdev(vals):.2f}")
        print(f"| `{v}` | {','.join(s for s, _ in rs)} | " + " | ".join(cells) + " |")
