#!/bin/bash
# Issue 17's quick health screen of a traffic formulation (docs/research/traffic-formulation.md): a 50-episode hac-2l run
# per screening seed (SEEDS, default "100 101 102"), then `hacesak inspect` of its last checkpoint (a dead actor:
# saturated and blind to its goal). ENV=highway screens the highway (default: ring); HACESAK_BIN picks the binary.
#   scripts/research/traffic-formulation-quick.sh NAME [--set KEY=VALUE ...]
# writes runs/traffic-formulation/quick-NAME-SEED (and .log) and prints, per seed, its evaluations (episode, task
# success, final-100 speed) and the inspect table. About 1 min of one core per seed.
set -euo pipefail
cd "$(dirname "$0")/../.."
name=$1; shift
mkdir -p runs/traffic-formulation
echo "== $name: $*"
for seed in ${SEEDS:-100 101 102}; do
  out=runs/traffic-formulation/quick-$name-$seed
  if [ -e "$out" ]; then
    echo "quick screen: $out exists; pick another NAME or move it away (nothing is overwritten)" >&2
    exit 1
  fi
  nice -n 10 "${HACESAK_BIN:-target/release/hacesak}" train --env "${ENV:-ring}" --variant hac-2l --seed "$seed" --threads 1 --episodes 50 \
    --set train.eval_every=25 "$@" --out "$out" > "$out.log" 2>&1
  echo "seed $seed: $(cut -d, -f1,9,11 "$out/metrics.csv" | tail -n +2 | tr '\n' ' ')"
  nice -n 10 "${HACESAK_BIN:-target/release/hacesak}" inspect "$out" 2>&1 | tail -2
done
