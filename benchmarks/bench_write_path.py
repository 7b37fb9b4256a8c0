"""Cost of writing to a replay buffer with DiscountedReturnToGo, against a plain extend and TorchRL's
Reward2GoTransform, measured side by side (interleaved) in one run.

Batches are shaped like the paper's collectors: [38, 50] (Fetch) and [30, 8] (Atari), Fetch-sized
observations, trajectory ids as TorchRL collectors write them, and one batch of 1M transitions.
``Reward2GoTransform`` needs every env's episode to end inside each batch, so the head-to-head rows use
such "complete" batches for all three; the "split" rows give DiscountedReturnToGo the realistic case of
episodes that span batches (which Reward2GoTransform cannot bound correctly).

    python benchmarks/bench_write_path.py [--repeats N]
"""

from __future__ import annotations

import argparse

import torch
from common import EpisodeStream, interleaved
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.transforms import Reward2GoTransform

from torchrl_lb import DiscountedReturnToGo

GAMMA = 0.98


def buffer(capacity_items: int, transform=None) -> TensorDictReplayBuffer:
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(capacity_items))
    if isinstance(transform, DiscountedReturnToGo):
        return transform.attach(rb)  # its writer fills the bounds where the rows land
    if transform is not None:
        rb.append_transform(transform)
    return rb


def cycle(rb: TensorDictReplayBuffer, batches: list) -> callable:
    state = {"i": 0}

    def extend():
        rb.extend(batches[state["i"] % len(batches)].clone())
        state["i"] += 1

    return extend


def measure(
    num_envs: int, steps: int, mean_length: int, repeats: int, capacity_rows: int, num_batches: int
) -> list[str]:
    """Table rows for one batch shape; ``num_batches`` distinct batches are cycled through."""
    rows = []
    complete = EpisodeStream(num_envs, steps, mean_length=mean_length, complete=True, seed=0)
    split = EpisodeStream(num_envs, steps, mean_length=mean_length, seed=1)
    complete_batches = [next(complete) for _ in range(num_batches)]
    split_batches = [next(split) for _ in range(num_batches)]
    items = capacity_rows // steps
    head = {
        "plain": buffer(items),
        "reward2go": buffer(items, Reward2GoTransform(GAMMA, out_keys=["reward_to_go"], done_key="done")),
        "lower_bound": buffer(items, DiscountedReturnToGo(GAMMA)),
    }
    cases = {name: cycle(rb, complete_batches) for name, rb in head.items()}
    cases["plain (split)"] = cycle(buffer(items), split_batches)
    cases["lower_bound (split)"] = cycle(buffer(items, DiscountedReturnToGo(GAMMA)), split_batches)
    times = interleaved(cases, repeats=repeats)
    plain, r2g, ours = times["plain"], times["reward2go"], times["lower_bound"]
    transitions = num_envs * steps
    added_r2g, added_ours = r2g / plain - 1, ours / plain - 1
    rows.append(
        f"| [{num_envs}, {steps}] complete episodes | {transitions / plain:,.0f} | {transitions / r2g:,.0f} | "
        f"{transitions / ours:,.0f} | +{added_r2g:.0%} | +{added_ours:.0%} | {added_ours / added_r2g:.2f} |"
    )
    split_added = times["lower_bound (split)"] / times["plain (split)"] - 1
    rows.append(
        f"| [{num_envs}, {steps}] episodes split across batches (mean length {mean_length}) | "
        f"{transitions / times['plain (split)']:,.0f} | n/a | {transitions / times['lower_bound (split)']:,.0f} "
        f"| n/a | +{split_added:.0%} | n/a |"
    )
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args(argv)
    torch.manual_seed(0)
    print(
        "| batch | plain (transitions/s) | Reward2GoTransform (transitions/s) | DiscountedReturnToGo "
        "(transitions/s) | R2G adds | ours adds | ours / R2G added |"
    )
    print("|---|---|---|---|---|---|---|")
    for shape in (
        (38, 50, 50, args.repeats, 200_000, 64),
        (30, 8, 200, args.repeats, 200_000, 256),
        (1000, 1000, 200, 3, 1_000_000, 2),
    ):
        for row in measure(*shape):
            print(row, flush=True)


if __name__ == "__main__":
    main()
