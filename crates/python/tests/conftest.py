"""Shared helpers of the Python package's tests."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def cli() -> Path:
    """The `hacesak` binary of this checkout, built if missing (the Python runs are compared with it)."""
    exe = ROOT / "target" / "release" / "hacesak"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "hacesak"], cwd=ROOT, check=True)
    return exe


def metrics_without_wall(path: Path) -> list[list[str]]:
    """metrics.csv without its wall-clock column."""
    rows = [line.split(",") for line in path.read_text().splitlines()]
    k = rows[0].index("wall_s")
    return [r[:k] + r[k + 1:] for r in rows]


os.environ.setdefault("RAYON_NUM_THREADS", "1")
