"""Cost of hindsight relabelling with the goal-distance bound, against TorchRL's HERReplayBuffer and a plain
buffer, measured side by side (interleaved) in one run.

One case is one iteration of the paper's Fetch setup: extend by a [38, 50] collector batch, then sample 40
batches of 5000 (80% relabelled), from a buffer holding 200k transitions with Fetch-sized rows (25-d
observation, 3-d goals). Reward: Fetch's -1/0 within 5 cm, vectorised. The storage (400k) is kept from filling
up: TorchRL 0.14.1's HERReplayBuffer raises on sampling once a full storage has taken a batched extend
("Boolean value of Tensor with more than one value is ambiguous", its episode-cache key compares cursors).

    python benchmarks/bench_hindsight.py [--repeats N]
"""

from __future__ import annotations

import argparse

import torch
from common import EpisodeStream, interleaved_times, paired_ratio
from torchrl.data import HERReplayBuffer, LazyTensorStorage, TensorDictReplayBuffer

from torchrl_lb.data import HindsightReplayBuffer

GAMMA, FILL, BATCH, SAMPLES = 0.98, 200_000, 5000, 40
CAPACITY = 2 * FILL


def fetch_reward(achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
    return -((achieved - desired).norm(dim=-1) > 0.05).float()


def with_goals(batch, gen: torch.Generator):
    n, t = batch.shape
    achieved = torch.randn(n, t + 1, 3, generator=gen) * 0.05
    batch["achieved_goal"], batch["next", "achieved_goal"] = achieved[:, :-1], achieved[:, 1:]
    goal = torch.randn(n, 1, 3, generator=gen).expand(n, t, 3).clone()
    batch["desired_goal"], batch["next", "desired_goal"] = goal, goal.clone()
    return batch


def buffers() -> dict:
    storage = lambda: LazyTensorStorage(CAPACITY)  # noqa: E731
    her_reward = lambda td: fetch_reward(td["next", "achieved_goal"], td["desired_goal"]).unsqueeze(-1)  # noqa: E731
    return {
        "plain buffer (no relabelling)": TensorDictReplayBuffer(storage=storage(), batch_size=BATCH),
        "TorchRL HERReplayBuffer": HERReplayBuffer(
            her_reward, her_ratio=0.8, storage=storage(), batch_size=BATCH, achieved_goal_key=("next", "achieved_goal")
        ),
        "HindsightReplayBuffer (HER)": HindsightReplayBuffer(
            fetch_reward, GAMMA, her_ratio=0.8, storage=storage(), batch_size=BATCH
        ),
        "HindsightReplayBuffer (lb-GD)": HindsightReplayBuffer(
            fetch_reward, GAMMA, her_ratio=0.8, goal_bound=True, storage=storage(), batch_size=BATCH
        ),
        "HindsightReplayBuffer (lb-GD, tight)": HindsightReplayBuffer(
            fetch_reward, GAMMA, her_ratio=0.8, goal_bound=True, tight=True, storage=storage(), batch_size=BATCH
        ),
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(0)
    stream = EpisodeStream(38, 50, obs_dim=25, mean_length=30, truncation=0.5)
    batches = [with_goals(next(stream), gen) for _ in range(FILL // 1900 + 10)]
    rbs = buffers()
    for rb in rbs.values():
        for batch in batches[:-10]:
            rb.extend(batch.reshape(-1).clone())
    fresh = batches[-10:]

    def iteration(rb):
        state = {"i": 0}

        def run():
            rb.extend(fresh[state["i"] % len(fresh)].reshape(-1).clone())
            state["i"] += 1
            for _ in range(SAMPLES):
                rb.sample()

        return run

    times = interleaved_times({name: iteration(rb) for name, rb in rbs.items()}, args.repeats, warmup=2)
    base = "TorchRL HERReplayBuffer"
    print(f"| case (extend [38, 50] + {SAMPLES} samples of {BATCH}, 200k stored) | vs TorchRL HER | vs plain |")
    print("|---|---|---|")
    for name in rbs:
        print(
            f"| {name} | {paired_ratio(times, name, base):.2f} | "
            f"{paired_ratio(times, name, 'plain buffer (no relabelling)'):.2f} |"
        )


if __name__ == "__main__":
    main()
