"""One off-policy trainer, assembled from TorchRL parts, that every entry point in sota-implementations/ uses."""
from torchrl_lb.trainer.loop import train

__all__ = ["train"]
