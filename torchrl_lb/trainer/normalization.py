"""Observation normalisation from running statistics, as in HER's DDPG: ``clip((x - mean) / std, +-clip)``.

The statistics are plain tensors, not parameters or buffers, on purpose: TorchRL's losses call the networks
with swapped-in parameters (and keep target copies of parameters and buffers), and every copy must see the
same, current statistics. They are saved explicitly (:meth:`RunningNorm.state_dict`).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import nn

__all__ = ["RunningNorm"]


class RunningNorm(nn.Module):
    """Per-key running mean and variance over every collected row, applied with clipping.

    The statistics live in shared memory and are only ever updated in place, so the policy copies that
    TorchRL's multi-process collectors send to their workers see every update too.
    """

    def __init__(self, sizes: dict[str, int], clip: float = 5.0, eps: float = 1e-2) -> None:
        super().__init__()
        self.keys = list(sizes)
        self.clip, self.eps = float(clip), float(eps)
        self.count = torch.zeros((), dtype=torch.float64).share_memory_()
        self.total = {key: torch.zeros(size, dtype=torch.float64).share_memory_() for key, size in sizes.items()}
        self.total_sq = {key: torch.zeros(size, dtype=torch.float64).share_memory_() for key, size in sizes.items()}
        self.mean = {key: torch.zeros(size).share_memory_() for key, size in sizes.items()}
        self.std = {key: torch.ones(size).share_memory_() for key, size in sizes.items()}

    @torch.no_grad()
    def update(self, data: TensorDictBase) -> None:
        """Adds the rows of a collected batch (its root observations) to the statistics."""
        for key in self.keys:
            values = data[key].reshape(-1, self.total[key].numel()).to(torch.float64)
            self.total[key] += values.sum(0)
            self.total_sq[key] += values.square().sum(0)
        self.count += data[self.keys[0]].reshape(-1, self.total[self.keys[0]].numel()).shape[0]
        for key in self.keys:
            mean = self.total[key] / self.count
            var = (self.total_sq[key] / self.count - mean.square()).clamp_min(self.eps**2)
            self.mean[key].copy_(mean)
            self.std[key].copy_(var.sqrt())

    def normalize(self, key: str, value: torch.Tensor) -> torch.Tensor:
        return ((value - self.mean[key]) / self.std[key]).clamp(-self.clip, self.clip)

    def state_dict(self, *args, **kwargs) -> dict:
        return {
            "count": self.count.clone(),
            **{
                name: {key: value.clone() for key, value in getattr(self, name).items()}
                for name in ("total", "total_sq", "mean", "std")
            },
        }

    @torch.no_grad()
    def load_state_dict(self, state: dict, *args, **kwargs) -> None:
        self.count.copy_(state["count"])
        for name in ("total", "total_sq", "mean", "std"):
            for key, value in getattr(self, name).items():
                value.copy_(state[name][key])
