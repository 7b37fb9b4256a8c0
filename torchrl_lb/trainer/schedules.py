"""The learning rate as a function of the frames collected so far: SB3's linear schedule (``lin_<lr>`` in the RL
Zoo). Set from the frame count alone, so a resumed run needs no scheduler state to follow it exactly."""

from __future__ import annotations

import torch

__all__ = ["linear_lr", "set_lr"]


def linear_lr(lr: float, lr_end: float, frames: int, total_frames: int) -> float:
    """``lr`` at frame 0, ``lr_end`` at ``total_frames``, linear in between (and ``lr_end`` after)."""
    progress = min(frames / total_frames, 1.0)
    return lr + (lr_end - lr) * progress


def set_lr(optimizer: torch.optim.Optimizer, lr: float) -> None:
    for group in optimizer.param_groups:
        group["lr"] = lr
