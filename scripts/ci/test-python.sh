#!/usr/bin/env bash
# The Python package's tests: builds and installs `hacesak` from this checkout into its own venv (target/py-venv;
# everything from PyPI: maturin, patchelf, numpy, gymnasium, pytest), with MuJoCo's library copied into the
# wheel, then runs pytest on crates/python/tests. The first run downloads and builds (a few minutes); later runs
# reuse the venv and cargo's build.
# usage: scripts/ci/test-python.sh [PYTEST ARGS...]
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v python3 >/dev/null || { echo "test-python: python3 (3.10 or newer, with venv) is required" >&2; exit 1; }
venv=target/py-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
# The README's install command, with the test extras, by the pip that `python3 -m venv` gave (not upgraded: that
# pip must build the package too, MuJoCo's library included).
"$venv/bin/python" -m pip install -q './crates/python[test]'
cd crates/python/tests
exec ../../../"$venv"/bin/python -m pytest -q -p no:cacheprovider "$@"
