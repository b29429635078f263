#!/usr/bin/env bash
# Stable-Baselines3 (HER) on hacesak's environments: a venv of its own under target/ (stable-baselines3 pulls
# PyTorch from PyPI, its CUDA build even without a GPU: a venv of about 5.7 GB; kept for later runs), the
# package installed from this checkout, then crates/python/tests/test_sb3.py with SB3 required.
# usage: [SB3_INSTALL_ONLY=1] scripts/ci/test-sb3.sh [PYTEST ARGS...]
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v python3 >/dev/null || { echo "test-sb3: python3 (3.10 or newer, with venv) is required" >&2; exit 1; }
venv=target/sb3-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -c "import stable_baselines3" 2>/dev/null || "$venv/bin/python" -m pip install -q 'stable-baselines3>=2.4,<3'
# SB3_INSTALL_ONLY=1: stop here (CI installs SB3 while cargo builds, then runs the tests later).
[ "${SB3_INSTALL_ONLY:-0}" = 1 ] && exit 0
"$venv/bin/python" -m pip install -q './crates/python[test]'
cd crates/python/tests
HACESAK_REQUIRE_SB3=1 exec ../../../"$venv"/bin/python -m pytest -q -p no:cacheprovider test_sb3.py "$@"
