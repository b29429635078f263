#!/usr/bin/env bash
# Puts MuJoCo 3.17.0's shared library, taken from the PyPI wheel `mujoco==3.17.0`, into third_party/mujoco/lib/
# (git-ignored), where .cargo/config.toml points mujoco-rs. Idempotent: does nothing when the library is there.
# With --python it also makes third_party/mujoco/venv, a Python virtual environment with the `mujoco` 3.17.0
# package from PyPI, which the alignment tests step as the reference.
# Safe to run several times at once (cargo runs tests in parallel): one copy works under a lock
# (third_party/mujoco/.setup.lock), the others wait for it and then find everything in place.
# Needs python3 with pip and access to PyPI; downloads from nowhere else.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dir=$root/third_party/mujoco
lib=$dir/lib/libmujoco.so.3.17.0
want_python=false
[ "${1:-}" = "--python" ] && want_python=true
# The common case, without waiting for anybody's lock.
if [ -f "$lib" ] && { ! $want_python || [ -x "$dir/venv/bin/python" ]; }; then
  exit 0
fi
mkdir -p "$dir"
exec 9>"$dir/.setup.lock"
if command -v flock >/dev/null; then
  flock 9
else
  echo "setup-mujoco: flock (util-linux) not found; running without a lock" >&2
fi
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
  # Copied next to its final name, then renamed: a whole file or none, also across file systems.
  cp "$tmp/libmujoco.so.3.17.0" "$lib.part"
  mv "$lib.part" "$lib"
fi
if $want_python && [ ! -x "$dir/venv/bin/python" ]; then
  echo "setup-mujoco: making third_party/mujoco/venv with mujoco==3.17.0 from PyPI" >&2
  rm -rf "$dir/venv.tmp"
  python3 -m venv "$dir/venv.tmp"
  "$dir/venv.tmp/bin/python" -m pip install --quiet mujoco==3.17.0 >&2
  mv "$dir/venv.tmp" "$dir/venv"
fi
