"""What one collected frame costs at each layer of TorchRL's one-env path, against the gymnasium step beneath it:
the floor under this trainer's collection, whatever the trainer itself does.

    python benchmarks/collection_floor.py [--experiment cartpole_dqn] [--rounds 5] [--steps 1000]

Layers, each timed over ``--steps`` steps and interleaved with the others for ``--rounds`` rounds (medians are
printed, as ratios to the gymnasium step, since the machine's speed drifts): the gymnasium env alone; TorchRL's
``GymWrapper`` around it; with the trainer's env transforms; the trainer's exploration policy alone (eager and
compiled); both, as a loop of ``policy`` and ``step_and_maybe_reset``; and TorchRL's ``Collector`` per frame.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import torch
from torchrl.collectors import Collector
from torchrl.envs import GymWrapper

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from trainer_configs import config  # noqa: E402

from torchrl_lb.trainer.algorithms import build_algorithm  # noqa: E402
from torchrl_lb.trainer.envs import env_factory  # noqa: E402


def stepper(env):
    """One ``step_and_maybe_reset`` of ``env`` with a fixed action, per call."""
    state = {"td": env.reset()}
    action = env.action_spec.rand()

    def step():
        state["td"]["action"] = action
        _, state["td"] = env.step_and_maybe_reset(state["td"])

    return step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--experiment", default="cartpole_dqn")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = config(f"experiment={args.experiment}", "method=none")
    make_env = env_factory(cfg.env)
    env = make_env()
    algo = build_algorithm(cfg.algo, env)
    name = cfg.env.name

    raw = gym.make(name)
    raw.reset(seed=0)
    raw_action = raw.action_space.sample()

    def gym_step():
        _, _, terminated, truncated, _ = raw.step(raw_action)
        if terminated or truncated:
            raw.reset()

    policy, compiled_policy = algo.exploration_policy, torch.compile(algo.exploration_policy)
    loop_state = {"td": env.reset()}

    def policy_and_step():
        _, loop_state["td"] = env.step_and_maybe_reset(policy(loop_state["td"]))

    collector = Collector(make_env, policy, frames_per_batch=args.steps, total_frames=-1, device="cpu")
    batches = iter(collector)
    obs = env.reset()
    layers = {
        "gymnasium step": gym_step,
        "TorchRL GymWrapper step": stepper(GymWrapper(gym.make(name), device="cpu")),
        "with the trainer's env transforms": stepper(make_env()),
        "exploration policy (eager)": lambda: policy(obs.clone(False)),
        "exploration policy (compiled)": lambda: compiled_policy(obs.clone(False)),
        "policy + step_and_maybe_reset": policy_and_step,
    }
    times: dict[str, list[float]] = {key: [] for key in [*layers, "TorchRL Collector, per frame"]}
    for key, fn in layers.items():  # warm-up (and compilation)
        for _ in range(20):
            fn()
    next(batches)
    for _ in range(args.rounds):
        for key, fn in layers.items():
            start = time.perf_counter()
            for _ in range(args.steps):
                fn()
            times[key].append((time.perf_counter() - start) / args.steps)
        start = time.perf_counter()
        next(batches)
        times["TorchRL Collector, per frame"].append((time.perf_counter() - start) / args.steps)
    collector.shutdown()
    base = statistics.median(times["gymnasium step"])
    print(f"| {name}, one env, one thread | us per step (median of {args.rounds}) | x gymnasium step |")
    print("|---|---|---|")
    for key, values in times.items():
        value = statistics.median(values)
        print(f"| {key} | {1e6 * value:.0f} | {value / base:.0f} |")


if __name__ == "__main__":
    main()
