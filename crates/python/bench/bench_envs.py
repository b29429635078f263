"""Steps per second from Python: hacesak's vector env against Gymnasium's MuJoCo Ant and EnvPool's, side by side
in one run on one machine, and the Python layer's cost over the same steps run in Rust alone.

usage: python bench_envs.py [--n 16] [--steps 2000] [--json OUT.json]

Each figure is the best of several timed rounds (after a warm-up), so a neighbour's burst does not count. Rates
are given per environment step and per simulated second: hacesak's Ant Reacher advances 0.3 s per step (15
RK4 steps of 0.02 s, HAC's model), Gymnasium's Ant-v5 0.05 s (5 RK4 steps of 0.01 s) and EnvPool's Ant-v4 the
same as Gymnasium's. A library that is not installed is reported as such and skipped.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def best_of(f, rounds=3):
    f()  # warm-up
    return min(f() for _ in range(rounds))


def loop(env, batches, steps):
    """Seconds for `steps` vector steps of `env`, cycling through the action `batches`."""
    t = time.perf_counter()
    for k in range(steps):
        env.step(batches[k % len(batches)])
    return time.perf_counter() - t


def bench_hacesak(n, steps, threads, rounds=5):
    import hacesak

    env = hacesak.make_vec("ant-reacher", n, seed=0, threads=threads)
    raw = hacesak.make_vec("ant-reacher", n, seed=0, threads=threads, copy=False)
    env.reset()
    raw.reset()
    env.action_space.seed(0)
    acts = [env.action_space.sample().astype(np.float32) for _ in range(16)]
    fixed = np.ascontiguousarray(acts[0])

    # Interleaved rounds, the best of each kind: the Python layer's cost is measured against the same steps
    # (one fixed action batch) in Rust alone, moments apart.
    py, py_raw, py_fixed, rust = [], [], [], []
    loop(env, acts, steps)
    for _ in range(rounds):
        py.append(loop(env, acts, steps))
        py_raw.append(loop(raw, acts, steps))
        py_fixed.append(loop(env, [fixed], steps))
        rust.append(env._core.bench_rust(fixed, steps))
    return {
        "steps_per_s": n * steps / min(py),
        "steps_per_s_nocopy": n * steps / min(py_raw),
        "rust_steps_per_s": n * steps / min(rust),
        "python_overhead": min(py_fixed) / min(rust) - 1.0,
        "threads": env._core.threads,
        "sim_s_per_step": 0.3,
    }


def bench_gymnasium(n, steps, mode):
    try:
        import gymnasium as gym

        env = gym.make_vec("Ant-v5", num_envs=n, vectorization_mode=mode)
    except Exception as e:  # noqa: BLE001 - reported, not hidden
        return {"error": f"{type(e).__name__}: {e}"}
    env.reset(seed=0)
    acts = [env.action_space.sample() for _ in range(16)]
    dt = best_of(lambda: loop(env, acts, steps))
    env.close()
    return {"steps_per_s": n * steps / dt, "sim_s_per_step": 0.05, "mode": mode}


def bench_envpool(n, steps, threads):
    try:
        import envpool

        env = envpool.make_gymnasium("Ant-v4", num_envs=n, num_threads=threads, seed=0)
    except Exception as e:  # noqa: BLE001
        return {"error": f"{type(e).__name__}: {e}"}
    env.reset()
    rng = np.random.default_rng(0)
    acts = [rng.uniform(-1, 1, size=(n, 8)).astype(np.float32) for _ in range(16)]
    dt = best_of(lambda: loop(env, acts, steps))
    return {"steps_per_s": n * steps / dt, "sim_s_per_step": 0.05, "threads": threads}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=16)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--json")
    a = p.parse_args()
    cores = len(os.sched_getaffinity(0))
    res = {"n": a.n, "steps": a.steps, "cores": cores}
    for t in sorted({1, cores}):
        res[f"hacesak_threads{t}"] = bench_hacesak(a.n, a.steps, t)
    res["gymnasium_sync"] = bench_gymnasium(a.n, a.steps, "sync")
    res["gymnasium_async"] = bench_gymnasium(a.n, a.steps, "async")
    for t in sorted({1, cores}):
        res[f"envpool_threads{t}"] = bench_envpool(a.n, a.steps, t)
    print(f"{a.n} environments, {a.steps} vector steps per round, {cores} cores")
    print(f"{'':28} {'env steps/s':>12} {'sim s / s':>10}")
    for k, v in res.items():
        if not isinstance(v, dict):
            continue
        if "error" in v:
            print(f"{k:28} not measured ({v['error'][:90]})")
            continue
        print(f"{k:28} {v['steps_per_s']:12.0f} {v['steps_per_s'] * v['sim_s_per_step']:10.0f}")
        if "python_overhead" in v:
            print(f"{'':28} Rust alone {v['rust_steps_per_s']:.0f} steps/s: the Python layer adds "
                  f"{100 * v['python_overhead']:.1f} %; without copies {v['steps_per_s_nocopy']:.0f} steps/s")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
