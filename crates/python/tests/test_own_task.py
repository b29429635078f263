"""A task defined in Python, trained by the Rust runner end to end."""

from __future__ import annotations

import subprocess

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import hacesak


class Dot(gym.Env):
    """A point in the square [-1, 1]^2 moved by its action (at most 0.1 per axis); goals anywhere in it."""

    def __init__(self, fail_after=None):
        box = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Dict({"observation": box, "achieved_goal": box, "desired_goal": box})
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.fail_after = fail_after
        self.steps = 0

    def _obs(self):
        return {"observation": self.p.copy(), "achieved_goal": self.p.copy(), "desired_goal": self.g.copy()}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.p = np.zeros(2, np.float32)
        self.g = self.np_random.uniform(-0.8, 0.8, 2).astype(np.float32)
        return self._obs(), {}

    def step(self, a):
        self.steps += 1
        if self.fail_after is not None and self.steps > self.fail_after:
            raise RuntimeError("the dot fell off the table")
        self.p = np.clip(self.p + 0.1 * np.asarray(a, np.float32), -1, 1).astype(np.float32)
        reached = bool(np.all(np.abs(self.p - self.g) <= 0.1))
        return self._obs(), 0.0 if reached else -1.0, False, False, {}


SETTINGS = {"hac.horizon": 5, "train.eval_every": 20, "train.eval_episodes": 20, "train.eval_envs": 4,
            "hac.updates_per_episode": 20, "train.checkpoint_every": 10}


def test_a_python_task_trains_and_its_run_folder_works_with_report(tmp_path, cli):
    hacesak.register_task("dot", Dot, end_goal_thresholds=[0.1, 0.1], max_actions=25)
    spec = hacesak.task_spec("dot")
    assert spec["state_dim"] == 4 and spec["subgoal_low"] == [-1.0, -1.0] and spec["max_actions"] == 25
    s = hacesak.train(env="dot", variant="hac-2l", seed=0, episodes=120, out=tmp_path / "sweep" / "dot__hac-2l__0",
                      overrides=SETTINGS)
    assert s["finished"]
    m = hacesak.Run(tmp_path / "sweep" / "dot__hac-2l__0").metrics()
    assert m["success_hac"][-1] >= 0.6, m["success_hac"]
    # (Seed 0 measured: 0.05 at 40 episodes, 0.70 at 60, 0.95 at 120.) The same evaluation from Python,
    # through the task's own Python environments.
    ev = hacesak.evaluate(tmp_path / "sweep" / "dot__hac-2l__0")
    assert ev["success_hac"] == pytest.approx(m["success_hac"][-1])
    out = subprocess.run([cli, "report", tmp_path / "sweep"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "sweep" / "report" / "report.md").read_text().count("dot") > 0


def test_an_exception_in_a_python_env_stops_the_run_with_a_checkpoint(tmp_path):
    hacesak.register_task("dot-fails", lambda: Dot(fail_after=300), end_goal_thresholds=[0.1, 0.1], max_actions=25)
    with pytest.raises(RuntimeError, match="fell off the table"):
        hacesak.train(env="dot-fails", seed=1, episodes=100, out=tmp_path / "f", overrides=SETTINGS)
    s = hacesak.Run(tmp_path / "f").summary()
    assert 0 < s["train_episodes"] < 100 and not s["finished"]
    assert (tmp_path / "f" / "checkpoint.bin").exists()
    # Fixed (registered again under the same name), it resumes from there.
    hacesak.register_task("dot-fails", Dot, end_goal_thresholds=[0.1, 0.1], max_actions=25)
    assert hacesak.train(resume=tmp_path / "f")["finished"]


def test_train_takes_an_environment_factory_and_its_facts(tmp_path):
    s = hacesak.train(env=Dot, task={"end_goal_thresholds": [0.1, 0.1], "max_actions": 25}, seed=2, episodes=4,
                      out=tmp_path / "d", overrides=SETTINGS)
    assert s["finished"] and "env = \"py-dot\"" in (tmp_path / "d" / "config.toml").read_text()
    with pytest.raises(ValueError, match="function"):
        hacesak.train(env=Dot(), task={"end_goal_thresholds": [0.1, 0.1], "max_actions": 25}, out=tmp_path / "e")
    with pytest.raises(ValueError, match="facts"):
        hacesak.train(env=Dot, out=tmp_path / "f")


def test_an_exception_in_a_python_env_stepped_from_python_is_raised():
    hacesak.register_task("dot-fails-soon", lambda: Dot(fail_after=3), end_goal_thresholds=[0.1, 0.1],
                          max_actions=25)
    env = hacesak.make_vec("dot-fails-soon", 2, seed=0)
    env.reset()
    with pytest.raises(RuntimeError, match="fell off the table"):
        for _ in range(10):
            env.step(np.zeros((2, 2), np.float32))


def test_an_exception_is_raised_by_the_vector_env_whose_environment_raised_it_and_no_other(tmp_path):
    hacesak.register_task("dot-fails-at-once", lambda: Dot(fail_after=0), end_goal_thresholds=[0.1, 0.1],
                          max_actions=25)
    hacesak.register_task("dot-sound", Dot, end_goal_thresholds=[0.1, 0.1], max_actions=25)
    bad, good = hacesak.make_vec("dot-fails-at-once", 2, seed=0), hacesak.make_vec("dot-sound", 2, seed=0)
    bad.reset()
    good.reset()
    zeros = np.zeros((2, 2), np.float32)
    # The failing vector env is stepped while a training of another task runs (from its progress callback):
    # its step raises its own exception, and the training neither takes it nor stops.
    raised = []

    def progress(done, total, rate):
        if not raised:
            try:
                bad.step(zeros)
                raised.append("nothing")
            except RuntimeError as e:
                raised.append(str(e))

    s = hacesak.train(env="dot-sound", seed=0, episodes=5, out=tmp_path / "g", overrides=SETTINGS, progress=progress)
    assert s["finished"] and raised and "fell off the table" in raised[0], raised
    # A training of the failing task raises its exception; the other vector env steps on, before and after.
    good.step(zeros)
    with pytest.raises(RuntimeError, match="fell off the table"):
        hacesak.train(env="dot-fails-at-once", seed=0, episodes=5, out=tmp_path / "f", overrides=SETTINGS)
    for _ in range(30):
        good.step(zeros)


def test_bad_python_tasks_are_refused_naming_the_fact():
    with pytest.raises(ValueError, match="not callable"):
        hacesak.register_task("dot-x", 3, end_goal_thresholds=[0.1, 0.1], max_actions=5)
    with pytest.raises(ValueError, match="end_goal_thresholds"):
        hacesak.register_task("dot-y", Dot, end_goal_thresholds=[0.1], max_actions=5)
    with pytest.raises(ValueError, match="max_actions"):
        hacesak.register_task("dot-z", Dot, end_goal_thresholds=[0.1, 0.1])
    with pytest.raises(ValueError, match="lower-case"):
        hacesak.register_task("Dot Task", Dot, end_goal_thresholds=[0.1, 0.1], max_actions=5)
