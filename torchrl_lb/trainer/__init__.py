"""One off-policy trainer, assembled from TorchRL parts, that every entry point in sota-implementations/ uses.

It needs the ``trainer`` extra (Hydra, gymnasium, tqdm): ``pip install "torchrl-lb[trainer]"``.
"""
from torchrl_lb._extras import require

for _module in ("omegaconf", "hydra", "gymnasium", "tqdm"):
    require(_module, "trainer")

from torchrl_lb.trainer.loop import train  # noqa: E402 - after the check, so a missing extra is named

__all__ = ["train"]
