#!/usr/bin/env python3
"""Checks that TensorBoard reads every run's event file under RUNS_DIR and finds in it what metrics.csv holds:
for each run folder, the scalars `eval/success_hac`, `eval/mean_return`, `train/env_steps` and
`level0/critic_loss` at the steps (training episodes) and with the values (to float32 precision) of its
metrics.csv rows. Exits 1 with a message on the first mismatch.

usage: check-tensorboard.py RUNS_DIR   (needs the `tensorboard` package: pip install tensorboard)"""
import csv, glob, os, sys

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

root = sys.argv[1]
runs = sorted(d for d in glob.glob(f"{root}/*") if os.path.isfile(f"{d}/metrics.csv"))
if not runs:
    sys.exit(f"check-tensorboard: no run folders under {root}")
for d in runs:
    ea = EventAccumulator(f"{d}/tb")
    ea.Reload()
    rows = list(csv.DictReader(open(f"{d}/metrics.csv")))
    for tag, col in [("eval/success_hac", "success_hac"), ("eval/mean_return", "mean_return"),
                     ("train/env_steps", "env_steps"), ("level0/critic_loss", "critic_loss_0")]:
        if tag not in ea.Tags()["scalars"]:
            sys.exit(f"check-tensorboard: {d}: no scalar {tag}")
        got = [(e.step, e.value) for e in ea.Scalars(tag)]
        want = [(int(r["train_episodes"]), float(r[col])) for r in rows]
        if [s for s, _ in got] != [s for s, _ in want]:
            sys.exit(f"check-tensorboard: {d}: {tag} steps {[s for s, _ in got]} != {[s for s, _ in want]}")
        for (s, a), (_, b) in zip(got, want):
            if abs(a - b) > 1e-4 * max(1.0, abs(b)):
                sys.exit(f"check-tensorboard: {d}: {tag} at step {s}: {a} != {b}")
print(f"check-tensorboard: {len(runs)} runs read back by TensorBoard")
