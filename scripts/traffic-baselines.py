#!/usr/bin/env python3
"""Hand-designed baselines on a traffic task over seeds: `hacesak simulate --env ENV --controller all` for seeds
0..N-1, then mean ± std of the mean speed, of the mean speed over the final 100 steps (and its ratio to the end
goal's speed: v_eq on the ring, the target speed on the highway), of the speed spread over the episode and over
its final 100 steps, and the success and collision rates, as a markdown table. (The speeds are those the task
judges: all vehicles on the ring, the control range on the highway.)
usage: scripts/traffic-baselines.py [ring|highway] [SEEDS]   (needs target/release/hacesak; runs go to
runs/ENV-baselines/)"""
import json, statistics, subprocess, sys

env = sys.argv[1] if len(sys.argv) > 1 else "ring"
seeds = int(sys.argv[2]) if len(sys.argv) > 2 else 10
rows = {}
for s in range(seeds):
    out = f"runs/{env}-baselines/{s}"
    subprocess.run(["./target/release/hacesak", "simulate", "--env", env, "--controller", "all", "--seed", str(s),
                    "--out", out], check=True, stdout=subprocess.DEVNULL)
    for c in ["human", "hold", "follower-stopper"]:
        rows.setdefault(c, []).append(json.load(open(f"{out}/{c}/summary.json")))


def ms(xs):
    return f"{statistics.mean(xs):.2f} ± {statistics.stdev(xs):.2f}" if len(xs) > 1 else f"{xs[0]:.2f}"


print("| AV driver | episodes | mean speed (m/s) | final 100 steps (m/s) | final / goal speed | speed spread (m/s) "
      "| final 100 spread (m/s) | success | collisions |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
for c, rs in rows.items():
    print(f"| {c} | {len(rs)} | {ms([r['mean_speed'] for r in rs])} | {ms([r['mean_speed_last_100'] for r in rs])} | "
          f"{ms([r['mean_speed_last_100'] / r['goal_speed'] for r in rs])} | {ms([r['speed_spread'] for r in rs])} | "
          f"{ms([r['speed_spread_last_100'] for r in rs])} | "
          f"{sum(r['success'] for r in rs)}/{len(rs)} | {sum(r['collision'] for r in rs)}/{len(rs)} |")
