#!/usr/bin/env bash
# Puts MuJoCo 3.17.0's shared library, taken from the PyPI wheel `mujoco==3.17.0`, into third_party/mujoco/lib/
# (git-ignored), where .cargo/config.toml points mujoco-rs. Idempotent: does nothing when the library is there.
# With --python it also makes third_party/mujoco/venv, a Python virtual environment with the `mujoco` 3.17.0
# package from PyPI, which the alignment tests step as the reference.
# Safe to run several times at once (cargo runs tests in parallel): one copy works under a lock
# (third_party/mujoco/.setup.lock), the others wait for it and then find everything in place.
# Needs python3 and access to PyPI; downloads from nowhere else. The wheel comes through `python3 -m pip download`
# when that works (pip's index settings apply), else straight from PyPI's file host with Python's standard
# library: inside pip's isolated build environment (`pip install ./crates/python` with pip 23.2.1, the venv's
# python3 on PATH) `python3 -m pip` answers "No module named pip". Either way the wheel is the one pinned below
# and the library taken from it must have the pinned SHA-256.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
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
  # The wheel pip picks for --platform manylinux_2_28_x86_64 --python-version 3.11, with PyPI's address and
  # SHA-256 for it (PyPI's files never change), and the SHA-256 of the library inside it.
  wheel=mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl
  wheel_url=https://files.pythonhosted.org/packages/90/b8/1d1ccbee32bf9ffc26fe2f62207c4bae173c8791ee0da437c821c12a5c26
  wheel_url=$wheel_url/$wheel
  wheel_sha256=d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874
  lib_sha256=23496b023ee80fb61ab71167e94bc649f9941710fde96b18bb8204fb332523ad
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  if python3 -m pip --version >/dev/null 2>&1; then
    echo "setup-mujoco: downloading the mujoco 3.17.0 wheel from PyPI (pip)" >&2
    python3 -m pip download --quiet --no-deps --only-binary=:all: --platform manylinux_2_28_x86_64 \
      --python-version 3.11 mujoco==3.17.0 -d "$tmp" >&2 ||
      echo "setup-mujoco: pip download failed; trying PyPI without pip" >&2
  else
    echo "setup-mujoco: $(command -v python3) has no pip; downloading the mujoco 3.17.0 wheel from PyPI without it" >&2
  fi
  if [ ! -f "$tmp/$wheel" ]; then
    python3 - "$wheel_url" "$wheel_sha256" "$tmp/$wheel" <<'PY'
import hashlib, os, sys, time, urllib.request
url, want, dest = sys.argv[1:]
for attempt in range(1, 4):
    try:
        h = hashlib.sha256()
        with urllib.request.urlopen(url, timeout=180) as r, open(dest + ".part", "wb") as out:
            while chunk := r.read(1 << 20):
                h.update(chunk)
                out.write(chunk)
        break
    except OSError as e:
        print(f"setup-mujoco: download {attempt} of 3 failed: {e}", file=sys.stderr)
        if attempt == 3:
            sys.exit(1)
        time.sleep(5 * attempt)
if h.hexdigest() != want:
    sys.exit(f"setup-mujoco: {url} has SHA-256 {h.hexdigest()}, expected {want}")
os.rename(dest + ".part", dest)
PY
  fi
  python3 - "$tmp/$wheel" "$tmp/libmujoco.so.3.17.0" "$lib_sha256" <<'PY'
import hashlib, sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z:
    data = z.read("mujoco/libmujoco.so.3.17.0")
got = hashlib.sha256(data).hexdigest()
if got != sys.argv[3]:
    sys.exit(f"setup-mujoco: libmujoco.so.3.17.0 in {sys.argv[1]} has SHA-256 {got}, expected {sys.argv[3]}")
with open(sys.argv[2], "wb") as out:
    out.write(data)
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
