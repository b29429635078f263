"""Stable-Baselines3's HER on hacesak's environments as they are, without a wrapper of ours.

Needs stable-baselines3 (and PyTorch): `scripts/ci/test-sb3.sh` installs them in their own venv and sets
HACESAK_REQUIRE_SB3=1, which turns a missing SB3 into a failure instead of a skip.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import hacesak

if os.environ.get("HACESAK_REQUIRE_SB3") == "1":
    import stable_baselines3 as sb3  # noqa: F401 - must be importable
else:
    sb3 = pytest.importorskip("stable_baselines3")


@pytest.mark.parametrize("algo", ["SAC", "DDPG"])
def test_her_trains_a_few_thousand_steps_on_point_four_rooms(algo):
    import stable_baselines3
    from stable_baselines3 import HerReplayBuffer

    env = hacesak.make("point-four-rooms", seed=0)
    cls = getattr(stable_baselines3, algo)
    model = cls("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
                learning_starts=300, batch_size=64, policy_kwargs=dict(net_arch=[64, 64]), seed=0, device="cpu",
                verbose=0)
    model.learn(total_timesteps=2500)
    assert model.num_timesteps == 2500
    buf = model.replay_buffer
    assert buf.size() * buf.n_envs >= 2500 - 1
    # Relabelled goals get their rewards from the environment's own compute_reward: HAC's 0 / -1.
    batch = buf.sample(256)
    rewards = batch.rewards.numpy().ravel()
    assert set(np.unique(rewards)) <= {0.0, -1.0}
    relabelled = env.compute_reward(batch.next_observations["achieved_goal"].numpy(),
                                    batch.next_observations["desired_goal"].numpy(), None)
    np.testing.assert_array_equal(rewards, relabelled)
    assert (rewards == 0.0).any(), "future-goal relabelling makes some goals reached"
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))
