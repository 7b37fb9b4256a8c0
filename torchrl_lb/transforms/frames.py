"""Store each stacked observation once: the next stack is the current one shifted by a frame, plus one frame.

A collector writes both ``pixels`` and ``("next", "pixels")`` (4 x 84 x 84 uint8 each on Atari). Since
``CatFrames`` builds the next stack as ``cat(stack[1:], new_frame)``, storing the new frame alone is enough:
28,224 + 7,056 bytes per transition instead of 56,448.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.utils import NestedKey
from torchrl.envs.transforms import Transform

__all__ = ["StoreNextFrameOnly"]


class StoreNextFrameOnly(Transform):
    """Replay-buffer transform: writes ``("next", pixels)`` as its newest frame only; rebuilds it on sampling.

    Args:
        pixels_key: the stacked observation (frames along ``dim``). Defaults to ``"pixels"``.
        dim: the frame dimension, negative (``-3`` for ``[..., frames, H, W]``).
        frame_key: where the newest next frame is stored. Defaults to ``("next", "pixels_newest")``.
    """

    def __init__(
        self, pixels_key: NestedKey = "pixels", dim: int = -3, frame_key: NestedKey = ("next", "pixels_newest")
    ) -> None:
        if dim >= 0:
            raise ValueError(f"dim must be negative (counted from the end), got {dim}.")
        super().__init__(in_keys=[], out_keys=[])
        self.pixels_key = unravel_key(pixels_key)
        self.next_key = unravel_key(("next", self.pixels_key))
        self.frame_key = unravel_key(frame_key)
        self.dim = dim

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        stack, nxt = tensordict.get(self.pixels_key), tensordict.get(self.next_key)
        if not torch.equal(
            stack.narrow(self.dim, 1, stack.shape[self.dim] - 1), nxt.narrow(self.dim, 0, nxt.shape[self.dim] - 1)
        ):
            raise ValueError(
                f"{self.next_key!r} is not {self.pixels_key!r} shifted by one frame along dim {self.dim}: "
                "storing the newest frame only would lose data (is the stack built by CatFrames?)."
            )
        tensordict = tensordict.exclude(self.next_key)
        tensordict.set(self.frame_key, nxt.narrow(self.dim, nxt.shape[self.dim] - 1, 1).clone())
        return tensordict

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.frame_key not in tensordict.keys(True):
            return tensordict
        stack = tensordict.get(self.pixels_key)
        newest = tensordict.get(self.frame_key)
        tensordict.set(
            self.next_key, torch.cat([stack.narrow(self.dim, 1, stack.shape[self.dim] - 1), newest], self.dim)
        )
        return tensordict.exclude(self.frame_key)

    forward = _call
