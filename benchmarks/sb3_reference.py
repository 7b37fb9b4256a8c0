"""Stable-Baselines3's DQN (and TD3, SAC or SB3-contrib's CrossQ on MountainCarContinuous) with the RL Zoo's
hyper-parameters (the version of rl-baselines3-zoo's hyperparams/dqn.yml, td3.yml and sac.yml its benchmark table was
made with; crossq.yml has no benchmark entry, the settings are the zoo's current ones), evaluated as this project's
trainer does: 10 deterministic episodes every ``every`` steps. The reference that ``experiment=cartpole_dqn`` /
``acrobot_dqn`` (and the other parity bundles) are checked against, on the same machine. SB3 is not a dependency of
torchrl-lb:

    pip install --target /tmp/sb3 --no-deps stable-baselines3==2.9.2 pandas
    pip install --target /tmp/sb3 --no-deps sb3-contrib==2.9.0    # for the CrossQ entry only
    PYTHONPATH=/tmp/sb3 python benchmarks/sb3_reference.py CartPole-v1 0 > sb3_cartpole_seed0.json

An entry is named by its env id, or ``SAC:<env id>`` / ``CrossQ:<env id>`` for another algorithm on the same env.
Prints ``{"env", "seed", "curve": [[step, mean eval return], ...], "seconds"}``. With a third argument, the number
of steps, it only times training (no evaluation) and prints ``{"env", "seed", "steps", "train_seconds",
"frames_per_s"}``: the throughput side of the comparison (`benchmarks/throughput_vs_sb3.sh`).
"""

import importlib
import json
import sys
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN, SAC, TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

torch.set_num_threads(1)  # as this project's runs two at a time on 2 cores

ZOO = {
    "CartPole-v1": dict(
        algo=DQN,
        total=50_000,
        every=2560,
        kw=dict(
            learning_rate=2.3e-3,
            batch_size=64,
            buffer_size=100_000,
            learning_starts=1000,
            gamma=0.99,
            target_update_interval=10,
            train_freq=256,
            gradient_steps=128,
            exploration_fraction=0.16,
            exploration_final_eps=0.04,
            policy_kwargs=dict(net_arch=[256, 256]),
        ),
    ),
    "Acrobot-v1": dict(
        algo=DQN,
        total=100_000,
        every=5000,
        kw=dict(
            learning_rate=6.3e-4,
            batch_size=128,
            buffer_size=50_000,
            learning_starts=0,
            gamma=0.99,
            target_update_interval=250,
            train_freq=4,
            gradient_steps=-1,
            exploration_fraction=0.12,
            exploration_final_eps=0.1,
            policy_kwargs=dict(net_arch=[256, 256]),
        ),
    ),
    "MountainCar-v0": dict(
        algo=DQN,
        total=120_000,
        every=8000,
        kw=dict(
            learning_rate=4e-3,
            batch_size=128,
            buffer_size=10_000,
            learning_starts=1000,
            gamma=0.98,
            target_update_interval=600,
            train_freq=16,
            gradient_steps=8,
            exploration_fraction=0.2,
            exploration_final_eps=0.07,
            policy_kwargs=dict(net_arch=[256, 256]),
        ),
    ),
    # The zoo's TD3 entry sets only the budget and the noise; the rest is SB3's TD3 defaults (lr 1e-3, batch 256,
    # [400, 300], one update per step, policy delay 2, target-policy noise 0.2).
    "MountainCarContinuous-v0": dict(
        algo=TD3,
        total=300_000,
        every=5000,
        kw=dict(action_noise=OrnsteinUhlenbeckActionNoise(mean=np.zeros(1), sigma=0.5 * np.ones(1))),
    ),
    "SAC:MountainCarContinuous-v0": dict(
        algo=SAC,
        total=50_000,
        every=5000,
        kw=dict(
            learning_rate=3e-4,
            buffer_size=50_000,
            batch_size=512,
            ent_coef=0.1,
            train_freq=32,
            gradient_steps=32,
            gamma=0.9999,
            tau=0.01,
            learning_starts=0,
            use_sde=True,
            policy_kwargs=dict(log_std_init=-3.67, net_arch=[64, 64]),
        ),
    ),
    # SB3-contrib's CrossQ with the zoo's crossq.yml entry; its defaults: batch 256, learned entropy weight from 1.0,
    # Adam betas (0.5, 0.999), Batch Renorm momentum 0.01, eps 1e-3, warm-up 100k (actor and critics).
    "CrossQ:MountainCarContinuous-v0": dict(
        algo="sb3_contrib.CrossQ",
        total=50_000,
        every=5000,
        kw=dict(
            learning_rate=7e-4,
            buffer_size=50_000,
            train_freq=32,
            gradient_steps=32,
            gamma=0.9999,
            learning_starts=100,
            use_sde=True,
            policy_delay=2,
            policy_kwargs=dict(use_expln=True, log_std_init=-1, net_arch=[64, 64]),
        ),
    ),
}


def _env_id(entry: str) -> str:
    return entry.split(":")[-1]


def _model(env_id: str, seed: int):
    spec = ZOO[env_id]
    algo = spec["algo"]
    if isinstance(algo, str):  # SB3-contrib's, imported only when asked for
        module, name = algo.rsplit(".", 1)
        algo = getattr(importlib.import_module(module), name)
    return algo("MlpPolicy", _env_id(env_id), seed=seed, verbose=0, **spec["kw"])


class Eval(BaseCallback):
    """Mean return of 10 deterministic episodes every ``every`` steps, seeded like the trainer's evaluation."""

    def __init__(self, env_id: str, every: int, seed: int) -> None:
        super().__init__()
        self.every, self.seed, self.curve = every, seed, []
        self.env = gym.make(env_id)

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            returns = []
            for ep in range(10):
                obs, _ = self.env.reset(seed=self.seed + 10_000 + self.num_timesteps + ep)
                done, total = False, 0.0
                while not done:
                    action, _ = self.model.predict(obs, deterministic=True)
                    obs, r, term, trunc, _ = self.env.step(action)
                    total += r
                    done = term or trunc
                returns.append(total)
            self.curve.append((self.num_timesteps, float(np.mean(returns))))
        return True


def main(env_id: str, seed: int) -> None:
    spec = ZOO[env_id]
    start = time.perf_counter()
    model = _model(env_id, seed)
    callback = Eval(_env_id(env_id), spec["every"], seed)
    model.learn(spec["total"], callback=callback)
    print(json.dumps({"env": env_id, "seed": seed, "curve": callback.curve, "seconds": time.perf_counter() - start}))


def throughput(env_id: str, seed: int, steps: int) -> None:
    """Frames per second of training alone (no evaluation) over ``steps`` steps, with the zoo's settings."""
    model = _model(env_id, seed)
    start = time.perf_counter()
    model.learn(steps)
    seconds = time.perf_counter() - start
    print(
        json.dumps(
            {"env": env_id, "seed": seed, "steps": steps, "train_seconds": seconds, "frames_per_s": steps / seconds}
        )
    )


if __name__ == "__main__":
    if len(sys.argv) > 3:
        throughput(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
    else:
        main(sys.argv[1], int(sys.argv[2]))
