"""Flatten ``[N, T]`` batches at write time, for a 1-D storage after a transform that needs the time dim."""
from __future__ import annotations

from tensordict import TensorDictBase
from torchrl.envs.transforms import Transform

__all__ = ["FlattenBatch"]


class FlattenBatch(Transform):
    """Replay-buffer transform: writes a ``[N, T]`` batch as ``N * T`` rows (env-major, each env's rows in time
    order). TorchRL's :class:`~torchrl.envs.MultiStepTransform` works along the last (time) dim and hands on
    ``[N, T - n]`` on its first call and ``[N, T]`` later; a 1-D storage of transitions needs flat rows.
    Place it before the MultiStep transform in the buffer's list (a ``Compose`` inverts in reverse)."""

    def __init__(self) -> None:
        super().__init__(in_keys=[], out_keys=[])

    def _inv_call(self, tensordict: TensorDictBase | None) -> TensorDictBase | None:
        return None if tensordict is None else tensordict.reshape(-1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict
