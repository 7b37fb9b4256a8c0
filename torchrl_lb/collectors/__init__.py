"""Helpers for TorchRL's distributed collectors."""
from torchrl_lb.collectors.traj_ids import UniqueTrajIds, ray_collector

__all__ = ["UniqueTrajIds", "ray_collector"]
