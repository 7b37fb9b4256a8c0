"""Helpers shared by the benchmark scripts: synthetic collector batches and interleaved timing."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs.utils import RandomPolicy


class EpisodeStream:
    """Collector-like ``[num_envs, T]`` batches with trajectory ids, episodes spanning batches.

    Episode lengths are drawn uniformly from ``[1, 2 * mean_length]``; a fraction ``truncation`` of
    episodes end by time limit instead of termination. ``complete=True`` ends every env's episode on the
    last step of each batch (what ``Reward2GoTransform`` needs).
    """

    def __init__(
        self,
        num_envs: int,
        steps: int,
        *,
        obs_dim: int = 31,
        act_dim: int = 4,
        mean_length: int = 50,
        truncation: float = 0.3,
        complete: bool = False,
        seed: int = 0,
    ) -> None:
        self.num_envs, self.steps, self.obs_dim, self.act_dim = num_envs, steps, obs_dim, act_dim
        self.mean_length, self.truncation, self.complete = mean_length, truncation, complete
        self.gen = torch.Generator().manual_seed(seed)
        self.remaining = self._lengths(num_envs)
        self.traj = torch.arange(num_envs)
        self.next_traj = num_envs

    def _lengths(self, n: int) -> torch.Tensor:
        return torch.randint(1, 2 * self.mean_length + 1, (n,), generator=self.gen)

    def __next__(self) -> TensorDict:
        n, t = self.num_envs, self.steps
        done = torch.zeros(n, t, dtype=torch.bool)
        traj = torch.empty(n, t, dtype=torch.long)
        # A short loop per step here builds the *input*; it is not part of what is timed.
        for step in range(t):
            traj[:, step] = self.traj
            self.remaining -= 1
            ends = self.remaining <= 0
            if self.complete and step == t - 1:
                ends[:] = True
            done[:, step] = ends
            count = int(ends.sum())
            if count:
                self.remaining[ends] = self._lengths(count)
                self.traj[ends] = torch.arange(self.next_traj, self.next_traj + count)
                self.next_traj += count
        truncated = done & (torch.rand(n, t, generator=self.gen) < self.truncation)
        done, truncated = done.unsqueeze(-1), truncated.unsqueeze(-1)
        return TensorDict(
            {
                "observation": torch.randn(n, t, self.obs_dim, generator=self.gen),
                "action": torch.randn(n, t, self.act_dim, generator=self.gen),
                "collector": {"traj_ids": traj},
                "next": {
                    "observation": torch.randn(n, t, self.obs_dim, generator=self.gen),
                    "reward": -torch.ones(n, t, 1),
                    "done": done,
                    "terminated": done & ~truncated,
                    "truncated": truncated,
                },
            },
            [n, t],
        )

    def __iter__(self):
        return self


def interleaved(cases: dict[str, Callable[[], None]], repeats: int, warmup: int = 3) -> dict[str, float]:
    """Median seconds per call of each case, cases run in rotating order so drift hits all alike."""
    return {name: statistics.median(values) for name, values in interleaved_times(cases, repeats, warmup).items()}


def paired_ratio(times: dict[str, list[float]], numerator: str, denominator: str) -> float:
    """Median over repeats of the ratio of two cases timed back to back: robust to slow drift."""
    return statistics.median(a / b for a, b in zip(times[numerator], times[denominator]))


def interleaved_times(cases: dict[str, Callable[[], None]], repeats: int, warmup: int = 3) -> dict[str, list[float]]:
    """Seconds of every call of each case after warm-up, cases run in rotating order."""
    names = list(cases)
    times: dict[str, list[float]] = {name: [] for name in names}
    for rep in range(warmup + repeats):
        order = names[rep % len(names) :] + names[: rep % len(names)]
        for name in order:
            start = time.perf_counter()
            cases[name]()
            elapsed = time.perf_counter() - start
            if rep >= warmup:
                times[name].append(elapsed)
    return times


def fill_randomly(make_env: Callable, algo, method, rb, frames: int = 2000) -> None:
    """Writes ``frames`` random-action frames (seed 0) into ``rb`` as the trainer's loop does: the algorithm sees
    each batch (observation statistics), then the method writes it."""
    collector = Collector(make_env, RandomPolicy(make_env().action_spec), frames_per_batch=500, total_frames=frames)
    collector.set_seed(0)
    for data in collector:
        algo.observe(data)
        method.write(rb, data)
    collector.shutdown()


def update_steps(
    loss: Callable, algo, rb, extra: dict, optimizer: torch.optim.Optimizer, count: int, *, compile_update: bool = False
) -> Callable[[], None]:
    """A closure doing ``count`` of the trainer's updates: sample, ``loss`` and the ``extra`` terms, backward,
    optimiser step; with ``compile_update``, all of each update but the sampling under ``torch.compile``."""

    def update(batch) -> None:
        losses = loss(batch)
        for key, term in extra.items():
            losses[key] = term(batch)
        optimizer.zero_grad(set_to_none=True)
        algo.backward(losses)
        optimizer.step()

    step = torch.compile(update) if compile_update else update

    def updates() -> None:
        for _ in range(count):
            step(rb.sample())

    return updates
