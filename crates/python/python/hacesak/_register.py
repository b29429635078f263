"""Gymnasium ids for hacesak's tasks: ``hacesak/NAME-v0``."""

from __future__ import annotations

import gymnasium as gym

from . import _core


def register_all() -> None:
    """Registers every task as ``hacesak/NAME-v0`` (single: :class:`hacesak.HacesakEnv`; vector:
    :class:`hacesak.HacesakVectorEnv` as the vector entry point). Safe to call again."""
    for name, _ in _core.tasks():
        env_id = f"hacesak/{name}-v0"
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="hacesak._envs:HacesakEnv",
            vector_entry_point="hacesak._envs:HacesakVectorEnv",
            kwargs={"name": name},
            disable_env_checker=False,
        )
