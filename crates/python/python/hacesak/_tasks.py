"""The Python tasks registered in this process: name -> (environment factory, facts)."""

from __future__ import annotations

from typing import Any, Callable

_REGISTRY: dict[str, tuple[Callable[[], Any], dict]] = {}


def lookup(name: str) -> tuple[Callable[[], Any], dict]:
    """The factory and facts of a registered Python task (called by the Rust side)."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"no Python task `{name}` in this process: call hacesak.register_task first") from None
