#!/usr/bin/env bash
# Trains one task with its default budget for several seeds and prints the greedy success curves
# (HAC's success at each evaluation) as a markdown table, as quoted in the README.
# usage: scripts/research/learning-curves.sh ENV VARIANT SEED... (runs go to runs/curves/)
set -euo pipefail
cd "$(dirname "$0")/../.."
env=$1; variant=$2; shift 2
cargo build --release -q -p hacesak
for seed in "$@"; do
  dir=runs/curves/${env}__${variant}__${seed}
  if [ ! -f "$dir/summary.json" ] || ! grep -q '"finished": true' "$dir/summary.json"; then
    rm -rf "$dir"
    ./target/release/hacesak train --env "$env" --variant "$variant" --seed "$seed" --out "$dir" >/dev/null 2>&1
  fi
done
python3 - "$env" "$variant" "$@" <<'PY'
import csv, json, sys
env, variant, seeds = sys.argv[1], sys.argv[2], sys.argv[3:]
cols, walls = {}, {}
for s in seeds:
    d = f"runs/curves/{env}__{variant}__{s}"
    rows = list(csv.DictReader(open(f"{d}/metrics.csv")))
    cols[s] = {int(r["train_episodes"]): float(r["success_hac"]) for r in rows}
    walls[s] = json.load(open(f"{d}/summary.json"))["wall_s"]
eps = sorted(set().union(*[c.keys() for c in cols.values()]))
print(f"| {env} {variant}: training episodes | " + " | ".join(f"seed {s}" for s in seeds) + " | mean |")
print("|---:|" + "---:|" * (len(seeds) + 1))
for e in eps:
    vals = [cols[s].get(e) for s in seeds]
    have = [v for v in vals if v is not None]
    print(f"| {e} | " + " | ".join("" if v is None else f"{v:.2f}" for v in vals) + f" | {sum(have)/len(have):.2f} |")
print("| training wall-clock (s) | " + " | ".join(f"{walls[s]:.0f}" for s in seeds) + " | |")
PY
