"""Which throttle the discount rewards on MountainCarContinuous-v0: a bang-bang policy (push with force ``k`` in the
direction of the velocity) for several ``k``, its undiscounted return (the reported metric) and its discounted return
(the objective the critic learns) for a few discounts, averaged over 20 seeded start states.

    python docs/results/mountaincar_continuous_td3_tuning/probes/mountaincar_continuous_throttle.py

With gamma 0.99 the discounted return grows with the throttle almost to full force, whose undiscounted return is
about 89-91, below the RL Zoo's TD3 figure of 93.5: a TD3 that converges on gamma 0.99 drives harder than the
anchor's agent did.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

THROTTLES = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
GAMMAS = (0.99, 0.999, 0.9999)


def episode_rewards(env: gym.Env, throttle: float, seed: int) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    rewards = []
    while True:
        action = np.array([throttle if obs[1] >= 0 else -throttle], dtype=np.float32)
        obs, reward, terminated, truncated, _ = env.step(action)
        rewards.append(reward)
        if terminated or truncated:
            return np.asarray(rewards)


def main(seeds: int = 20) -> None:
    env = gym.make("MountainCarContinuous-v0")
    print("| throttle k | steps | undiscounted return | " + " | ".join(f"discounted, gamma {g}" for g in GAMMAS) + " |")
    print("|---" * (3 + len(GAMMAS)) + "|")
    for throttle in THROTTLES:
        episodes = [episode_rewards(env, throttle, seed) for seed in range(seeds)]
        discounted = [np.mean([(r * g ** np.arange(len(r))).sum() for r in episodes]) for g in GAMMAS]
        print(
            f"| {throttle} | {np.mean([len(r) for r in episodes]):.0f} | {np.mean([r.sum() for r in episodes]):.1f} | "
            + " | ".join(f"{d:.2f}" for d in discounted)
            + " |"
        )


if __name__ == "__main__":
    main()
