#!/usr/bin/env bash
# The slow test tier (README, "Tests"): what the default `cargo test --release --workspace` leaves out.
#   cargo   the workspace's `#[ignore = "slow tier: …"]` tests: the learning bars (crates/runner/tests/learning.rs,
#           about 10 minutes on 2 cores) and the SUMO comparisons (crates/traffic/tests/sumo.rs, installing SUMO
#           from Debian as root; without root they fail, they do not skip); the bars known to fail today
#           (`known_failing_*`, `#[ignore = "known failing: …"]` with their measured values) are skipped
#   python  the Python package's pytest suite (scripts/ci/test-python.sh)
#   sb3     Stable-Baselines3's HER on the environments (scripts/ci/test-sb3.sh; PyTorch from PyPI)
#   slurm   the cluster tests (scripts/ci/test-slurm.sh) against the Slurm cluster that answers `sinfo`, or, where
#           none does, a local one that this script brings up and takes down (scripts/setup/slurm-local.sh, root)
# usage: scripts/ci/test-slow.sh [cargo] [python] [sb3] [slurm]   (default: all four, in this order; stops after the
#        first part that fails, with its status; the cargo part runs every test binary before it fails)
# A part whose real component is missing (SUMO, PyPI, Slurm) fails; none is counted as passed without running.
set -euo pipefail
cd "$(dirname "$0")/../.."
parts=("$@")
[ ${#parts[@]} -gt 0 ] || parts=(cargo python sb3 slurm)
for p in "${parts[@]}"; do
  case "$p" in
    cargo | python | sb3 | slurm) ;;
    *) echo "test-slow: unknown part '$p' (cargo, python, sb3, slurm)" >&2; exit 2 ;;
  esac
done
for p in "${parts[@]}"; do
  echo "test-slow: $p" >&2
  t=$(date +%s)
  case "$p" in
    cargo) cargo test --release --workspace --no-fail-fast -- --ignored --skip known_failing_ ;;
    python) scripts/ci/test-python.sh ;;
    sb3) scripts/ci/test-sb3.sh ;;
    slurm)
      if sinfo -h >/dev/null 2>&1; then
        scripts/ci/test-slurm.sh
      else
        scripts/setup/slurm-local.sh up
        rc=0
        scripts/ci/test-slurm.sh || rc=$?
        scripts/setup/slurm-local.sh down || true
        [ "$rc" = 0 ] || exit "$rc"
      fi
      ;;
  esac
  echo "test-slow: $p passed in $(($(date +%s) - t)) s" >&2
done
