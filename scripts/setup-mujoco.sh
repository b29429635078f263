#!/usr/bin/env bash
# Puts MuJoCo 3.17.0's shared library, taken from the PyPI wheel `mujoco==3.17.0`, into third_party/mujoco/lib/
# (git-ignored), where .cargo/config.toml points mujoco-rs. Idempotent: does nothing when the library is there.
# With --python it also makes third_party/mujoco/venv, a Python virtual environment with the `mujoco` 3.17.0
# package from PyPI, which the alignment tests step as the reference.
# Needs python3 with pip and access to PyPI; downloads from nowhere else.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dir=$root/third_party/mujoco
lib=$dir/lib/libmujoco.so.3.17.0
if [ ! -f "$lib" ]; then
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  echo "setup-mujoco: downloading the mujoco 3.17.0 wheel from PyPI" >&2
  python3 -m pip download --quiet --no-deps --only-binary=:all: --platform manylinux_2_28_x86_64 \
    --python-version 3.11 mujoco==3.17.0 -d "$tmp" >&2
  whl=$(ls "$tmp"/mujoco-3.17.0-*.whl)
  python3 - "$whl" "$tmp/libmujoco.so.3.17.0" <<'PY'
import sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z, open(sys.argv[2], "wb") as out:
    out.write(z.read("mujoco/libmujoco.so.3.17.0"))
PY
  mkdir -p "$dir/lib"
  mv "$tmp/libmujoco.so.3.17.0" "$lib"   # rename within one file system is atomic enough: a whole file or none
fi
if [ "${1:-}" = "--python" ] && [ ! -x "$dir/venv/bin/python" ]; then
  echo "setup-mujoco: making third_party/mujoco/venv with mujoco==3.17.0 from PyPI" >&2
  rm -rf "$dir/venv.tmp"
  python3 -m venv "$dir/venv.tmp"
  "$dir/venv.tmp/bin/python" -m pip install --quiet mujoco==3.17.0 >&2
  mv "$dir/venv.tmp" "$dir/venv"
fi
