"""The environments: Gymnasium's checker, vector semantics, seeding against the Rust env, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hacesak
from hacesak import _core

ALL = list(hacesak.tasks())


def test_every_built_in_task_is_listed_and_registered():
    assert set(ALL) >= {"pendulum", "point-four-rooms", "ur5-reacher", "ant-reacher", "ant-four-rooms", "ring",
                        "highway"}
    for name in ALL:
        assert f"hacesak/{name}-v0" in gym.registry


@pytest.mark.parametrize("name", ALL)
def test_gymnasium_env_checker_passes(name):
    env = hacesak.make(name, seed=0)
    check_env(env, skip_render_check=True)
    # Through Gymnasium's registry too (with its wrappers, the passive checker included).
    env = gym.make(f"hacesak/{name}-v0")
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    obs, r, term, trunc, info = env.step(env.action_space.sample())
    assert r in (0.0, -1.0) and "is_success" in info


@pytest.mark.parametrize("name", ["pendulum", "point-four-rooms", "ur5-reacher", "ring"])
def test_vector_env_spaces_dtypes_and_reward(name):
    n = 3
    env = hacesak.make_vec(name, n, seed=1)
    spec = hacesak.task_spec(name)
    obs, info = env.reset()
    assert info == {}
    assert env.observation_space.contains(obs)
    assert obs["observation"].shape == (n, spec["state_dim"]) and obs["observation"].dtype == np.float32
    assert obs["desired_goal"].shape == (n, spec["end_goal_dim"]) and obs["achieved_goal"].dtype == np.float32
    for _ in range(5):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert r.dtype == np.float32 and r.shape == (n,) and term.dtype == np.bool_ and trunc.dtype == np.bool_
        # HAC's reward, vectorised, from the goals alone.
        np.testing.assert_array_equal(env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info), r)
        np.testing.assert_array_equal(info["is_success"], r == 0.0)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_next_step_autoreset():
    # Pendulum episodes run their whole budget: every instance truncates at the same step.
    env = hacesak.make_vec("pendulum", 2, seed=5)
    budget = hacesak.task_spec("pendulum")["max_actions"]
    obs, _ = env.reset()
    first_goal = obs["desired_goal"].copy()
    a = np.zeros((2, 1), np.float32)
    for t in range(budget):
        obs, r, term, trunc, info = env.step(a)
        assert trunc.all() == (t == budget - 1) and not term.any()
    assert info["_task_success"].all() and info["task_return"].shape == (2,)
    # The next step resets: reward 0, no end flags, a new episode's goal; the action is ignored.
    obs, r, term, trunc, info = env.step(np.full((2, 1), 1e6, np.float32))
    assert (r == 0).all() and not term.any() and not trunc.any()
    assert not np.array_equal(obs["desired_goal"], first_goal)
    obs, r, term, trunc, info = env.step(a)
    assert not trunc.any()


@pytest.mark.parametrize("name", ["pendulum", "point-four-rooms", "ur5-reacher"])
def test_same_seed_same_states_as_the_rust_batch_env(name):
    n, steps, seed = 4, 30, 42
    spec = hacesak.task_spec(name)
    rng = np.random.default_rng(0)
    lo, hi = np.array(spec["action_low"]), np.array(spec["action_high"])
    # Some actions beyond the bounds: both sides clip them.
    actions = (rng.uniform(lo * 1.5, hi * 1.5, size=(steps, n, spec["action_dim"]))).astype(np.float32)
    ref = _core.reference_states(name, n, seed, np.ascontiguousarray(actions.reshape(steps * n, -1)))
    env = hacesak.make_vec(name, n, seed=seed)
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs["observation"].ravel(), np.array(ref[0], np.float32))
    for t in range(steps):
        obs, *_ = env.step(actions[t])
        np.testing.assert_array_equal(obs["observation"].ravel(), np.array(ref[t + 1], np.float32))
    # And reset(seed=...) starts the same episodes again.
    obs, _ = env.reset(seed=seed)
    np.testing.assert_array_equal(obs["observation"].ravel(), np.array(ref[0], np.float32))
    other = hacesak.make_vec(name, n, seed=seed + 1).reset()[0]
    assert not np.array_equal(other["desired_goal"], obs["desired_goal"])


def test_copy_false_returns_the_preallocated_arrays():
    env = hacesak.make_vec("point-four-rooms", 2, seed=0, copy=False)
    a, _ = env.reset()
    b, *_ = env.step(env.action_space.sample())
    assert a["observation"] is b["observation"]


def test_traffic_parameters_by_their_set_keys():
    env = hacesak.make_vec("ring", 1, seed=0, **{"ring.horizon": 300})
    assert env.spec_dict["max_actions"] == 300
    env = hacesak.make("ring", seed=0, ring={"horizon": 250})
    assert env.spec_dict["max_actions"] == 250


def test_gymnasium_make_vec_uses_the_rust_vector_env():
    env = gym.make_vec("hacesak/point-four-rooms-v0", num_envs=5, vectorization_mode="vector_entry_point", seed=2)
    assert isinstance(env.unwrapped, hacesak.HacesakVectorEnv) and env.num_envs == 5
    obs, _ = env.reset()
    assert obs["observation"].shape == (5, 2)


def test_bad_input_raises_value_error_naming_what():
    with pytest.raises(ValueError, match="unknown task `nope`"):
        hacesak.make("nope")
    with pytest.raises(ValueError, match="env.ring.nope"):
        hacesak.make_vec("ring", 1, **{"ring.nope": 3})
    with pytest.raises(ValueError, match="env.model"):
        hacesak.make("pendulum", model="x.xml")
    with pytest.raises(ValueError, match="num_envs"):
        hacesak.make_vec("pendulum", 0)
    with pytest.raises(ValueError, match="num_envs"):
        hacesak.make_vec("pendulum", 10**9)
    env = hacesak.make_vec("point-four-rooms", 2, seed=0)
    env.reset()
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 2), np.float32))
    with pytest.raises(ValueError, match="NaN|nan"):
        env.step(np.full((2, 2), np.nan, np.float32))
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    single = hacesak.make("point-four-rooms", seed=0)
    single.reset()
    with pytest.raises(ValueError, match="shape"):
        single.step(np.zeros(5, np.float32))
    # After the errors the environments still step.
    single.step(single.action_space.sample())
    env.step(env.action_space.sample())
