#!/usr/bin/env python3
"""Hand-designed baselines on a traffic task over seeds: `hacesak simulate --env ENV --controller all` for seeds
0..N-1, then mean ± std of the mean speed, of the mean speed over the final 100 steps (and its ratio to the end
goal's speed: v_eq on the ring, the target speed on the highway), of the speed spread over the episode and over
its final 100 steps, and the success and collision rates, as a markdown table. (The speeds are those the task
judges: all vehicles on the ring, the control range on the highway.)
With `--policies RUNS_DIR`, the same table for trained policies instead: every finished run of ENV in RUNS_DIR
(its checkpoint.bin is needed) drives the AVs greedily on the episodes of seeds 0..N-1, one row per variant, the
mean ± std over all its runs' episodes.
usage: scripts/research/traffic-baselines.py [ring|highway] [SEEDS] [--policies RUNS_DIR]   (needs
target/release/hacesak; simulations go to runs/ENV-baselines/ or runs/ENV-policies/)"""
import json, os, statistics, subprocess, sys

args = sys.argv[1:]
policies = None
if "--policies" in args:
    i = args.index("--policies")
    if i + 1 >= len(args):
        sys.exit("traffic-baselines: --policies needs a folder of run folders")
    policies = args[i + 1]
    del args[i:i + 2]
env = args[0] if len(args) > 0 else "ring"
seeds = int(args[1]) if len(args) > 1 else 10


def simulate(out, *what):
    subprocess.run(["./target/release/hacesak", "simulate", "--env", env, *what, "--out", out], check=True,
                   stdout=subprocess.DEVNULL)
    return out


rows = {}
if policies is None:
    for s in range(seeds):
        out = simulate(f"runs/{env}-baselines/{s}", "--controller", "all", "--seed", str(s))
        for c in ["human", "hold", "follower-stopper"]:
            rows.setdefault(c, []).append(json.load(open(f"{out}/{c}/summary.json")))
else:
    for name in sorted(os.listdir(policies)):
        run = os.path.join(policies, name)
        try:
            finished = json.load(open(os.path.join(run, "summary.json"))).get("finished")
        except (OSError, ValueError):
            continue
        if not name.startswith(env + "__") or not finished or not os.path.isfile(os.path.join(run, "checkpoint.bin")):
            continue
        variant = name.split("__")[1]
        for s in range(seeds):
            out = simulate(f"runs/{env}-policies/{name}/{s}", "--policy", run, "--seed", str(s))
            rows.setdefault(variant, []).append(json.load(open(f"{out}/summary.json")))
    if not rows:
        sys.exit(f"traffic-baselines: no finished {env} run with a checkpoint in {policies}")


def ms(xs):
    return f"{statistics.mean(xs):.2f} ± {statistics.stdev(xs):.2f}" if len(xs) > 1 else f"{xs[0]:.2f}"


who = "AV policy (variant)" if policies else "AV driver"
print(f"| {who} | episodes | mean speed (m/s) | final 100 steps (m/s) | final / goal speed | speed spread (m/s) "
      "| final 100 spread (m/s) | success | collisions |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
for c, rs in rows.items():
    print(f"| {c} | {len(rs)} | {ms([r['mean_speed'] for r in rs])} | {ms([r['mean_speed_last_100'] for r in rs])} | "
          f"{ms([r['mean_speed_last_100'] / r['goal_speed'] for r in rs])} | {ms([r['speed_spread'] for r in rs])} | "
          f"{ms([r['speed_spread_last_100'] for r in rs])} | "
          f"{sum(r['success'] for r in rs)}/{len(rs)} | {sum(r['collision'] for r in rs)}/{len(rs)} |")
