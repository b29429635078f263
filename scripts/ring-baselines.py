#!/usr/bin/env python3
"""The ring's hand-designed baselines over seeds: `hacesak simulate --controller all` for seeds 0..N-1, then mean
± std of the mean speed, of the mean speed over the final 100 steps, of the speed spread, and the success and
collision rates, as a markdown table.
usage: scripts/ring-baselines.py [SEEDS]   (needs target/release/hacesak; runs go to runs/ring-baselines/)"""
import json, statistics, subprocess, sys

seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 10
rows = {}
for s in range(seeds):
    out = f"runs/ring-baselines/{s}"
    subprocess.run(["./target/release/hacesak", "simulate", "--controller", "all", "--seed", str(s), "--out", out],
                   check=True, stdout=subprocess.DEVNULL)
    for c in ["human", "hold", "follower-stopper"]:
        rows.setdefault(c, []).append(json.load(open(f"{out}/{c}/summary.json")))


def ms(xs):
    return f"{statistics.mean(xs):.2f} ± {statistics.stdev(xs):.2f}" if len(xs) > 1 else f"{xs[0]:.2f}"


print(f"| AV driver | episodes | mean speed (m/s) | final 100 steps (m/s) | final / v_eq | speed spread (m/s) | success | collisions |")
print("|---|---:|---:|---:|---:|---:|---:|---:|")
for c, rs in rows.items():
    print(f"| {c} | {len(rs)} | {ms([r['mean_speed'] for r in rs])} | {ms([r['mean_speed_last_100'] for r in rs])} | "
          f"{ms([r['mean_speed_last_100'] / r['goal_speed'] for r in rs])} | {ms([r['speed_spread'] for r in rs])} | "
          f"{sum(r['success'] for r in rs)}/{len(rs)} | {sum(r['collision'] for r in rs)}/{len(rs)} |")
