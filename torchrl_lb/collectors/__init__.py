"""Helpers for TorchRL's multi-process and distributed collectors: trajectory ids that stay unique (Ray) and
that do not depend on the workers' timing (multi-process)."""

from torchrl_lb.collectors.arrival_ids import ArrivalOrderTrajIds
from torchrl_lb.collectors.traj_ids import UniqueTrajIds, ray_collector

__all__ = ["ArrivalOrderTrajIds", "UniqueTrajIds", "ray_collector"]
