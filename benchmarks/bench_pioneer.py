"""Env steps/s per core of PioneerPush (both backends) against FetchPush-v4, measured side by side: rounds of
random-action steps alternate between the envs in one process. Ratio = Pioneer / FetchPush, median of rounds.

    python benchmarks/bench_pioneer.py [--rounds N] [--steps S]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import gymnasium_robotics

import torchrl_lb.envs.pioneer  # noqa: F401  (registers the envs)

gym.register_envs(gymnasium_robotics)


def steps_per_second(env, steps: int, rng) -> float:
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args()
    envs = {
        "FetchPush-v4": gym.make("FetchPush-v4"),
        "PioneerPush-v0 (mujoco)": gym.make("PioneerPush-v0", backend="mujoco"),
        "PioneerPush-v0 (pybullet)": gym.make("PioneerPush-v0", backend="pybullet"),
    }
    rates: dict[str, list[float]] = {name: [] for name in envs}
    for seed, env in enumerate(envs.values()):
        env.reset(seed=seed)
        env.action_space.seed(seed)
    for round_ in range(args.rounds + 1):
        names = list(envs)[round_ % 3 :] + list(envs)[: round_ % 3]
        for name in names:
            rate = steps_per_second(envs[name], args.steps, None)
            if round_:  # the first round warms up
                rates[name].append(rate)
    base = rates["FetchPush-v4"]
    print("| env | steps/s (median) | ratio to FetchPush (median of rounds) |")
    print("|---|---|---|")
    for name, values in rates.items():
        ratio = statistics.median(v / b for v, b in zip(values, base))
        print(f"| {name} | {statistics.median(values):.0f} | **{ratio:.2f}** |")
    for env in envs.values():
        env.close()


if __name__ == "__main__":
    main()
