"""hacesak's HAC against Stable-Baselines3's SAC + HER on the same environment, side by side on one machine:
greedy success against environment steps and wall-clock, per seed.

usage: python sb3_vs_hac.py [--task point-four-rooms] [--seeds 0 1 2] [--sb3-steps 60000] [--out DIR]

- HAC: `hacesak.train(env=TASK, variant="hac-2l", seed=S)` with the task's preset (point-four-rooms: 300
  episodes, an evaluation of 100 test-goal episodes every 25); its curve is `metrics.csv`'s (env_steps,
  success_hac, wall_s).
- SAC + HER: SB3's defaults for SAC (networks 256x256, lr 3e-4, batch 256, gamma 0.99, buffer 1e6) with
  `HerReplayBuffer` (4 future goals), on `hacesak.make(TASK)` as it is; every `--eval-every` steps its
  deterministic policy plays 100 test-goal episodes (`make_vec(..., train_goals=False)`, the runner's evaluation
  streams), success = the end goal reached at some step, as HAC's `success_hac`. Its evaluation time is not
  counted in its wall-clock, as HAC's is not.
Both learn on one thread (torch.set_num_threads(1); the runner's default of one core). Writes OUT/curves.csv
(algo, seed, env_steps, success, wall_s) and prints a summary table.
"""

from __future__ import annotations

import argparse
import csv
import os
import time
from pathlib import Path

import numpy as np

import hacesak


def eval_sb3(model, task, seed, episodes=100):
    env = hacesak.make_vec(task, episodes, seed=seed, train_goals=False, stream=hacesak.STREAM_ENV_EVAL)
    obs, _ = env.reset()
    done = np.zeros(episodes, bool)
    success = np.zeros(episodes, bool)
    while not done.all():
        a, _ = model.predict(obs, deterministic=True)
        obs, r, term, trunc, info = env.step(a.astype(np.float32))
        success |= info["is_success"] & ~done
        done |= term | trunc
    return float(success.mean())


def run_sb3(task, seed, steps, eval_every, rows):
    import torch
    from stable_baselines3 import SAC, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    env = hacesak.make(task, seed=seed)

    class Evaluate(BaseCallback):
        def __init__(self):
            super().__init__()
            self.train_wall = 0.0
            self.mark = time.perf_counter()

        def _on_step(self):
            if self.num_timesteps % eval_every == 0:
                self.train_wall += time.perf_counter() - self.mark
                s = eval_sb3(self.model, task, seed)
                rows.append(("sac-her", seed, self.num_timesteps, s, self.train_wall))
                print(f"sac-her seed {seed}: {self.num_timesteps} steps, success {s:.2f}, {self.train_wall:.0f} s",
                      flush=True)
                self.mark = time.perf_counter()
            return True

    model = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
                learning_starts=1000, seed=seed, device="cpu", verbose=0)
    rows.append(("sac-her", seed, 0, eval_sb3(model, task, seed), 0.0))
    model.learn(total_timesteps=steps, callback=Evaluate())


def run_hac(task, seed, out, rows):
    d = out / f"hac-{task}-{seed}"
    if not (d / "summary.json").exists() or not hacesak.Run(d).summary().get("finished"):
        if d.exists():
            hacesak.train(resume=d)
        else:
            hacesak.train(env=task, variant="hac-2l", seed=seed, out=d)
    m = hacesak.Run(d).metrics()
    for steps, s, w in zip(m["env_steps"], m["success_hac"], m["wall_s"]):
        rows.append(("hacesak-hac-2l", seed, int(steps), float(s), float(w)))


def first_reaching(rows, algo, seed, bar):
    for a, s, steps, succ, wall in rows:
        if a == algo and s == seed and succ >= bar:
            return steps, wall
    return None, None


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--task", default="point-four-rooms")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--sb3-steps", type=int, default=60000)
    p.add_argument("--eval-every", type=int, default=5000)
    p.add_argument("--out", default="runs/sb3-vs-hac")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("RAYON_NUM_THREADS", "1")
    rows: list = []
    for seed in a.seeds:
        run_hac(a.task, seed, out, rows)
        run_sb3(a.task, seed, a.sb3_steps, a.eval_every, rows)
        with open(out / "curves.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["algo", "seed", "env_steps", "success", "wall_s"])
            w.writerows(rows)
    print(f"\n{a.task}: final greedy success; env steps and wall-clock s to a success of 0.7 (- : not reached)")
    print(f"{'':16} {'seed':>4} {'final':>6} {'steps':>8} {'steps to 0.7':>12} {'s to 0.7':>9} {'train s':>8}")
    for algo in ["hacesak-hac-2l", "sac-her"]:
        for seed in a.seeds:
            mine = [r for r in rows if r[0] == algo and r[1] == seed]
            st, wl = first_reaching(rows, algo, seed, 0.7)
            last = mine[-1]
            print(f"{algo:16} {seed:4d} {last[3]:6.2f} {last[2]:8d} {st if st is not None else '-':>12} "
                  f"{f'{wl:.0f}' if wl is not None else '-':>9} {last[4]:8.0f}")


if __name__ == "__main__":
    main()
