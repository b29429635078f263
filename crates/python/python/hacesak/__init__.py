"""hacesak for Python: Hierarchical Actor-Critic (HAC, HAC-E-SAK) in Rust.

- :func:`make_vec` / :func:`make`: hacesak's tasks as Gymnasium vector / single environments (goal
  dictionaries, HAC's reward, next-step autoreset), stepped in Rust with the GIL released; also registered
  with Gymnasium as ``hacesak/NAME-v0`` (``gymnasium.make("hacesak/point-four-rooms-v0")``).
- :func:`train`: a whole training run of the Rust runner (run folder, metrics, checkpoints, resume), with a
  progress callback; Ctrl-C stops it with a checkpoint.
- :func:`load`: a trained run's hierarchy as a batched greedy :class:`Policy`, and its metrics.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import _core, _tasks
from ._envs import HacesakEnv, HacesakVectorEnv
from ._register import register_all

STREAM_ENV_TRAIN: int = _core.STREAM_ENV_TRAIN
"""The random-stream family of the runner's training environments (the vector env's default)."""
STREAM_ENV_EVAL: int = _core.STREAM_ENV_EVAL
"""The random-stream family of the runner's evaluation episodes."""

__all__ = ["make", "make_vec", "train", "load", "tasks", "variants", "task_spec", "evaluate", "register_task", "Policy", "Run",
           "HacesakEnv", "HacesakVectorEnv", "register_all", "DeadActorWarning"]


def tasks() -> dict[str, str]:
    """The tasks by name, with their one-line descriptions."""
    return dict(_core.tasks())


def variants() -> dict[str, str]:
    """The variants (``hac-2l``, ``hac-e-sak``, ...) by name, with their descriptions."""
    return dict(_core.variants())


def task_spec(name: str, **params: Any) -> dict:
    """A task's spaces, thresholds and budgets."""
    from ._envs import _nest

    return _core.task_spec(name, _nest(params))


def make_vec(name: str, num_envs: int, seed: int | None = None, threads: int = 1, train_goals: bool = True,
             copy: bool = True, stream: int = STREAM_ENV_TRAIN, **params: Any) -> HacesakVectorEnv:
    """``num_envs`` instances of task ``name`` as a ``gymnasium.vector.VectorEnv`` (see
    :class:`HacesakVectorEnv`). ``threads > 1`` steps the MuJoCo and traffic tasks in parallel; ``params``
    are the task's settings by the keys of ``--set env.*``; bad ones raise ``ValueError`` naming the key."""
    return HacesakVectorEnv(name, num_envs, seed=seed, threads=threads, train_goals=train_goals, copy=copy,
                            stream=stream, **params)


def make(name: str, seed: int | None = None, train_goals: bool = True, **params: Any) -> HacesakEnv:
    """One instance of task ``name`` as a goal-conditioned ``gymnasium.Env`` (see :class:`HacesakEnv`)."""
    return HacesakEnv(name, seed=seed, train_goals=train_goals, **params)


def _flatten(prefix: str, d: dict, out: list) -> None:
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and not key.startswith("env"):
            _flatten(key + ".", v, out)
        else:
            out.append((key, v))


def register_task(name: str, make_env: Callable[[], Any], *, end_goal_thresholds, subgoal_low=None,
                  subgoal_high=None, max_actions: int | None = None, subgoal_indices=None, subgoal_thresholds=None,
                  terminate_on_goal: bool = True, description: str = "a task defined in Python") -> None:
    """Makes a goal-conditioned Gymnasium environment of your own a task the Rust runner trains by ``name``
    (lower-case letters, digits and ``-``), with :func:`train`, :func:`make_vec` and :func:`evaluate`.

    ``make_env()`` returns a new environment (one per parallel instance) whose observations are goal dicts
    (``observation``, ``achieved_goal``, ``desired_goal``) and whose action space is a ``Box`` with finite
    bounds. HAC's state is ``observation`` followed by ``achieved_goal``; the end goal is reached when every
    entry of ``|desired_goal - achieved_goal|`` is within ``end_goal_thresholds``. Subgoals are the state's
    entries ``subgoal_indices`` (by default the achieved goal's), bounded by ``subgoal_low``/``subgoal_high``
    (by default the ``desired_goal`` space's bounds, if finite) and tested with ``subgoal_thresholds`` (by
    default the end goal's). ``max_actions`` is the episode's step budget (by default the registered
    ``max_episode_steps``). Your environment's own ``terminated``/``truncated`` also end an episode.

    The environments step with the GIL held, on one thread. Registration holds for this process: to resume or
    evaluate a run of the task later, register it again under the same name. An exception raised by your
    environment ends that episode, stops the training at its end with a checkpoint, and is raised by
    :func:`train`."""
    if not callable(make_env):
        raise ValueError(f"make_env: {make_env!r} is not callable (a function returning a new environment)")
    probe = make_env()
    try:
        if max_actions is None:
            max_actions = getattr(getattr(probe, "spec", None), "max_episode_steps", None)
        if subgoal_indices is None and (subgoal_low is None or subgoal_high is None):
            box = probe.observation_space["desired_goal"]
            if np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high)):
                subgoal_low = box.low if subgoal_low is None else subgoal_low
                subgoal_high = box.high if subgoal_high is None else subgoal_high
    finally:
        close = getattr(probe, "close", None)
        if close is not None:
            close()
    facts = dict(end_goal_thresholds=end_goal_thresholds, subgoal_low=subgoal_low, subgoal_high=subgoal_high,
                 max_actions=max_actions, subgoal_indices=subgoal_indices, subgoal_thresholds=subgoal_thresholds,
                 terminate_on_goal=terminate_on_goal, description=description)
    _core.register_python_task(name, description)  # checks the name
    _tasks._REGISTRY[name] = (make_env, facts)
    _core.task_spec(name)  # builds it once: a bad fact raises ValueError here, naming it


def train(env: str = "point-four-rooms", variant: str = "hac-2l", seed: int = 0, out: str | os.PathLike | None = None,
          episodes: int | None = None, overrides: dict | None = None,
          progress: Callable[[int, int, float], Any] | None = None,
          resume: str | os.PathLike | None = None, task: dict | None = None) -> dict:
    """Trains ``variant`` on task ``env`` with the Rust runner, exactly as ``hacesak train --env ENV --variant
    VARIANT --seed SEED --episodes N --set K=V ...`` would (same run folder, same metrics for the same seed).

    ``overrides`` are settings by their ``--set`` keys (``{"hac.horizon": 10, "train.envs": 4}``; nested dicts
    work too). ``out`` is the new run folder (default ``runs/ENV__VARIANT__SEED__TIME``); ``resume`` continues
    an existing one instead (``episodes`` then raises its budget). ``progress(done, total, actions_per_s)``
    is called at most every 0.2 s; an exception it raises stops the run at the next episode's end, with a
    checkpoint, and is raised again. Ctrl-C does the same with ``KeyboardInterrupt``. The GIL is released while
    the run trains. Returns ``summary.json`` as a dict, with ``run_dir`` added. A run whose actor was dead at its
    last evaluation (``summary["dead_actors"]``: saturated and blind to its goal) also issues a
    :class:`DeadActorWarning` (docs/guide/troubleshooting.md).

    ``env`` may also be a function (or class) making a goal-conditioned Gymnasium environment of your own, with
    ``task`` the facts :func:`register_task` takes (``end_goal_thresholds``, ...; ``name`` optional, by default
    ``py-`` and the factory's name): it is registered, then trained."""
    if resume is not None:
        if overrides:
            raise ValueError("resume: a resumed run keeps its config.toml; give no overrides")
        run_dir, summary = _core.train([], None, os.fspath(resume), episodes, progress)
    else:
        if not isinstance(env, str):
            env = _register_from_train(env, task)
        settings: list = [("env", env), ("variant", variant), ("seed", seed)]
        _flatten("", overrides or {}, settings)
        run_dir, summary = _core.train(settings, None if out is None else os.fspath(out), None, episodes, progress)
    s = json.loads(summary)
    s["run_dir"] = run_dir
    _warn_dead_actors(s)
    return s


class DeadActorWarning(UserWarning):
    """A trained run has a level whose actor was dead at its last evaluation: nearly all its greedy action
    components at a bound, and its action blind to its goal (``saturated_i`` and ``goal_sensitivity_i`` in the
    run's ``metrics.csv``; ``hacesak inspect RUN_DIR`` shows it)."""


def _warn_dead_actors(summary: dict) -> None:
    import warnings

    dead = summary.get("dead_actors") or []
    if dead:
        levels = ", ".join(str(level) for level in dead)
        which = f"the actor of level {levels} was" if len(dead) == 1 else f"the actors of levels {levels} were"
        warnings.warn(f"{summary.get('run_dir', 'the run')}: {which} dead at the last evaluation (saturated and "
                      "blind to its goal; see docs/guide/troubleshooting.md)", DeadActorWarning, stacklevel=3)


def _register_from_train(env: Any, task: dict | None) -> str:
    import re

    if not callable(env) or (hasattr(env, "step") and hasattr(env, "reset") and not isinstance(env, type)):
        raise ValueError(f"env: {env!r}: give a task name, or a function (or class) that makes a new environment "
                         "(one per parallel instance), with task={...} facts")
    if not task:
        raise ValueError("task: the facts HAC needs for an environment of your own are missing "
                         "(at least end_goal_thresholds and max_actions; see hacesak.register_task)")
    facts = dict(task)
    default = "py-" + re.sub(r"[^a-z0-9-]+", "-", getattr(env, "__name__", "task").lower()).strip("-")
    name = facts.pop("name", default)
    register_task(name, env, **facts)
    return name


class Policy:
    """A trained hierarchy acting greedily (HAC's evaluation) for environments the caller steps.

    :meth:`act` takes a goal-dictionary observation, batched (``(n, dim)`` arrays, as a vector env returns) or
    single, and returns primitive actions of the same batching. The policy keeps each environment's subgoals
    between calls; pass ``episode_start`` (a boolean per environment) where an episode starts, or call
    :meth:`reset`. A policy belongs to the thread that loaded it."""

    def __init__(self, run_dir: str | os.PathLike):
        self._p = _core.Policy(os.fspath(run_dir))
        self.run_dir = Path(run_dir)
        self.env = self._p.env

    def reset(self) -> None:
        """Forgets every environment's episode."""
        self._p.reset()

    def act(self, obs: dict, episode_start=None) -> np.ndarray:
        s = np.asarray(obs["observation"], np.float32)
        g = np.asarray(obs["desired_goal"], np.float32)
        single = s.ndim == 1
        if single:
            s, g = s[None, :], g[None, :]
        starts = None if episode_start is None else [bool(x) for x in np.atleast_1d(episode_start)]
        a = np.asarray(self._p.act(np.ascontiguousarray(s), np.ascontiguousarray(g), starts), np.float32)
        a = a.reshape(s.shape[0], -1)
        return a[0] if single else a

    @property
    def config(self) -> str:
        """The run's ``config.toml``."""
        return self._p.config


class Run:
    """A run folder: its summary, its metrics, its policy."""

    def __init__(self, run_dir: str | os.PathLike):
        self.dir = Path(run_dir)
        if not (self.dir / "config.toml").is_file():
            raise ValueError(f"{self.dir}: not a run folder (it has no config.toml)")

    def summary(self) -> dict:
        """``summary.json``."""
        return json.loads((self.dir / "summary.json").read_text())

    def metrics(self) -> dict[str, np.ndarray]:
        """``metrics.csv`` by column (one row per evaluation)."""
        with open(self.dir / "metrics.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        cols = rows[0].keys() if rows else []
        return {c: np.array([float(r[c]) if r[c] != "" else np.nan for r in rows]) for c in cols}

    def policy(self) -> Policy:
        """The hierarchy of the last checkpoint."""
        return Policy(self.dir)


def evaluate(run_dir: str | os.PathLike, episodes: int | None = None) -> dict[str, float]:
    """HAC's greedy evaluation of a run's last checkpoint, made from Python: the run's policy over
    :func:`make_vec` environments on the runner's evaluation streams (test goals), ``train.eval_envs`` at a
    time, each starting its next episode until ``episodes`` (default ``train.eval_episodes``) have started, as
    the runner assigns them. It is the runner's own evaluation, episode for episode: for the default count, the
    last row of ``metrics.csv``. Returns ``success_hac`` (the share of episodes that reached the end goal),
    ``mean_return`` (HAC's reward summed) and ``episodes``."""
    policy = Policy(run_dir)
    cfg = _toml_table(policy.config)
    total = int(episodes if episodes is not None else cfg["train"]["eval_episodes"])
    if total < 1:
        raise ValueError(f"episodes: {total}, expected at least 1")
    m = max(1, min(int(cfg["train"]["eval_envs"]), total))
    env = make_vec(policy.env, m, seed=int(cfg["seed"]), train_goals=False, stream=STREAM_ENV_EVAL,
                   **_env_params(cfg))
    obs, _ = env.reset()
    started = m
    active = np.ones(m, np.bool_)  # still counted: its episode is one of the first `total`
    resetting = np.zeros(m, np.bool_)  # its next step is Gymnasium's autoreset step
    starts = np.ones(m, np.bool_)
    success = np.zeros(m, np.bool_)
    ret = np.zeros(m, np.float64)
    results: list[tuple[bool, float]] = []
    while len(results) < total:
        a = policy.act(obs, episode_start=starts)
        was_resetting = resetting.copy()
        obs, r, term, trunc, info = env.step(a)
        starts = was_resetting & active
        resetting[:] = False
        live = active & ~was_resetting
        success |= info["is_success"] & live
        ret += np.where(live, r, 0.0)
        for e in np.flatnonzero((term | trunc) & live):
            results.append((bool(success[e]), float(ret[e])))
            success[e], ret[e] = False, 0.0
            resetting[e] = True
            if started < total:
                started += 1
            else:
                active[e] = False
    ok = [s for s, _ in results]
    return {"success_hac": float(np.mean(ok)), "mean_return": float(np.mean([r for _, r in results])),
            "episodes": len(results)}


def _toml_table(text: str) -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    return tomllib.loads(text)


def _env_params(cfg: dict) -> dict:
    env = cfg.get("env")
    if not isinstance(env, dict):
        return {}
    return {k: v for k, v in env.items() if k != "name" and v != ""}


def load(run_dir: str | os.PathLike) -> Policy:
    """The greedy :class:`Policy` of a run folder's last checkpoint (read-only; a run in training loads)."""
    return Policy(run_dir)


register_all()
