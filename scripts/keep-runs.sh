#!/usr/bin/env bash
# Keeps the small files of finished runs (config.toml, metrics.csv, summary.json) in the repository, so that
# a long protocol carried over several sessions on fresh machines loses nothing, and its tables can be made
# again from the repository alone.
#   scripts/keep-runs.sh save [SWEEP...]     runs/SWEEP/RUN → docs/data/revision2/SWEEP/RUN (finished runs only)
#   scripts/keep-runs.sh restore [SWEEP...]  the reverse, for run folders that do not exist yet: `hacesak sweep`
#                                            then counts them finished and skips them
# SWEEP defaults to every sweep folder named revision2-* (under runs/ to save, under the store to restore).
# The store is a folder of docs/data/ (docs/data/README.md): docs/data/revision2 by default; KEEP_STORE=DIR keeps
# them in DIR instead (revision 3: KEEP_STORE=docs/data/revision3; issue 17: KEEP_STORE=docs/data/traffic).
# Files already in place are never overwritten: a file that differs is reported and left as it is.
set -euo pipefail
cd "$(dirname "$0")/.."
store=${KEEP_STORE:-docs/data/revision2}
mode=${1:?usage: scripts/keep-runs.sh save|restore [SWEEP...]}
shift
case $mode in
  save) from=runs; to=$store ;;
  restore) from=$store; to=runs ;;
  *) echo "keep-runs: unknown mode $mode (save or restore)" >&2; exit 2 ;;
esac
sweeps=("$@")
if [ ${#sweeps[@]} -eq 0 ]; then
  for d in "$from"/revision2-*/; do [ -d "$d" ] && sweeps+=("$(basename "$d")"); done
fi
copied=0 differ=0
for s in "${sweeps[@]}"; do
  for run in "$from/$s"/*/; do
    run=${run%/}
    [ -f "$run/summary.json" ] && grep -q '"finished": true' "$run/summary.json" || continue
    dest="$to/$s/$(basename "$run")"
    # restoring never adds files to a run folder that exists (it may be a run in progress)
    [ "$mode" = restore ] && [ -e "$dest" ] && continue
    mkdir -p "$dest"
    for f in config.toml metrics.csv summary.json; do
      if [ ! -e "$dest/$f" ]; then
        cp "$run/$f" "$dest/$f.tmp.$$" && mv -n "$dest/$f.tmp.$$" "$dest/$f"
        copied=$((copied + 1))
      elif ! cmp -s "$run/$f" "$dest/$f"; then
        echo "keep-runs: $dest/$f differs from $run/$f; left as it is" >&2
        differ=$((differ + 1))
      fi
    done
  done
done
echo "keep-runs $mode: $copied files copied, $differ left because they differ"
