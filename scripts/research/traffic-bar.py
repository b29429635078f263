#!/usr/bin/env python3
"""What hand-designed AV controllers reach on a traffic task, over seeds, as a markdown table
(docs/research/traffic-bar.md).

usage: scripts/research/traffic-bar.py ENV SEEDS CONTROLLER... [--set KEY=VALUE]... [--csv FILE] [--baselines FILE]
  ENV          ring or highway
  SEEDS        e.g. 100-109 (screening) or 0-9 (reporting), or a comma list
  CONTROLLER   any `hacesak simulate --controller` string, e.g. human, follower-stopper (its own ±3 m/s²),
               follower-stopper=0.8x@av (U = 0.8 v_eq through the AV's own ±0.5 m/s²), pi-saturation,
               proportional=0.9x,0.5,2, idm=2
  --set        a road parameter passed on to simulate (repeatable)
  --csv FILE   also write one row per controller and seed
  --baselines FILE
               also write, for `hacesak report --baselines FILE`, one row per controller: env, name (`all-human`
               for human), success_task (the share of seeds meeting the bar), seeds; an existing FILE is refused

Each (controller, seed) is `hacesak simulate --env ENV --controller C --seed S --out
runs/traffic-bar/ENV/C/S` (with `--set K=V`: runs/traffic-bar/ENV+K=V/C/S; needs target/release/hacesak): the first evaluation episode of that seed. Per
controller, over the seeds: mean ± std of the mean speed of the final 100 steps (all vehicles on the ring, the
control range on the highway), of its ratio to the end goal's speed (v_eq(L) on the ring, the target speed on
the highway), the ratio that 80 % of the seeds reach (the 20th-percentile seed: 8 of 10 are at or above it), of
the speed spread over the final 100 steps; the task's own success count under its current bar; collisions."""
import csv, json, math, os, statistics, subprocess, sys


def seeds_of(spec):
    out = []
    for part in spec.split(","):
        if "-" in part:
            a, b = part.split("-", 1)
            out += range(int(a), int(b) + 1)
        else:
            out.append(int(part))
    return out


def ms(xs):
    return f"{statistics.mean(xs):.2f} ± {statistics.stdev(xs):.2f}" if len(xs) > 1 else f"{xs[0]:.2f}"


def reached_by(xs, share=0.8):
    """The largest value that at least `share` of xs reach."""
    s = sorted(xs)
    return s[len(s) - math.ceil(share * len(s))]


def main(argv):
    sets, csv_path, base_path, pos = [], None, None, []
    it = iter(argv)
    for a in it:
        if a == "--set":
            sets += ["--set", next(it)]
        elif a == "--csv":
            csv_path = next(it)
        elif a == "--baselines":
            base_path = next(it)
        else:
            pos.append(a)
    if len(pos) < 3 or pos[0] not in ("ring", "highway"):
        sys.exit(__doc__)
    env, seeds, ctrls = pos[0], seeds_of(pos[1]), pos[2:]
    if base_path and os.path.exists(base_path):
        sys.exit(f"traffic-bar: {base_path} exists; it is left as it is (choose another name)")
    rows = []
    # Runs with road settings go to their own folders (runs/traffic-bar/ring+env.ring.noise=0.3/...).
    road = env + "".join("+" + kv for kv in sets[1::2])
    for c in ctrls:
        for s in seeds:
            out = f"runs/traffic-bar/{road}/{c}/{s}"
            subprocess.run(["./target/release/hacesak", "simulate", "--env", env, "--controller", c, "--seed", str(s),
                            "--out", out, *sets], check=True, stdout=subprocess.DEVNULL)
            r = json.load(open(f"{out}/summary.json"))
            r.update(controller=c, seed=s, ratio=r["mean_speed_last_100"] / r["goal_speed"])
            rows.append(r)
    if csv_path:
        keys = ["controller", "seed", "length", "goal_speed", "mean_speed_last_100", "ratio", "speed_spread_last_100",
                "success", "collision"]
        with open(csv_path, "w", newline="") as f:
            w = csv.DictWriter(f, keys, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
    if base_path:
        tmp = f"{base_path}.tmp.{os.getpid()}"
        with open(tmp, "w", newline="") as f:
            f.write("env,name,success_task,seeds\n")
            for c in ctrls:
                rs = [r for r in rows if r["controller"] == c]
                name = "all-human" if c == "human" else c
                share = sum(r["success"] for r in rs) / len(rs)
                seeds_txt = pos[1].replace(",", " ")
                f.write(f"{env},{name},{share:.4f},{seeds_txt}\n")
        os.link(tmp, base_path)  # fails if the file appeared meanwhile: nothing is overwritten
        os.unlink(tmp)
    goal = "v_eq" if env == "ring" else "target speed"
    print(f"{road}, seeds {pos[1]} ({len(seeds)} episodes each)\n")
    print(f"| AV controller | final 100 steps (m/s) | final / {goal} | reached by 80 % of seeds | final 100 spread (m/s) "
          "| success (current bar) | collisions |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for c in ctrls:
        rs = [r for r in rows if r["controller"] == c]
        ratios = [r["ratio"] for r in rs]
        print(f"| `{c}` | {ms([r['mean_speed_last_100'] for r in rs])} | {ms(ratios)} | {reached_by(ratios):.3f} | "
              f"{ms([r['speed_spread_last_100'] for r in rs])} | {sum(r['success'] for r in rs)}/{len(rs)} | "
              f"{sum(r['collision'] for r in rs)}/{len(rs)} |")


if __name__ == "__main__":
    main(sys.argv[1:])
