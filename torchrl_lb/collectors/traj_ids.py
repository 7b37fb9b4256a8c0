"""Trajectory ids that stay unique across TorchRL's Ray collectors.

Each remote collector of ``torchrl.collectors.distributed.RayCollector`` numbers its trajectories from 0, so two
workers' episodes share ids, and a bound-making transform that follows episodes by id (``DiscountedReturnToGo``,
``HindsightReplayBuffer``) would stitch them together. (TorchRL's multi-process collectors, by contrast, hand out
unique ids.) ``UniqueTrajIds`` is a per-worker ``postproc`` that interleaves the id spaces:
``id * num_workers + worker``.
"""

from __future__ import annotations

from typing import Any, Callable

from tensordict import TensorDictBase

__all__ = ["UniqueTrajIds", "ray_collector"]

TRAJ_KEY = ("collector", "traj_ids")


class UniqueTrajIds:
    """``postproc`` for worker ``worker`` of ``num_workers``: ``traj_ids <- traj_ids * num_workers + worker``."""

    def __init__(self, worker: int, num_workers: int) -> None:
        if not 0 <= worker < num_workers:
            raise ValueError(f"worker must be in [0, {num_workers}), got {worker}.")
        self.worker, self.num_workers = worker, num_workers

    def __call__(self, data: TensorDictBase) -> TensorDictBase:
        data.set(TRAJ_KEY, data.get(TRAJ_KEY) * self.num_workers + self.worker)
        return data


def ray_collector(create_env_fn: Callable, policy, *, num_collectors: int, **kwargs: Any):
    """TorchRL's ``RayCollector`` with ``num_collectors`` remote collectors whose trajectory ids are unique."""
    from torchrl.collectors.distributed import RayCollector

    collector_kwargs = [{"postproc": UniqueTrajIds(i, num_collectors)} for i in range(num_collectors)]
    return RayCollector(
        [create_env_fn] * num_collectors,
        policy,
        num_collectors=num_collectors,
        collector_kwargs=collector_kwargs,
        **kwargs,
    )
