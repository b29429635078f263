"""Training from Python: the same run as the command line's, the policy of a run, errors, interruption."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

import hacesak

from conftest import metrics_without_wall

SMALL = {"hac.horizon": 8, "train.eval_every": 10, "train.eval_episodes": 6, "train.eval_envs": 6,
         "hac.updates_per_episode": 20}


def test_training_from_python_equals_the_command_line(tmp_path, cli):
    seen = []
    s = hacesak.train(env="point-four-rooms", variant="hac-2l", seed=3, episodes=30, out=tmp_path / "py",
                      overrides=SMALL, progress=lambda done, total, aps: seen.append((done, total)))
    assert s["finished"] and s["train_episodes"] == 30 and s["run_dir"].endswith("py")
    assert seen and seen[-1] == (30, 30)
    sets = [a for k, v in SMALL.items() for a in ("--set", f"{k}={v}")]
    subprocess.run([cli, "train", "--env", "point-four-rooms", "--variant", "hac-2l", "--seed", "3", "--episodes",
                    "30", "--out", tmp_path / "cli", *sets], check=True, capture_output=True)
    assert metrics_without_wall(tmp_path / "py" / "metrics.csv") == metrics_without_wall(tmp_path / "cli" / "metrics.csv")
    run = hacesak.Run(tmp_path / "py")
    m = run.metrics()
    assert m["train_episodes"][-1] == 30 and len(m["success_hac"]) == len(m["train_episodes"]) == 4


def test_the_policy_reproduces_the_runs_last_evaluation(tmp_path):
    # 120 episodes: some evaluation episodes reach their goal and some do not (seed 1: 3 of 6), so the
    # comparison covers both endings, not only a policy that never arrives.
    s = hacesak.train(env="point-four-rooms", variant="hac-2l", seed=1, episodes=120, out=tmp_path / "r",
                      overrides=SMALL)
    last = hacesak.Run(tmp_path / "r").metrics()
    ev = hacesak.evaluate(tmp_path / "r")
    assert ev["episodes"] == 6 and 0 < ev["success_hac"] < 1
    assert ev["success_hac"] == pytest.approx(last["success_hac"][-1], abs=1e-9)
    assert ev["mean_return"] == pytest.approx(last["mean_return"][-1], abs=1e-3)
    assert s["final_success_hac"] == pytest.approx(ev["success_hac"], abs=1e-9)
    # Batched and single observations.
    p = hacesak.load(tmp_path / "r")
    env = hacesak.make_vec("point-four-rooms", 3, seed=0)
    obs, _ = env.reset()
    a = p.act(obs, episode_start=np.ones(3, bool))
    assert a.shape == (3, 2) and env.single_action_space.contains(a[0])
    one = hacesak.make("point-four-rooms", seed=0)
    o, _ = one.reset()
    p.reset()
    assert p.act(o).shape == (2,)


def test_resume_from_python_continues_to_the_same_metrics(tmp_path):
    class Stop(Exception):
        pass

    def stop_at_20(done, total, aps):
        if done >= 20:
            raise Stop()

    over = dict(SMALL, **{"train.checkpoint_every": 5})
    with pytest.raises(Stop):
        hacesak.train(env="pendulum", seed=2, episodes=40, out=tmp_path / "cut", overrides=over, progress=stop_at_20)
    summary = hacesak.Run(tmp_path / "cut").summary()
    assert 20 <= summary["train_episodes"] < 40 and not summary["finished"]
    s = hacesak.train(resume=tmp_path / "cut")
    assert s["finished"]
    ref = hacesak.train(env="pendulum", seed=2, episodes=40, out=tmp_path / "ref", overrides=over)
    assert ref["finished"]
    assert metrics_without_wall(tmp_path / "cut" / "metrics.csv") == metrics_without_wall(tmp_path / "ref" / "metrics.csv")


def test_numpy_scalars_are_settings(tmp_path):
    import numpy as np

    s = hacesak.train(env="pendulum", episodes=2, out=tmp_path / "n",
                      overrides={"hac.horizon": np.int64(7), "hac.lr_actor": np.float32(1e-3),
                                 "train.eval_every": 2, "train.eval_episodes": 2, "train.eval_envs": 2})
    assert s["finished"]
    assert "horizon = 7" in (tmp_path / "n" / "config.toml").read_text()


def test_training_errors_are_python_exceptions(tmp_path):
    with pytest.raises(ValueError, match="unknown variant"):
        hacesak.train(variant="nope", out=tmp_path / "a")
    with pytest.raises(ValueError, match="hac.nope"):
        hacesak.train(overrides={"hac.nope": 1}, out=tmp_path / "b")
    with pytest.raises(ValueError, match="train.episodes"):
        hacesak.train(episodes=10**12, out=tmp_path / "c")
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "keep.txt").write_text("mine")
    with pytest.raises(RuntimeError, match="not empty"):
        hacesak.train(episodes=2, out=tmp_path / "d")
    assert (tmp_path / "d" / "keep.txt").read_text() == "mine"
    with pytest.raises(RuntimeError, match="no such run folder"):
        hacesak.load(tmp_path / "missing")
    (tmp_path / "e").mkdir()
    (tmp_path / "e" / "config.toml").write_text("this is = not [toml")
    with pytest.raises((ValueError, RuntimeError)):
        hacesak.load(tmp_path / "e")


def test_ctrl_c_stops_training_with_a_checkpoint_and_it_resumes(tmp_path):
    import os
    import signal
    import threading

    over = dict(SMALL, **{"train.checkpoint_every": 5})
    started = threading.Event()

    def progress(done, total, aps):
        if done >= 5:
            started.set()

    def interrupt():
        started.wait(120)
        os.kill(os.getpid(), signal.SIGINT)

    # Python's own Ctrl-C handler, also where the suite was started in the background (a shell's background
    # job inherits SIGINT ignored, and Python then installs no handler).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    t = threading.Thread(target=interrupt)
    t.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            hacesak.train(env="pendulum", seed=4, episodes=400, out=tmp_path / "c", overrides=over, progress=progress)
    finally:
        t.join()
        signal.signal(signal.SIGINT, previous)
    s = hacesak.Run(tmp_path / "c").summary()
    assert 5 <= s["train_episodes"] < 400 and not s["finished"]
    assert (tmp_path / "c" / "checkpoint.bin").exists()
    assert hacesak.train(resume=tmp_path / "c", episodes=s["train_episodes"] + 5)["finished"]


def test_a_dead_actor_is_a_warning(tmp_path):
    # Actors learning at rate 1 saturate within their first updates (the command line's test of the same).
    with pytest.warns(hacesak.DeadActorWarning, match=r"dead: the actors? of levels? 0\b.* dead at the last") as w:
        s = hacesak.train(env="point-four-rooms", seed=1, episodes=10, out=tmp_path / "dead",
                          overrides={**SMALL, "hac.lr_actor": 1.0})
    assert s["dead_actors"][:1] == [0] and len(w) == 1
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", hacesak.DeadActorWarning)
        s = hacesak.train(env="point-four-rooms", seed=1, episodes=10, out=tmp_path / "live", overrides=SMALL)
    assert s["dead_actors"] == []
