"""What TorchRL's :class:`~torchrl.envs.MultiStepTransform` needs around it in a 1-D replay buffer.

* :class:`FlattenBatch`: MultiStep works along the time dim of ``[N, T]`` batches and hands on ``[N, T - n]``
  on its first call and ``[N, T]`` later; a 1-D storage of transitions needs flat rows.
* :class:`KeepNextTermination`: MultiStep replaces a row's next observation by the one ``k <= n`` steps later
  but leaves the row's own ``terminated`` flag, so the ``n - 1`` rows before a termination would bootstrap from
  the terminal observation. A copy of the flag under another ``"next"`` key is gathered like the observation,
  and says whether the n-step next observation is terminal; the loss reads it as its ``terminated`` key.

  TorchRL's own option, ``MultiStepTransform(n, gamma, done_keys=["done", "truncated"])``, gathers the same flag
  (equal on every row: ``tests/test_multi_step.py``) but writes it *over* ``("next", "terminated")``, so the
  row's one-step flag is gone. A :class:`~torchrl_lb.DiscountedReturnToGo` on the same buffer (``nstep_lb_dr``)
  computes its returns on the stored rows and ends an episode's return at a stored ``terminated``: with
  TorchRL's option the returns of the ``n - 1`` rows before each termination would stop early, and their
  "bounds" would not be returns (``test_torchrl_option_loses_the_flag_the_return_bound_reads``). Hence the copy.

* :class:`ResettableMultiStep`: TorchRL's MultiStep with a way to drop the rows it holds back when the envs
  are reset (their n-step returns would run into the new episodes).

For a buffer, :func:`multi_step_transforms` gives the three in the order to append them. Each lets an empty
batch through as nothing (``None``: the buffer stores nothing), and each records when a batch failed in it
(:attr:`rows_lost`): its rows never reach the storage, and a :class:`~torchrl_lb.DiscountedReturnToGo` of the same
buffer then closes its unfinished episodes rather than stitching them across the gap.
"""

from __future__ import annotations

import weakref

import torch
from tensordict import NestedKey, TensorDictBase, unravel_key
from torchrl.data import DEFAULT_DONE_KEYS
from torchrl.envs import MultiStepTransform
from torchrl.envs.transforms import Compose, Transform

from torchrl_lb._keys import FLAT_ENV_KEY

__all__ = [
    "FlattenBatch",
    "KeepNextTermination",
    "N_STEP_TERMINATED_KEY",
    "ResettableMultiStep",
    "multi_step_transforms",
]

#: Under ``"next"``: whether the (n-step) next observation of a row is terminal.
N_STEP_TERMINATED_KEY = "n_step_terminated"


class _WriteGuard:
    """Write-time ``_inv_call`` that passes ``None`` and empty batches on as ``None``; when the batch fails in
    it, sets ``rows_lost`` (read and reset by :class:`~torchrl_lb.DiscountedReturnToGo`) and empties the window
    of every :class:`ResettableMultiStep` of the same buffer, whose rows from before the lost batch would
    otherwise be joined to the rows after it."""

    rows_lost: bool = False
    _compose: weakref.ref | None = None  # the Compose (the buffer's transforms) that holds it

    def set_container(self, container) -> None:
        super().set_container(container)
        self._compose = weakref.ref(container) if isinstance(container, Compose) else None

    def __getstate__(self) -> dict:
        state = super().__getstate__()
        state["_compose"] = None if self._compose is None else self._compose()  # travels with the copy
        return state

    def __setstate__(self, state: dict) -> None:
        super().__setstate__(state)
        self._compose = None if self._compose is None else weakref.ref(self._compose)

    def _inv_call(self, tensordict: TensorDictBase | None) -> TensorDictBase | None:
        if tensordict is None or tensordict.batch_size.numel() == 0:
            return None
        try:
            return self._write(tensordict)
        except Exception:
            self.rows_lost = True
            empty_windows(_siblings(self))
            raise

    def _write(self, tensordict: TensorDictBase) -> TensorDictBase | None:
        raise NotImplementedError


def empty_windows(transforms: list[Transform]) -> None:
    """Drops the rows every :class:`ResettableMultiStep` among ``transforms`` holds back: after a lost batch they
    would be joined to the rows that follow it."""
    for transform in transforms:
        if isinstance(transform, ResettableMultiStep):
            transform.end_episodes()


def held_back(transforms: list[Transform]) -> bool:
    """Whether a :class:`ResettableMultiStep` among ``transforms`` held all of its last batch back."""
    return any(isinstance(transform, ResettableMultiStep) and transform.held_last for transform in transforms)


def _siblings(transform: _WriteGuard) -> list[Transform]:
    """Every transform of the ``Compose`` that holds ``transform`` (and of the ``Compose`` inside it), itself
    included."""
    root = None if transform._compose is None else transform._compose()
    if root is None:
        return [transform]
    stack, found = [root], []
    while stack:
        node = stack.pop()
        if isinstance(node, Compose):
            stack.extend(node.transforms)
        else:
            found.append(node)
    return found


class FlattenBatch(_WriteGuard, Transform):
    """Replay-buffer transform: writes a ``[N, T]`` batch as ``N * T`` rows (env-major, each env's rows in time
    order). Place it before the MultiStep transform in the buffer's list (a ``Compose`` inverts in reverse).

    Flat rows no longer say which env they came from. A batch without trajectory ids (``traj_key``; e.g.
    ``env.rollout`` output) therefore gets each row's env (its index over the leading dims) under
    :data:`~torchrl_lb._keys.FLAT_ENV_KEY`, by which :class:`~torchrl_lb.DiscountedReturnToGo` follows its
    episodes; env ``i`` must be row ``i`` of every batch, as for any batch followed by position."""

    def __init__(self, traj_key: NestedKey = ("collector", "traj_ids")) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.traj_key = unravel_key(traj_key)

    def _write(self, tensordict: TensorDictBase) -> TensorDictBase:
        if tensordict.ndim and self.traj_key not in tensordict.keys(True):
            steps = tensordict.batch_size[-1]
            envs = torch.arange(tensordict.batch_size[:-1].numel(), device=tensordict.device)
            tensordict.set(FLAT_ENV_KEY, envs.repeat_interleave(steps).view(tensordict.batch_size))
        return tensordict.reshape(-1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict


class KeepNextTermination(_WriteGuard, Transform):
    """Replay-buffer transform, written before MultiStep: copies ``("next", terminated_key)`` to
    ``("next", out_key)``, which MultiStep then gathers from the row whose next observation it uses."""

    def __init__(self, terminated_key: str = "terminated", out_key: str = N_STEP_TERMINATED_KEY) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.terminated_key, self.out_key = terminated_key, out_key

    def _write(self, tensordict: TensorDictBase) -> TensorDictBase:
        terminated = tensordict.get(("next", self.terminated_key), None)
        if terminated is None:
            raise KeyError(f"KeepNextTermination: the batch has no {('next', self.terminated_key)!r} to keep.")
        tensordict.set(("next", self.out_key), terminated.clone())
        return tensordict

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict


class ResettableMultiStep(_WriteGuard, MultiStepTransform):
    """:class:`~torchrl.envs.MultiStepTransform` that can forget the last ``n_steps`` rows it holds back, and
    forgets them when a batch fails in it (their n-step windows would be completed across the lost rows)."""

    #: Whether the last batch was all held back (nothing handed on yet): it did not fail on its way to the writer.
    held_last: bool = False

    def _write(self, tensordict: TensorDictBase) -> TensorDictBase | None:
        self.held_last = False
        out = MultiStepTransform._inv_call(self, tensordict)  # (super() would be the guard, which clears it)
        self.held_last = out is None
        return out

    def end_episodes(self) -> None:
        """Drops the held-back rows, e.g. before the collector's envs are reset: their n-step windows would
        otherwise be completed with the next episodes' rows."""
        self._buffer = None  # MultiStepTransform's own window of held-back rows


def multi_step_transforms(n_steps: int, gamma: float, terminated_key: NestedKey = "terminated") -> list[Transform]:
    """``[FlattenBatch, ResettableMultiStep, KeepNextTermination]``: append them in this order (they run in
    reverse on writes), and set the loss's ``terminated`` key to :data:`N_STEP_TERMINATED_KEY`. A
    :class:`~torchrl_lb.DiscountedReturnToGo` attached to the same buffer reads the one-step reward MultiStep
    keeps aside, wherever it sits in the list.

    ``terminated_key`` (under ``"next"``) is added to MultiStep's ``done_keys`` when it is not one of TorchRL's
    defaults (e.g. an end of life), so that every row keeps its one-step value there, as it keeps
    ``"terminated"``; only the copy is gathered."""
    done_keys = list(DEFAULT_DONE_KEYS)
    if unravel_key(terminated_key) not in done_keys:
        done_keys.append(unravel_key(terminated_key))
    return [
        FlattenBatch(),
        ResettableMultiStep(n_steps, gamma, done_keys=done_keys),
        KeepNextTermination(terminated_key),
    ]
