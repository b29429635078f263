"""Gymnasium environments over hacesak's Rust tasks: :class:`HacesakVectorEnv` and :class:`HacesakEnv`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core


def _spaces(spec: dict) -> tuple[spaces.Dict, spaces.Box]:
    sd, gd = spec["state_dim"], spec["end_goal_dim"]
    inf = np.float32(np.inf)
    obs = spaces.Dict(
        {
            "observation": spaces.Box(-inf, inf, (sd,), np.float32),
            "achieved_goal": spaces.Box(-inf, inf, (gd,), np.float32),
            "desired_goal": spaces.Box(-inf, inf, (gd,), np.float32),
        }
    )
    act = spaces.Box(np.asarray(spec["action_low"], np.float32), np.asarray(spec["action_high"], np.float32))
    return obs, act


def _fresh_seed() -> int:
    return int(np.random.SeedSequence().generate_state(1, np.uint64)[0])


class ResetNeeded(gym.error.ResetNeeded, RuntimeError):
    """``step`` before the first ``reset`` (Gymnasium's ``ResetNeeded``; also a ``RuntimeError``)."""


class ClosedEnvironmentError(gym.error.ClosedEnvironmentError, RuntimeError):
    """``step`` or ``reset`` after ``close`` (Gymnasium's ``ClosedEnvironmentError``; also a ``RuntimeError``)."""


def _count(what: str, value: Any, low: int, high: int | None = None) -> int:
    """``value`` as an int of at least ``low`` (and at most ``high``), else ``ValueError`` naming ``what``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{what}: {value!r}, expected an int")
    v = int(value)
    if v < low or (high is not None and v > high):
        bounds = f"from {low} to {high}" if high is not None else f"of at least {low}"
        raise ValueError(f"{what}: {v}, expected an int {bounds}")
    return v


_MAX_SEED = 2**64 - 1


class _Buffers:
    """The arrays the Rust side writes into, allocated once."""

    def __init__(self, n: int, spec: dict):
        sd, gd = spec["state_dim"], spec["end_goal_dim"]
        self.obs = np.zeros((n, sd), np.float32)
        self.achieved = np.zeros((n, gd), np.float32)
        self.desired = np.zeros((n, gd), np.float32)
        self.reward = np.zeros(n, np.float32)
        self.terminated = np.zeros(n, np.bool_)
        self.truncated = np.zeros(n, np.bool_)
        self.success = np.zeros(n, np.bool_)
        self.task_success = np.zeros(n, np.bool_)
        self.task_return = np.zeros(n, np.float64)

    def observation(self, copy: bool) -> dict[str, np.ndarray]:
        f = np.copy if copy else (lambda a: a)
        return {"observation": f(self.obs), "achieved_goal": f(self.achieved), "desired_goal": f(self.desired)}


def _compute_reward(thresholds: np.ndarray, achieved_goal, desired_goal, info=None) -> np.ndarray:
    a = np.asarray(achieved_goal, np.float32)
    d = np.asarray(desired_goal, np.float32)
    reached = np.all(np.abs(a - d) <= thresholds, axis=-1)
    return np.where(reached, np.float32(0.0), np.float32(-1.0)).astype(np.float32)


class HacesakVectorEnv(VectorEnv):
    """``num_envs`` instances of a hacesak task stepped together in Rust, the GIL released.

    Observations are goal dictionaries (``observation``: the task's state; ``achieved_goal``: its end-goal
    projection; ``desired_goal``: the end goal), float32. The reward is HAC's: 0 when the end goal is reached
    within the task's thresholds, else -1 (:meth:`compute_reward`). ``terminated`` marks the goal reached where
    it ends the episode, or the task's own end (a traffic collision); ``truncated`` the task's step budget.
    ``info`` holds ``is_success`` (HAC's goal test) and, at an episode's end, the task's own ``task_success``
    and ``task_return`` (each with Gymnasium's ``_key`` mask). An instance whose episode ended is reset at the
    next step (Gymnasium's next-step autoreset; its action is then ignored). Actions are clipped to the bounds.

    Instance ``i`` draws its goals and starts from the stream ``(seed, i)`` of the Rust ``BatchEnv``, so the
    same seed gives the same episodes as the runner's environments; ``reset(seed=s)`` restarts every stream
    from ``s``. ``params`` are the task's parameters by the keys of ``--set env.*`` (``model``, ``ring``,
    ``highway``: nested dicts or dotted keys). ``copy=False`` returns the preallocated arrays themselves
    (overwritten at the next step) instead of copies. ``stream`` picks the family of random streams: the
    runner's training environments' by default, ``hacesak.STREAM_ENV_EVAL`` for its evaluation episodes.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        name: str,
        num_envs: int,
        seed: int | None = None,
        threads: int = 1,
        train_goals: bool = True,
        copy: bool = True,
        stream: int = _core.STREAM_ENV_TRAIN,
        **params: Any,
    ):
        # Checked here, so that a negative or huge count is a ValueError naming it, not a bare OverflowError.
        num_envs = _count("num_envs", num_envs, 1, _core.MAX_ENVS)
        threads = _count("threads", threads, 1, _core.MAX_THREADS)
        seed = _fresh_seed() if seed is None else _count("seed", seed, 0, _MAX_SEED)
        params = _nest(params)
        self.spec_dict = _core.task_spec(name, params)
        self.name = name
        self._core = _core.VecCore(name, num_envs, seed, params, threads, train_goals, True, stream)
        self._needs_reset = True
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.spec_dict)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._thresholds = np.asarray(self.spec_dict["end_goal_thresholds"], np.float32)
        self._b = _Buffers(num_envs, self.spec_dict)
        self._copy = copy
        self._actions = np.zeros((num_envs, self.spec_dict["action_dim"]), np.float32)

    def _check_open(self, what: str) -> None:
        if self._core is None:
            raise ClosedEnvironmentError(
                f"{what}: this {self.name} vector environment is closed; make a new one (hacesak.make_vec)"
            )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_open("reset")
        if seed is not None:
            if not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed: {seed!r}, expected a non-negative int (one seed for all instances)")
            self._np_random, _ = gym.utils.seeding.np_random(int(seed))
        b = self._b
        self._core.reset(b.obs, b.achieved, b.desired, None if seed is None else int(seed))
        self._needs_reset = False
        return b.observation(self._copy), {}

    def step(self, actions):
        self._check_open("step")
        if self._needs_reset:
            raise ResetNeeded("step: call reset() before the first step (Gymnasium's order)")
        a = np.asarray(actions)
        if a.shape != self._actions.shape:
            raise ValueError(f"actions: shape {a.shape}, expected {self._actions.shape} (num_envs x action_dim)")
        np.copyto(self._actions, a, casting="same_kind")
        b = self._b
        self._core.step(
            self._actions, b.obs, b.achieved, b.desired, b.reward, b.terminated, b.truncated, b.success,
            b.task_success, b.task_return,
        )
        ended = b.terminated | b.truncated
        c = np.copy if self._copy else (lambda x: x)
        info = {
            "is_success": c(b.success),
            "_is_success": np.ones(self.num_envs, np.bool_),
            "task_success": c(b.task_success),
            "_task_success": ended.copy(),
            "task_return": c(b.task_return),
            "_task_return": ended.copy(),
        }
        return b.observation(self._copy), c(b.reward), c(b.terminated), c(b.truncated), info

    def compute_reward(self, achieved_goal, desired_goal, info=None) -> np.ndarray:
        """HAC's reward for goal pairs (any leading shape): 0 where reached within the thresholds, else -1."""
        return _compute_reward(self._thresholds, achieved_goal, desired_goal, info)

    def close_extras(self, **kwargs):
        self._core = None


class HacesakEnv(gym.Env):
    """One instance of a hacesak task as a goal-conditioned ``gymnasium.Env`` (the spaces, reward, end flags and
    ``info`` of :class:`HacesakVectorEnv`, without autoreset). Works with Stable-Baselines3's ``HerReplayBuffer``
    as it is (``compute_reward`` is vectorised)."""

    metadata = {"render_modes": []}

    def __init__(self, name: str, seed: int | None = None, train_goals: bool = True, **params: Any):
        seed = _fresh_seed() if seed is None else _count("seed", seed, 0, _MAX_SEED)
        params = _nest(params)
        self.spec_dict = _core.task_spec(name, params)
        self.name = name
        self._core = _core.VecCore(name, 1, seed, params, 1, train_goals, False)
        self._needs_reset = True
        self.observation_space, self.action_space = _spaces(self.spec_dict)
        self._thresholds = np.asarray(self.spec_dict["end_goal_thresholds"], np.float32)
        self._b = _Buffers(1, self.spec_dict)
        self._actions = np.zeros((1, self.spec_dict["action_dim"]), np.float32)

    def _obs(self) -> dict[str, np.ndarray]:
        b = self._b
        return {"observation": b.obs[0].copy(), "achieved_goal": b.achieved[0].copy(), "desired_goal": b.desired[0].copy()}

    def _check_open(self, what: str) -> None:
        if self._core is None:
            raise ClosedEnvironmentError(f"{what}: this {self.name} environment is closed; make a new one (hacesak.make)")

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_open("reset")
        if seed is not None:
            seed = _count("seed", seed, 0, _MAX_SEED)
        super().reset(seed=seed)
        b = self._b
        self._core.reset(b.obs, b.achieved, b.desired, seed)
        self._needs_reset = False
        return self._obs(), {}

    def step(self, action):
        self._check_open("step")
        if self._needs_reset:
            raise ResetNeeded("step: call reset() before the first step (Gymnasium's order)")
        a = np.asarray(action)
        if a.shape != self._actions.shape[1:]:
            raise ValueError(f"action: shape {a.shape}, expected {self._actions.shape[1:]}")
        np.copyto(self._actions[0], a, casting="same_kind")
        b = self._b
        self._core.step(
            self._actions, b.obs, b.achieved, b.desired, b.reward, b.terminated, b.truncated, b.success,
            b.task_success, b.task_return,
        )
        info: dict[str, Any] = {"is_success": bool(b.success[0])}
        if b.terminated[0] or b.truncated[0]:
            info["task_success"] = bool(b.task_success[0])
            info["task_return"] = float(b.task_return[0])
        return self._obs(), float(b.reward[0]), bool(b.terminated[0]), bool(b.truncated[0]), info

    def close(self):
        """Frees the task; ``step`` and ``reset`` then raise :class:`ClosedEnvironmentError`."""
        self._core = None
        super().close()

    def compute_reward(self, achieved_goal, desired_goal, info=None) -> np.ndarray:
        """HAC's reward for goal pairs (any leading shape): 0 where reached within the thresholds, else -1."""
        return _compute_reward(self._thresholds, achieved_goal, desired_goal, info)


def _nest(params: dict) -> dict:
    """``{"ring.vehicles": 22}`` as ``{"ring": {"vehicles": 22}}`` (dotted keys, as ``--set env.ring.vehicles``)."""
    out: dict = {}
    for k, v in params.items():
        parts = str(k).split(".")
        d = out
        for p in parts[:-1]:
            d = d.setdefault(p, {})
            if not isinstance(d, dict):
                raise ValueError(f"env.{k}: {p} is both a value and a table")
        if isinstance(v, dict) and isinstance(d.get(parts[-1]), dict):
            d[parts[-1]].update(v)
        else:
            d[parts[-1]] = v
    return out
