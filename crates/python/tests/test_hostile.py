"""Misuse of the environments and of train() (issue 30): each raises a clear Python exception saying what to
do, as Gymnasium does, instead of an AttributeError, a bare OverflowError, zeros, or the command line's words.
Every check here failed before its fix."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hacesak


def test_a_closed_vector_env_refuses_to_step_or_reset():
    env = hacesak.make_vec("point-four-rooms", 2, seed=0)
    env.reset()
    env.close()
    # Was AttributeError: 'NoneType' object has no attribute 'step'.
    with pytest.raises(RuntimeError, match="closed.*make_vec"):
        env.step(np.zeros((2, 2), np.float32))
    with pytest.raises(gym.error.ClosedEnvironmentError, match="closed"):
        env.reset()
    env.close()  # closing twice is fine


def test_a_closed_single_env_refuses_to_step_or_reset():
    env = hacesak.make("point-four-rooms", seed=0)
    env.reset()
    env.close()
    # Kept stepping.
    with pytest.raises(RuntimeError, match="closed.*hacesak.make"):
        env.step(env.action_space.sample())
    with pytest.raises(gym.error.ClosedEnvironmentError):
        env.reset()


def test_stepping_before_reset_is_refused():
    # Returned zeros as if it were a state.
    single = hacesak.make("point-four-rooms", seed=0)
    with pytest.raises(RuntimeError, match="reset"):
        single.step(single.action_space.sample())
    vec = hacesak.make_vec("point-four-rooms", 2, seed=0)
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        vec.step(np.zeros((2, 2), np.float32))
    # After a reset both step.
    single.reset()
    single.step(single.action_space.sample())
    vec.reset()
    vec.step(np.zeros((2, 2), np.float32))


def test_negative_or_huge_counts_and_seeds_are_value_errors_naming_them():
    # Were bare OverflowErrors.
    for kwargs, what in [
        (dict(num_envs=-1), "num_envs"),
        (dict(num_envs=2**70), "num_envs"),
        (dict(num_envs=2, threads=-1), "threads"),
        (dict(num_envs=2, seed=-1), "seed"),
        (dict(num_envs=2, seed=2**64), "seed"),
    ]:
        with pytest.raises(ValueError, match=what):
            hacesak.make_vec("pendulum", **kwargs)
    with pytest.raises(ValueError, match="num_envs"):
        hacesak.make_vec("pendulum", 2.5)
    with pytest.raises(ValueError, match="seed"):
        hacesak.make("pendulum", seed=-1)
    with pytest.raises(ValueError, match="seed"):
        hacesak.make("pendulum", seed=0).reset(seed=-1)


def test_training_into_an_existing_folder_says_resume_in_python_words(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(RuntimeError, match="not empty") as e:
        hacesak.train("pendulum", out=out, episodes=1)
    # Was "use --resume".
    assert "resume=" in str(e.value) and "--resume" not in str(e.value), str(e.value)
    assert (out / "notes.txt").read_text() == "mine"
