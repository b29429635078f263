#!/usr/bin/env python3
"""Per-run table of greedy success_hac at every evaluation, then one line per run (finished or not, best,
final-L2 success at the last test, training clock). Used for the Ant tables of docs/results/hac.md.
usage: scripts/research/run-table.py RUN_DIR... (run folders made by `hacesak train --out` or `hacesak sweep`)"""
import csv, json, os, sys

dirs = [d.rstrip("/") for d in sys.argv[1:] if os.path.exists(os.path.join(d, "metrics.csv"))]
if not dirs:
    sys.exit("usage: scripts/research/run-table.py RUN_DIR...  (no run folder with a metrics.csv given)")
runs = []
for d in dirs:
    rows = list(csv.DictReader(open(os.path.join(d, "metrics.csv"))))
    try:
        finished = json.load(open(os.path.join(d, "summary.json"))).get("finished", False)
    except (OSError, ValueError):
        finished = False
    runs.append((os.path.basename(d), {int(r["train_episodes"]): r for r in rows}, rows[-1], finished))
marks = sorted(set().union(*[set(r[1]) for r in runs]))
print("| run | " + " | ".join(str(m) for m in marks) + " |")
print("|---|" + "---:|" * len(marks))
for name, by_ep, _, _ in runs:
    cells = [f"{float(by_ep[m]['success_hac']):.2f}" if m in by_ep else "" for m in marks]
    print(f"| {name} | " + " | ".join(cells) + " |")
print()
for name, by_ep, last, finished in runs:
    best = max(float(r["success_hac"]) for r in by_ep.values())
    print(
        f"- `{name}`: {'finished' if finished else 'at'} {last['train_episodes']} episodes, best {best:.2f}, "
        f"final-L2 success {float(last['success_final_l2']):.2f} at the last test; "
        f"{float(last['wall_s']) / 3600:.2f} h of training clock."
    )
