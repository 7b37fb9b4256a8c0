"""The trainer's networks: an MLP on the concatenated (normalised) inputs of vector tasks, the Nature-DQN
torso on stacked Atari frames, and MinAtar's reference network on its channel-first frames."""

from __future__ import annotations

import torch
from torch import nn

from torchrl_lb.trainer.normalization import RunningNorm

__all__ = ["ConcatInputs", "MinAtarCNN", "NatureCNN"]


class ConcatInputs(nn.Module):
    """``net(cat(normalised inputs..., extra...))``: the network input of goal tasks (observation + goal)."""

    def __init__(self, net: nn.Module, keys: list[str], norm: RunningNorm | None) -> None:
        super().__init__()
        self.net, self.keys = net, keys
        self._norm = [norm]  # a list keeps the shared normaliser out of this module's state and params

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        norm = self._norm[0]
        observed = inputs[: len(self.keys)]
        if norm is not None:
            observed = [norm.normalize(key, value) for key, value in zip(self.keys, observed)]
        return self.net(torch.cat([*observed, *inputs[len(self.keys) :]], -1))


class NatureCNN(nn.Module):
    """The Nature-DQN torso on stacked uint8 frames scaled to [-1, 1]: 32x8s4, 64x4s2, 64x3s1, fc 512."""

    def __init__(self, frames: int, size: int, outputs: int, hidden: int = 512) -> None:
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(frames, 32, 8, stride=4),
            nn.ReLU(),
            nn.Conv2d(32, 64, 4, stride=2),
            nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.conv(torch.zeros(1, frames, size, size)).shape[-1]
        self.head = nn.Sequential(nn.Linear(flat, hidden), nn.ReLU(), nn.Linear(hidden, outputs))

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        batch = pixels.shape[:-3]
        x = pixels.reshape(-1, *pixels.shape[-3:]).to(torch.float32) / 127.5 - 1.0
        return self.head(self.conv(x)).reshape(*batch, -1)


class MinAtarCNN(nn.Module):
    """MinAtar's reference Q-network (``examples/dqn.py`` of kenjyoung/MinAtar) on ``C x H x W`` float frames: one
    3x3 convolution of 16 filters (stride 1), ReLU, a hidden layer of ``hidden`` units (128 there), ReLU, then
    ``outputs``."""

    def __init__(self, channels: int, height: int, width: int, outputs: int, hidden: int = 128) -> None:
        super().__init__()
        self.conv = nn.Sequential(nn.Conv2d(channels, 16, 3, stride=1), nn.ReLU(), nn.Flatten())
        flat = 16 * (height - 2) * (width - 2)
        self.head = nn.Sequential(nn.Linear(flat, hidden), nn.ReLU(), nn.Linear(hidden, outputs))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        batch = frames.shape[:-3]
        x = frames.reshape(-1, *frames.shape[-3:]).to(torch.float32)
        return self.head(self.conv(x)).reshape(*batch, -1)
