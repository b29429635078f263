#!/usr/bin/env python3
"""Issue 17's formulation search on the ring: one markdown table per candidate (a sweep folder).

Usage: scripts/research/traffic-formulation.py [--inspect] [--bin PATH] [FOLDER ...]

Each FOLDER is a sweep's output (`runs/traffic-formulation-*` by default, in name order), holding run folders
`ENV__VARIANT__SEED` with `metrics.csv` and `summary.json`. Per candidate and variant, over its seeds:

- solved: seeds whose final evaluation has task success >= 0.8 (the issue's rule), of the seeds that finished;
- final success: the final evaluation's task success (share of its greedy episodes), mean +- std;
- final-100 speed: the final evaluation's `task_measure` (mean speed of all vehicles over each episode's final
  100 steps, averaged over its episodes), m/s, and that over E[v_eq] (the equilibrium speed averaged over the
  drawn ring lengths L ~ U[length_min, length_max]; the episodes' own v_eq are not in metrics.csv, so this
  ratio is approximate: the bar itself is judged per episode);
- best evaluation: the largest task success of any evaluation after the first (episode 0: the initial
  networks), mean over seeds, with each seed's best and where it happened;
- run time: the runs' own wall time (`summary.json`, one thread), in all;
- with --inspect, `hacesak inspect` on each run's last checkpoint: which levels it flags as dead actors.

Unfinished runs are listed with how far they got and are left out of the counts. Standard library only.
"""

import csv
import json
import math
import os
import statistics
import subprocess
import sys
import tomllib
from pathlib import Path

SOLVED = 0.8


def v_eq(length, p):
    """IDM equilibrium speed of `vehicles` cars on a ring of `length` m (crates/traffic/src/ring.rs)."""
    idm = p["idm"]
    gap = length / p["vehicles"] - p["vehicle_length"]
    lo, hi = 0.0, idm["v0"]
    for _ in range(80):
        v = (lo + hi) / 2
        s = (idm["s0"] + v * idm["headway"]) / math.sqrt(1 - (v / idm["v0"]) ** idm["delta"])
        lo, hi = (v, hi) if s < gap else (lo, v)
    return lo


def mean_v_eq(p):
    a, b = p["length_min"], p["length_max"]
    n = 400
    return sum(v_eq(a + (b - a) * (i + 0.5) / n, p) for i in range(n)) / n


def read_run(d):
    rows = list(csv.DictReader(open(d / "metrics.csv")))
    summary = json.loads((d / "summary.json").read_text()) if (d / "summary.json").exists() else {}
    cfg = tomllib.loads((d / "config.toml").read_text())
    return rows, summary, cfg


def fmt(xs, digits=2):
    if not xs:
        return "–"
    m = statistics.mean(xs)
    s = statistics.pstdev(xs) if len(xs) > 1 else 0.0
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def dead_levels(binary, d):
    try:
        out = subprocess.run([binary, "inspect", str(d)], capture_output=True, text=True, timeout=300).stdout
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"inspect failed: {e}"
    dead = []
    for line in out.splitlines():
        parts = line.split()
        if parts and parts[0].isdigit() and "dead actor" in line:
            about = line.split("always about", 1)[-1].strip() if "always about" in line else ""
            dead.append(f"L{parts[0]} {about}".strip())
    return ", ".join(dead) if dead else "none"


def table(folder, inspect, binary):
    runs = sorted(p for p in folder.iterdir() if (p / "metrics.csv").exists())
    by_variant = {}
    for r in runs:
        env, variant, seed = r.name.split("__")
        by_variant.setdefault((env, variant), []).append((int(seed), r))
    print(f"### {folder.name}\n")
    if not by_variant:
        print("(no runs yet)\n")
        return
    print("| task / variant | solved (final success ≥ 0.8) | final success | final-100 speed (m/s) "
          "| / E[v_eq] | best evaluation | per seed: final success (best @ episode) | run time (s) |")
    print("|---|---:|---:|---:|---:|---:|---|---:|")
    notes = []
    for (env, variant), seeds in sorted(by_variant.items()):
        finals, speeds, ratios, bests, per_seed, wall = [], [], [], [], [], 0.0
        for seed, d in sorted(seeds):
            rows, summary, cfg = read_run(d)
            wall += float(summary.get("wall_s", rows[-1]["wall_s"] if rows else 0.0))
            target = cfg["train"]["episodes"]
            if not rows:
                continue
            last = rows[-1]
            done = summary.get("finished", False) and int(last["train_episodes"]) == target
            later = [r for r in rows if int(r["train_episodes"]) > 0] or rows
            best = max(later, key=lambda r: float(r["success_task"]))
            tag = ""
            if inspect:
                tag = f", dead: {dead_levels(binary, d)}"
            if not done:
                notes.append(f"{env}/{variant} seed {seed}: unfinished, at {last['train_episodes']} of {target} "
                             f"episodes (last evaluation success {float(last['success_task']):.1f})")
                per_seed.append(f"{seed}: unfinished at {last['train_episodes']}{tag}")
                continue
            f = float(last["success_task"])
            finals.append(f)
            speeds.append(float(last["task_measure"]))
            if env == "ring":
                ratios.append(float(last["task_measure"]) / mean_v_eq(cfg["env"]["ring"]))
            bests.append(float(best["success_task"]))
            per_seed.append(f"{seed}: {f:.1f} ({float(best['success_task']):.1f} @ {best['train_episodes']}{tag})")
        solved = sum(f >= SOLVED for f in finals)
        print(f"| {env} / {variant} | {solved}/{len(finals)} | {fmt(finals)} | {fmt(speeds)} | {fmt(ratios)} "
              f"| {fmt(bests)} | {'; '.join(per_seed)} | {wall:.0f} |")
    print()
    for n in notes:
        print(f"- {n}")
    if notes:
        print()


def main(argv):
    inspect = "--inspect" in argv
    argv = [a for a in argv if a != "--inspect"]
    binary = "target/release/hacesak"
    if "--bin" in argv:
        i = argv.index("--bin")
        binary = argv[i + 1]
        del argv[i : i + 2]
    folders = [Path(a) for a in argv] or sorted(Path("runs").glob("traffic-formulation-*"))
    if not folders:
        sys.exit("no sweep folders: run a sweep in experiments/traffic-formulation/ first")
    for f in folders:
        if not f.is_dir():
            sys.exit(f"{f}: not a folder")
        table(f, inspect, binary)


if __name__ == "__main__":
    main(sys.argv[1:])
