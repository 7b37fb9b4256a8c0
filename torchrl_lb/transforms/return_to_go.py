"""Write-time discounted return-to-go: the lb-DR lower bound (paper, Section 3.1).

In a deterministic episodic task the discounted return that an episode actually collected from step ``t``,
``f_t = sum_k gamma^k r_{t+k}``, is a lower bound of the optimal value ``Q*(s_t, a_t)``. This module stores
it in the replay buffer next to each transition, as the authors' original implementation does:

* a transition is written at once, with ``f = -inf`` (no bound, the target is left unchanged);
* when its episode terminates, in this or any later ``extend``, the bound of every transition of the episode
  still in storage is filled in place;
* episodes that end by truncation (a time limit) have no valid bound, unless a known reward floor ``r_min``
  closes the tail: ``f_t = partial return + gamma^L r_min / (1 - gamma)``.

Unlike TorchRL's :class:`~torchrl.envs.transforms.Reward2GoTransform`, which treats the tail of every batch and
every truncation as a termination (and so over-estimates with negative rewards), these are true lower bounds.
"""
from __future__ import annotations

import math
import sys
import weakref
from typing import Any

import torch
from tensordict import NestedKey, TensorDictBase, unravel_key
from torchrl.data.replay_buffers import ReplayBuffer
from torchrl.data.replay_buffers.storages import TensorStorage
from torchrl.data.replay_buffers.writers import RoundRobinWriter
from torchrl.envs.transforms import Compose, MultiStepTransform, Transform

from torchrl_lb._keys import LOWER_BOUND_KEY, WRITE_ID_KEY

__all__ = ["DiscountedReturnToGo", "discounted_suffix_sum"]

_PENDING_FIELDS = ("group", "reward", "address", "write_id")


def discounted_suffix_sum(values: torch.Tensor, discounts: torch.Tensor) -> torch.Tensor:
    """Solves ``G[k] = values[k] + discounts[k] * G[k + 1]`` (``G[n] = 0``) for a flat sequence.

    ``discounts[k]`` is ``gamma`` inside an episode and ``0`` on its last step, so one call handles any number
    of concatenated episodes. It is a parallel (Hillis-Steele) scan: ``ceil(log2(longest episode))`` rounds of
    whole-tensor operations, no loop over steps, and no ``gamma^-t`` rescaling that would overflow or cancel
    on long episodes.
    """
    total = values.clone()
    link = discounts.clone()
    shift = 1
    while shift < total.numel() and bool(link.any()):
        total[:-shift] += link[:-shift] * total[shift:]
        link[:-shift] = link[:-shift] * link[shift:]
        link[-shift:] = 0
        shift *= 2
    return total


class DiscountedReturnToGo(Transform):
    """Stores the discounted return-to-go of each transition's episode as a lower bound, at write time.

    A replay-buffer transform (its ``inv`` runs on :meth:`~torchrl.data.ReplayBuffer.extend`). For each
    transition of an episode that ends by *termination*, it writes ``f_t = sum_k gamma^k r_{t+k}`` under
    ``bound_key``, shaped like the reward. Transitions of unfinished or truncated episodes carry ``-inf``.
    Bounds of transitions that are already in storage when their episode terminates are filled in place, so
    there is no lag; slots overwritten by newer data (ring-buffer wrap-around) are never touched.

    Episodes are followed across any number of ``extend`` calls: by trajectory id when ``traj_key`` is in the
    data (what TorchRL collectors write; rows of one trajectory must come in time order in the flattened
    batch, so ``[num_envs, T]`` batches and their env- or time-major flattenings all work), otherwise by
    position (a ``[num_envs, T]`` batch whose env ``i`` is the same env in every call; ``[T]`` is one env).

    Args:
        gamma (float): the discount of the loss, in ``[0, 1)``.

    Keyword Args:
        reward_key (NestedKey): the one-step reward. Defaults to ``("next", "reward")``. Next to a
            :class:`~torchrl.envs.MultiStepTransform` the one-step reward it keeps aside
            (``("next", "original_reward")``) is read instead.
        done_key (NestedKey): end of an episode. Defaults to ``("next", "done")``.
        terminated_key (NestedKey): true termination (for Atari: end of life). Defaults to
            ``("next", "terminated")``; if absent, ``done & ~truncated`` (or ``done``) is used.
        truncated_key (NestedKey): end by time limit. Defaults to ``("next", "truncated")``.
        traj_key (NestedKey or None): trajectory ids. Defaults to ``("collector", "traj_ids")``; ``None``
            always follows episodes by position.
        bound_key (NestedKey): where the bound is written. Defaults to :data:`torchrl_lb.LOWER_BOUND_KEY`.
        reward_floor (float, optional): a known minimum reward ``r_min``. If given, truncated episodes also
            get the valid bound ``partial return + gamma^L * r_min / (1 - gamma)`` (``L`` steps from ``t`` to
            the truncation, inclusive). ``0`` gives the paper's bound for non-negative rewards (Section 3.2).

    The buffer must use a 1-D :class:`~torchrl.data.replay_buffers.TensorStorage` (``LazyTensorStorage``,
    ``LazyMemmapStorage``) and a round-robin writer: the defaults of ``ReplayBuffer``,
    ``TensorDictReplayBuffer`` and ``TensorDictPrioritizedReplayBuffer``. The pending episodes are part of
    the transform's ``state_dict``, which the buffer's ``state_dict``/``dumps`` include.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, ReplayBuffer
        >>> from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo
        >>> rb = ReplayBuffer(storage=LazyTensorStorage(100), transform=DiscountedReturnToGo(gamma=0.5))
        >>> def steps(rewards, done):
        ...     n = len(rewards)
        ...     done = torch.tensor(done).view(n, 1)
        ...     return TensorDict({"next": {"reward": torch.tensor(rewards).view(n, 1),
        ...                                 "done": done, "terminated": done.clone()}}, [n])
        >>> _ = rb.extend(steps([1.0, 1.0], [False, False]))  # episode not finished: no bound yet
        >>> rb[:][LOWER_BOUND_KEY].squeeze(-1)
        tensor([-inf, -inf])
        >>> _ = rb.extend(steps([4.0], [True]))  # it terminates: earlier slots are filled in place
        >>> rb[:][LOWER_BOUND_KEY].squeeze(-1)
        tensor([2.5000, 3.0000, 4.0000])

    Placing it in an environment raises an error:

        >>> TransformedEnv(GymEnv("Pendulum-v1"), DiscountedReturnToGo(0.99))  # doctest: +SKIP
        ValueError: DiscountedReturnToGo is a replay-buffer transform...
    """

    ENV_ERR = (
        "DiscountedReturnToGo is a replay-buffer transform: it runs when data is written to a replay "
        "buffer (rb.append_transform(t) or ReplayBuffer(..., transform=t)), not inside an environment."
    )
    # A buffer shared between processes would need this state shared too; TorchRL refuses clearly.
    requires_shared_write_state = True

    def __init__(
        self,
        gamma: float,
        *,
        reward_key: NestedKey = ("next", "reward"),
        done_key: NestedKey = ("next", "done"),
        terminated_key: NestedKey = ("next", "terminated"),
        truncated_key: NestedKey = ("next", "truncated"),
        traj_key: NestedKey | None = ("collector", "traj_ids"),
        bound_key: NestedKey = LOWER_BOUND_KEY,
        reward_floor: float | None = None,
    ) -> None:
        gamma = float(gamma)
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1) for a finite discounted return, got {gamma}.")
        if reward_floor is not None and not math.isfinite(float(reward_floor)):
            raise ValueError(f"reward_floor must be a finite number or None, got {reward_floor}.")
        super().__init__(in_keys=[], out_keys=[])
        self.gamma = gamma
        self.reward_key = unravel_key(reward_key)
        self.done_key = unravel_key(done_key)
        self.terminated_key = unravel_key(terminated_key)
        self.truncated_key = unravel_key(truncated_key)
        self.traj_key = None if traj_key is None else unravel_key(traj_key)
        self.bound_key = unravel_key(bound_key)
        self.reward_floor = None if reward_floor is None else float(reward_floor)
        self._buffer_ref: weakref.ref | None = None
        self._read_reward_key = self.reward_key
        self._reset_state()

    # ------------------------------------------------------------------ state
    def _reset_state(self) -> None:
        empty_long = torch.zeros(0, dtype=torch.long)
        # Transitions written but whose episode has not ended, in arrival order.
        self._pending = {
            "group": empty_long,
            "reward": torch.zeros(0, dtype=torch.float64),
            "address": empty_long,
            "write_id": empty_long,
        }
        self._next_write_id = 0
        self._num_envs: int | None = None  # envs followed by position (no trajectory ids)
        self._last_write: tuple[int, int, int, int] | None = None  # (first addr, first id, last addr, last id)

    def get_extra_state(self) -> dict[str, Any]:
        """The pending episodes, so that a buffer restored from ``state_dict``/``dumps`` loses nothing."""
        return {
            "pending": {name: tensor.clone() for name, tensor in self._pending.items()},
            "next_write_id": self._next_write_id,
            "num_envs": -1 if self._num_envs is None else self._num_envs,
            "last_write": list(self._last_write) if self._last_write is not None else [],
        }

    def set_extra_state(self, state: dict[str, Any]) -> None:
        pending = state["pending"]
        if set(pending) != set(_PENDING_FIELDS):
            raise ValueError(f"Corrupt DiscountedReturnToGo state: pending fields {sorted(pending)}.")
        self._pending = {name: pending[name].clone() for name in _PENDING_FIELDS}
        self._next_write_id = int(state["next_write_id"])
        self._num_envs = None if int(state["num_envs"]) < 0 else int(state["num_envs"])
        last_write = state["last_write"]
        self._last_write = tuple(int(v) for v in last_write) if len(last_write) else None

    @property
    def num_pending(self) -> int:
        """How many stored transitions still wait for their episode to end."""
        return self._pending["group"].numel()

    # ------------------------------------------------------------ TorchRL API
    def set_container(self, container: Transform | Any) -> None:
        if not isinstance(container, Transform) or container.parent is not None:
            raise ValueError(self.ENV_ERR)
        super().set_container(container)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        raise ValueError(self.ENV_ERR)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # Sampling reads the bound from storage as written: nothing to do.
        return tensordict

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.parent is not None:
            raise ValueError(self.ENV_ERR)
        buffer = self._bound_buffer()
        batch_shape = tensordict.batch_size
        num_rows = batch_shape.numel()
        if num_rows == 0:
            return tensordict
        self._check_last_write(buffer)
        reward, done, terminal = self._read_steps(tensordict, num_rows)
        group = self._groups(tensordict, batch_shape)
        address, write_id, capacity_rows = self._addresses(buffer, batch_shape)

        # Everything is validated; from here on the batch is accepted and state may change.
        bound = torch.full((num_rows,), -math.inf, dtype=torch.float64)
        if bool(done.any()):
            self._resolve(buffer, group, reward, done, terminal, address, write_id, bound)
        else:
            self._append_pending(group, reward, address, write_id)
        self._next_write_id += num_rows
        self._last_write = (
            int(address[0]), int(write_id[0]), int(address[-1]), int(write_id[-1])
        )
        reward_template = tensordict.get(self._read_reward_key)
        tensordict.set(self.bound_key, bound.to(reward_template.dtype).view(reward_template.shape))
        tensordict.set(WRITE_ID_KEY, write_id.view(batch_shape))
        self._forget_overwritten(capacity_rows)
        return tensordict

    # ------------------------------------------------------------- reading
    def _read_steps(
        self, tensordict: TensorDictBase, num_rows: int
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        reward = tensordict.get(self._read_reward_key, None)
        if reward is None:
            raise KeyError(
                f"DiscountedReturnToGo: reward key {self._read_reward_key} not found in the batch "
                f"(keys: {sorted(map(str, tensordict.keys(True, True)))})."
            )
        done = tensordict.get(self.done_key, None)
        if done is None:
            raise KeyError(f"DiscountedReturnToGo: done key {self.done_key} not found in the batch.")
        for name, value in (("reward", reward), ("done", done)):
            if value.numel() != num_rows:
                raise ValueError(
                    f"DiscountedReturnToGo expects one {name} per transition: got shape "
                    f"{tuple(value.shape)} for a batch of shape {tuple(tensordict.batch_size)}."
                )
        reward = reward.reshape(num_rows).to(torch.float64)
        if bool(torch.isnan(reward).any()):
            raise ValueError("DiscountedReturnToGo: the batch has NaN rewards; nothing was written.")
        done = done.reshape(num_rows).bool()
        terminated = tensordict.get(self.terminated_key, None)
        if terminated is None:
            truncated = tensordict.get(self.truncated_key, None)
            terminal = done if truncated is None else done & ~truncated.reshape(num_rows).bool()
        else:
            terminal = done & terminated.reshape(num_rows).bool()
        return reward, done, terminal

    def _groups(self, tensordict: TensorDictBase, batch_shape: torch.Size) -> torch.Tensor:
        """One id per row: the trajectory id, or the env's position when there is none."""
        num_rows = batch_shape.numel()
        traj = None if self.traj_key is None else tensordict.get(self.traj_key, None)
        if traj is not None:
            if traj.numel() != num_rows:
                raise ValueError(
                    f"DiscountedReturnToGo expects one trajectory id per transition under {self.traj_key}, "
                    f"got shape {tuple(traj.shape)} for a batch of shape {tuple(batch_shape)}."
                )
            return traj.reshape(num_rows).long()
        steps = batch_shape[-1] if len(batch_shape) else 1
        num_envs = num_rows // steps
        if self._num_envs is not None and num_envs != self._num_envs and self.num_pending:
            raise ValueError(
                f"DiscountedReturnToGo follows episodes by position (no {self.traj_key} in the data) and had "
                f"{self._num_envs} envs with unfinished episodes, but this batch has {num_envs}. Keep the "
                "same [num_envs, T] layout, or add trajectory ids."
            )
        self._num_envs = num_envs
        # Offset so that env ids never collide with trajectory ids of earlier traj-id batches.
        return torch.arange(num_envs).repeat_interleave(steps) - num_envs - 1

    # ------------------------------------------------------------- storage
    def _bound_buffer(self) -> ReplayBuffer:
        buffer = None if self._buffer_ref is None else self._buffer_ref()
        if buffer is None:
            buffer = self._find_buffer()
            self._check_buffer(buffer)
            self._buffer_ref = weakref.ref(buffer)
        return buffer

    def _find_buffer(self) -> ReplayBuffer:
        """The replay buffer whose ``extend``/``add`` is running this transform.

        TorchRL does not hand replay-buffer transforms their buffer, and back-filling needs its storage.
        """
        frame = sys._getframe(2)
        while frame is not None:
            candidate = frame.f_locals.get("self")
            if isinstance(candidate, ReplayBuffer):
                return candidate
            frame = frame.f_back
        raise RuntimeError(
            "DiscountedReturnToGo must run inside a replay buffer's extend/add (it fills bounds in the "
            "buffer's storage); use rb.append_transform(t) or ReplayBuffer(..., transform=t)."
        )

    def _check_buffer(self, buffer: ReplayBuffer) -> None:
        storage = buffer._storage
        if not isinstance(storage, TensorStorage) or storage.ndim != 1:
            raise TypeError(
                "DiscountedReturnToGo needs a 1-D TensorStorage (LazyTensorStorage or LazyMemmapStorage), "
                f"got {type(storage).__name__} with ndim={getattr(storage, 'ndim', '?')}."
            )
        if not isinstance(buffer._writer, RoundRobinWriter):
            raise TypeError(
                "DiscountedReturnToGo needs a round-robin writer (the default) to know where each "
                f"transition is stored, got {type(buffer._writer).__name__}."
            )
        if buffer._is_consuming():
            raise TypeError("DiscountedReturnToGo does not support consuming samplers.")
        order = _inverse_order(buffer._transform)
        position = next((i for i, t in enumerate(order) if t is self), None)
        if position is None:
            raise RuntimeError("DiscountedReturnToGo is not among the transforms of the buffer running it.")
        if any(isinstance(t, MultiStepTransform) for t in order[position + 1 :]):
            raise ValueError(
                "A MultiStepTransform runs after DiscountedReturnToGo on write, so the transform cannot know "
                "where rows are stored. Put DiscountedReturnToGo first in the list, e.g. "
                "Compose(DiscountedReturnToGo(...), MultiStepTransform(...)): a Compose inverts in reverse."
            )
        multi_step = [t for t in order[:position] if isinstance(t, MultiStepTransform)]
        if multi_step and self.reward_key == ("next", "reward"):
            # MultiStep rewrites the reward into an n-step sum and keeps the one-step reward aside.
            self._read_reward_key = ("next", "original_reward")

    def _addresses(
        self, buffer: ReplayBuffer, batch_shape: torch.Size
    ) -> tuple[torch.Tensor, torch.Tensor, int]:
        """Flat storage position and write id of each row, as the round-robin writer will place them.

        A ``[N, T]`` batch in a 1-D storage is stored as ``N`` items of ``T`` rows; flat positions count rows.
        Also returns the storage's capacity in rows.
        """
        num_rows = batch_shape.numel()
        row_size = batch_shape[1:].numel() if len(batch_shape) > 1 else 1
        capacity_rows = buffer._storage.max_size * row_size
        rows = torch.arange(num_rows)
        address = (buffer._writer._cursor * row_size + rows) % capacity_rows
        return address, self._next_write_id + rows, capacity_rows

    def _columns(self, buffer: ReplayBuffer) -> tuple[torch.Tensor, torch.Tensor]:
        data = buffer._storage._storage
        return data.get(self.bound_key).view(-1), data.get(WRITE_ID_KEY).view(-1)

    def _check_last_write(self, buffer: ReplayBuffer) -> None:
        """Fails loudly if the previous batch did not land where this transform predicted."""
        if self._last_write is None or not buffer._storage.initialized:
            return
        first_addr, first_id, last_addr, last_id = self._last_write
        if last_id - first_id + 1 > buffer._storage.max_size:
            return  # that batch wrapped over itself
        _, ids = self._columns(buffer)
        if ids.numel() <= last_addr or int(ids[first_addr]) != first_id or int(ids[last_addr]) != last_id:
            raise RuntimeError(
                "DiscountedReturnToGo: the previous batch was not stored where the round-robin writer would "
                "put it. Is a transform after it on write changing the batch, or is the buffer written to "
                "without its transforms?"
            )

    # -------------------------------------------------------------- bounds
    def _append_pending(self, group, reward, address, write_id) -> None:
        for name, value in zip(_PENDING_FIELDS, (group, reward, address, write_id)):
            self._pending[name] = torch.cat([self._pending[name], value])

    def _resolve(self, buffer, group, reward, done, terminal, address, write_id, bound) -> None:
        """Computes the bounds of every episode that ends in this batch, old rows included."""
        num_rows = group.numel()
        ended = torch.unique(group[done])
        pending = self._pending
        old_sel = torch.isin(pending["group"], ended)
        new_sel = torch.isin(group, ended)
        # Rows of the ended groups: the stored ones first (arrival order), then the new ones.
        # ``source`` is -1 - (pending index) for stored rows and the row index for new ones.
        old_idx = old_sel.nonzero().squeeze(-1)
        new_idx = new_sel.nonzero().squeeze(-1)
        cand_group = torch.cat([pending["group"][old_idx], group[new_idx]])
        order = torch.argsort(cand_group, stable=True)
        cand_group = cand_group[order]
        cand_reward = torch.cat([pending["reward"][old_idx], reward[new_idx]])[order]
        cand_done = torch.cat([torch.zeros_like(old_idx, dtype=torch.bool), done[new_idx]])[order]
        cand_terminal = torch.cat([torch.zeros_like(old_idx, dtype=torch.bool), terminal[new_idx]])[order]
        cand_source = torch.cat([-1 - old_idx, new_idx])[order]

        # Episode segments: a new one starts where the group changes or after a done.
        count = cand_group.numel()
        start = torch.ones(count, dtype=torch.bool)
        start[1:] = (cand_group[1:] != cand_group[:-1]) | cand_done[:-1]
        last = torch.ones(count, dtype=torch.bool)
        last[:-1] = start[1:]
        segment = torch.cumsum(start, 0) - 1
        seg_done = cand_done[last]
        seg_terminal = cand_terminal[last]
        resolved = seg_done[segment]

        # Returns of the finished segments (a segment's last row is done); truncated ones are closed by
        # the reward floor's tail value, or get no bound.
        values = cand_reward.clone()
        if self.reward_floor is not None:
            tail = self.gamma * self.reward_floor / (1.0 - self.gamma)
            values = values + (last & ~cand_terminal).to(values.dtype) * tail
        discounts = (~last).to(values.dtype) * self.gamma
        returns = discounted_suffix_sum(values[resolved], discounts[resolved])
        if self.reward_floor is None:
            returns = torch.where(seg_terminal[segment][resolved], returns, -math.inf)

        source = cand_source[resolved]
        is_new = source >= 0
        bound[source[is_new]] = returns[is_new]
        self._fill_storage(buffer, -1 - source[~is_new], returns[~is_new])

        # New pending: untouched stored rows, unfinished tails of ended groups, new rows of other groups.
        keep_old = ~old_sel
        tail_source = cand_source[~resolved]  # only new rows can be unfinished here
        keep_new = torch.zeros(num_rows, dtype=torch.bool)
        keep_new[~new_sel] = True
        keep_new[tail_source] = True
        keep_new_idx = keep_new.nonzero().squeeze(-1)
        for name, value in zip(_PENDING_FIELDS, (group, reward, address, write_id)):
            self._pending[name] = torch.cat([pending[name][keep_old], value[keep_new_idx]])

    def _fill_storage(self, buffer: ReplayBuffer, pending_idx: torch.Tensor, returns: torch.Tensor) -> None:
        """Writes bounds of stored rows in place, skipping slots that now hold newer data."""
        if not pending_idx.numel():
            return
        bound_col, id_col = self._columns(buffer)
        address = self._pending["address"][pending_idx]
        alive = id_col[address] == self._pending["write_id"][pending_idx]
        bound_col[address[alive]] = returns[alive].to(bound_col.dtype)

    def _forget_overwritten(self, capacity_rows: int) -> None:
        """Drops pending rows that newer data has overwritten: the state never outgrows the storage."""
        if self.num_pending <= capacity_rows:
            return
        alive = self._pending["write_id"] >= self._next_write_id - capacity_rows
        for name in _PENDING_FIELDS:
            self._pending[name] = self._pending[name][alive]

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(gamma={self.gamma}, reward_key={self.reward_key}, "
            f"bound_key={self.bound_key}, reward_floor={self.reward_floor}, pending={self.num_pending})"
        )


def _inverse_order(transform: Transform) -> list[Transform]:
    """The transforms of a (nested) Compose in the order their ``inv`` runs on write."""
    if isinstance(transform, Compose):
        return [t for child in reversed(list(transform.transforms)) for t in _inverse_order(child)]
    return [transform]
