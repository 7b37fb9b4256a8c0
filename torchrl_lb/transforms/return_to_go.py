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

The transform keeps the rows of unfinished episodes (group, write id, reward) on the host. On each write one
compiled pass (:func:`~torchrl_lb.transforms.discounting.resolve_episodes`) merges the new rows in and
computes the returns of the episodes that ended; a second one (``write_bounds``) writes those of stored rows
into the storage, checking each slot's write id first.
"""
from __future__ import annotations

import math
import sys
import warnings
import weakref
from typing import Any

import numpy as np
import torch
from tensordict import NestedKey, TensorDictBase, unravel_key
from torchrl.data.replay_buffers import ReplayBuffer
from torchrl.data.replay_buffers.storages import TensorStorage
from torchrl.data.replay_buffers.writers import RoundRobinWriter
from torchrl.envs.transforms import Compose, MultiStepTransform, Transform

from torchrl_lb._keys import LOWER_BOUND_KEY, WRITE_ID_KEY
from torchrl_lb.transforms.discounting import WRITE_ID, resolve_episodes, truncated_returns, write_bounds

__all__ = ["DiscountedReturnToGo"]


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
    An episode ends where ``done`` or ``terminated`` is set. A row flagged by ``init_key`` (TorchRL's
    :class:`~torchrl.envs.InitTracker`) starts a new one: an unfinished episode before it in the same
    trajectory or env (e.g. after a collector reset, or a resumed run whose collector was not restored) is
    closed as truncated, so no return is ever stitched across a reset.

    Args:
        gamma (float): the discount of the loss, in ``[0, 1)``.

    Keyword Args:
        reward_key (NestedKey): the one-step reward. Defaults to ``("next", "reward")``. Next to a
            :class:`~torchrl.envs.MultiStepTransform` the one-step reward it keeps aside
            (``("next", "original_reward")``) is read instead.
        done_key (NestedKey): end of an episode. Defaults to ``("next", "done")``.
        terminated_key (NestedKey): true termination, which ends the episode's return even without ``done``
            (for Atari: end of life). Defaults to ``("next", "terminated")``; if absent,
            ``done & ~truncated`` (or ``done``) is used.
        truncated_key (NestedKey): end by time limit. Defaults to ``("next", "truncated")``.
        traj_key (NestedKey or None): trajectory ids. Defaults to ``("collector", "traj_ids")``; ``None``
            always follows episodes by position.
        init_key (NestedKey or None): marks the first step of an episode. Defaults to ``"is_init"``.
        bound_key (NestedKey): where the bound is written. Defaults to :data:`torchrl_lb.LOWER_BOUND_KEY`.
        reward_floor (float, optional): a known minimum reward ``r_min``. If given, truncated episodes also
            get the bound ``partial return + gamma^L * r_min / (1 - gamma)`` (``L`` steps from ``t`` to the
            truncation, inclusive). ``0`` gives the paper's bound for non-negative rewards (Section 3.2). It is
            valid only if no future reward can be below ``r_min``: an episode that can terminate yields 0
            afterwards, so for episodic tasks ``r_min`` must be ``<= 0``.

    The buffer must use a 1-D :class:`~torchrl.data.replay_buffers.TensorStorage` (``LazyTensorStorage``,
    ``LazyMemmapStorage``), a round-robin writer and ``dim_extend=0``: the defaults of ``ReplayBuffer``,
    ``TensorDictReplayBuffer`` and ``TensorDictPrioritizedReplayBuffer``. One instance serves one buffer.
    Storage slots carry a write id (:data:`torchrl_lb.WRITE_ID_KEY`), checked before every back-fill (TorchRL's
    opt-in ``track_generations`` would do too, but it is off by default and process-local).
    The pending episodes are part of the transform's ``state_dict``, which the buffer's
    ``state_dict``/``dumps`` include; restore the collector with the buffer so that trajectory ids go on.
    Next to a :class:`~torchrl.envs.MultiStepTransform`, list this transform first,
    ``Compose(DiscountedReturnToGo(g), MultiStepTransform(n, g))``: a ``Compose`` inverts in reverse, so the
    return is computed on the rows as they are stored. (TorchRL's MultiStep then writes ``[N, T - n]`` on
    the first call and ``[N, T]`` later, which a 1-D storage of ``[N, T]`` items refuses: use ``[T]``
    batches there.)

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
        init_key: NestedKey | None = "is_init",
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
        self.init_key = None if init_key is None else unravel_key(init_key)
        self.bound_key = unravel_key(bound_key)
        self.reward_floor = None if reward_floor is None else float(reward_floor)
        self._buffer_ref: weakref.ref | None = None
        self._bound_caller: int | None = None  # id() of the Compose that runs this transform
        self._checked_transforms: tuple[int, ...] = ()  # the buffer's transforms when last checked
        self._warned_positions = False
        self._read_reward_key = self.reward_key
        self._reset_state()

    # ------------------------------------------------------------------ state
    def _reset_state(self) -> None:
        # Rows written whose episode has not ended: (group, write id) and reward, sorted by group, each
        # episode in time order.
        self._pending_keys = np.zeros((0, 2), dtype=np.int64)
        self._pending_rewards = np.zeros(0, dtype=np.float64)
        self._next_write_id = 0
        self._num_envs: int | None = None  # envs followed by position (no trajectory ids)
        self._last_write: tuple[int, int, int, int] | None = None  # (first addr, first id, last addr, last id)

    def _reset_state_keeping_ids(self) -> None:
        next_write_id = self._next_write_id
        self._reset_state()
        self._next_write_id = next_write_id  # ids stay unique, so stale slots never match

    def get_extra_state(self) -> dict[str, Any]:
        """The pending episodes, so that a buffer restored from ``state_dict``/``dumps`` loses nothing."""
        return {
            "pending_keys": torch.from_numpy(self._pending_keys.copy()),
            "pending_rewards": torch.from_numpy(self._pending_rewards.copy()),
            "next_write_id": self._next_write_id,
            "num_envs": -1 if self._num_envs is None else self._num_envs,
            "last_write": list(self._last_write) if self._last_write is not None else [],
        }

    def set_extra_state(self, state: dict[str, Any]) -> None:
        missing = {"pending_keys", "pending_rewards", "next_write_id", "num_envs", "last_write"} - set(state)
        if missing:
            raise ValueError(f"Corrupt DiscountedReturnToGo state: missing {sorted(missing)}.")
        keys, rewards = state["pending_keys"], state["pending_rewards"]
        if keys.dtype != torch.int64 or keys.ndim != 2 or keys.shape[1] != 2 or rewards.shape != keys.shape[:1]:
            raise ValueError(
                f"Corrupt DiscountedReturnToGo state: pending keys of shape {tuple(keys.shape)} ({keys.dtype}) "
                f"and rewards of shape {tuple(rewards.shape)}; expected [N, 2] int64 and [N]."
            )
        self._pending_keys = keys.cpu().numpy().copy()
        self._pending_rewards = rewards.cpu().numpy().astype(np.float64)
        self._next_write_id = int(state["next_write_id"])
        self._num_envs = None if int(state["num_envs"]) < 0 else int(state["num_envs"])
        last_write = state["last_write"]
        self._last_write = tuple(int(v) for v in last_write) if len(last_write) else None

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state["_buffer_ref"] = state["_bound_caller"] = None  # re-bound on first use
        return state

    def end_episodes(self) -> None:
        """Closes every unfinished episode as truncated, e.g. before the collector's envs are reset.

        Their transitions keep ``-inf``, or get the ``reward_floor`` bound, and nothing is left pending.
        """
        buffer = None if self._buffer_ref is None else self._buffer_ref()
        if self.reward_floor is not None and self.num_pending and buffer is not None:
            floor_value = self.reward_floor / (1.0 - self.gamma)
            returns = truncated_returns(self._pending_keys, self._pending_rewards, self.gamma, floor_value)
            row_size = buffer._storage._storage.batch_size[1:].numel()
            capacity_rows = buffer._storage.max_size * row_size
            offset = buffer._writer._cursor * row_size - self._next_write_id
            self._fill_storage(buffer, self._pending_keys[:, WRITE_ID], returns, offset, capacity_rows)
        self._reset_state_keeping_ids()

    @property
    def num_pending(self) -> int:
        """How many stored transitions still wait for their episode to end."""
        return len(self._pending_rewards)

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
        if tensordict is None:  # an earlier transform (e.g. MultiStepTransform) holds the batch back
            return None
        if not isinstance(tensordict, TensorDictBase):
            raise TypeError(f"DiscountedReturnToGo writes TensorDict batches, got {type(tensordict).__name__}.")
        buffer = self._bound_buffer()
        batch_shape = tensordict.batch_size
        num_rows = batch_shape.numel()
        if num_rows == 0:
            return tensordict
        self._check_last_write(buffer)
        reward_entry, reward, end_code, starts = self._read_steps(tensordict, num_rows)
        group = self._groups(tensordict, batch_shape)
        row_size = batch_shape[1:].numel() if len(batch_shape) > 1 else 1
        capacity_rows = buffer._storage.max_size * row_size
        # Where the round-robin writer will put the rows (a [N, T] batch is N items of T rows).
        first_address = buffer._writer._cursor * row_size
        first_id = self._next_write_id
        write_id = np.arange(first_id, first_id + num_rows)

        # Everything is validated; from here on the batch is accepted and state may change.
        self._unstamp(buffer, first_address, num_rows, capacity_rows)
        floor_value = math.nan if self.reward_floor is None else self.reward_floor / (1.0 - self.gamma)
        bound, old_id, old_bound, self._pending_keys, self._pending_rewards = resolve_episodes(
            self._pending_keys, self._pending_rewards, np.column_stack((group, write_id)), reward, end_code,
            starts, np.argsort(group, kind="stable"), self.gamma, floor_value,
        )
        self._fill_storage(buffer, old_id, old_bound, first_address - first_id, capacity_rows)
        self._last_write = (
            first_address, first_id, (first_address + num_rows - 1) % capacity_rows, first_id + num_rows - 1
        )
        self._next_write_id += num_rows
        self._forget_overwritten(capacity_rows)
        dtype = reward_entry.dtype if reward_entry.is_floating_point() else torch.get_default_dtype()
        bound_entry = torch.from_numpy(bound).to(device=reward_entry.device, dtype=dtype)
        tensordict.set(self.bound_key, bound_entry.view(reward_entry.shape))
        tensordict.set(WRITE_ID_KEY, torch.from_numpy(write_id).view(batch_shape))
        return tensordict

    # ------------------------------------------------------------- reading
    def _read_steps(
        self, tensordict: TensorDictBase, num_rows: int
    ) -> tuple[torch.Tensor, np.ndarray, np.ndarray, np.ndarray]:
        """The reward entry, flat float64 rewards, each row's end code and its episode-start flag."""
        reward_entry = tensordict.get(self._read_reward_key, None)
        if reward_entry is None:
            raise KeyError(
                f"DiscountedReturnToGo: reward key {self._read_reward_key} not found in the batch "
                f"(keys: {sorted(map(str, tensordict.keys(True, True)))})."
            )
        done = tensordict.get(self.done_key, None)
        if done is None:
            raise KeyError(f"DiscountedReturnToGo: done key {self.done_key} not found in the batch.")
        terminated = tensordict.get(self.terminated_key, None)
        truncated = tensordict.get(self.truncated_key, None) if terminated is None else None
        starts = None if self.init_key is None else tensordict.get(self.init_key, None)
        entries = {"reward": reward_entry, "done": done, "terminated": terminated, "truncated": truncated,
                   "init": starts}
        for name, value in entries.items():
            if value is not None and value.numel() != num_rows:
                raise ValueError(
                    f"DiscountedReturnToGo expects one {name} per transition: got shape "
                    f"{tuple(value.shape)} for a batch of shape {tuple(tensordict.batch_size)}."
                )
        reward = _host(reward_entry.to(torch.float64), np.float64)
        if not math.isfinite(reward.sum()):
            raise ValueError("DiscountedReturnToGo: the batch has NaN or infinite rewards; nothing was written.")
        done = _host(done, bool)
        if terminated is not None:
            terminal = _host(terminated, bool)
        else:
            terminal = done if truncated is None else done & ~_host(truncated, bool)
        # TERMINATED (2) where terminal, TRUNCATED (1) where only done, RUNNING (0) elsewhere.
        end_code = np.logical_or(done, terminal).view(np.int8) + terminal.view(np.int8)
        starts = np.zeros(num_rows, dtype=bool) if starts is None else _host(starts, bool)
        return reward_entry, reward, end_code, starts

    def _groups(self, tensordict: TensorDictBase, batch_shape: torch.Size) -> np.ndarray:
        """One id per row: the trajectory id, or the env's position when there is none."""
        num_rows = batch_shape.numel()
        traj = None if self.traj_key is None else tensordict.get(self.traj_key, None)
        if traj is not None:
            if traj.numel() != num_rows:
                raise ValueError(
                    f"DiscountedReturnToGo expects one trajectory id per transition under {self.traj_key}, "
                    f"got shape {tuple(traj.shape)} for a batch of shape {tuple(batch_shape)}."
                )
            return _host(traj, np.int64)
        if not self._warned_positions:
            self._warned_positions = True
            warnings.warn(
                f"DiscountedReturnToGo: no trajectory ids ({self.traj_key}) in the data; following episodes by "
                "position: env i must be row i of every [num_envs, T] batch, and a flat batch is one env.",
                stacklevel=4,
            )
        steps = batch_shape[-1] if len(batch_shape) else 1
        num_envs = num_rows // steps
        if self._num_envs is not None and num_envs != self._num_envs and self.num_pending:
            raise ValueError(
                f"DiscountedReturnToGo follows episodes by position (no {self.traj_key} in the data) and had "
                f"{self._num_envs} envs with unfinished episodes, but this batch has {num_envs}. Keep the "
                "same [num_envs, T] layout, or add trajectory ids."
            )
        self._num_envs = num_envs
        # Negative, so that env positions never collide with trajectory ids of other batches.
        return np.repeat(np.arange(-num_envs - 1, -1), steps)

    # ------------------------------------------------------------- storage
    def _bound_buffer(self) -> ReplayBuffer:
        """The buffer this transform back-fills, found on first use.

        The Compose running this transform is that buffer's: if another one calls later, this instance was
        handed to a second buffer, whose rows it would write into the first one's storage.
        """
        caller = sys._getframe(2).f_locals.get("self")  # _inv_call's caller
        buffer = None if self._buffer_ref is None else self._buffer_ref()
        if buffer is None:
            buffer = self._find_buffer()
            self._check_buffer(buffer)
            self._buffer_ref = weakref.ref(buffer)
            self._bound_caller = id(caller)
        elif id(caller) != self._bound_caller:
            raise RuntimeError(
                "This DiscountedReturnToGo already serves another replay buffer, whose storage it back-fills; "
                "give each buffer its own instance."
            )
        elif tuple(map(id, buffer._transform.transforms)) != self._checked_transforms:
            self._check_buffer(buffer)  # transforms were added since: check the order and reward key again
        return buffer

    def _find_buffer(self) -> ReplayBuffer:
        """The replay buffer whose ``extend``/``add`` is running this transform.

        TorchRL does not hand replay-buffer transforms their buffer, and back-filling needs its storage.
        """
        frame = sys._getframe(3)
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
        if buffer.dim_extend != 0:
            raise TypeError(f"DiscountedReturnToGo needs dim_extend=0, got {buffer.dim_extend}.")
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
        self._read_reward_key = self.reward_key
        for multi_step in (t for t in order[:position] if isinstance(t, MultiStepTransform)):
            # MultiStep rewrites the reward into an n-step sum and keeps the one-step reward aside.
            summed = [unravel_key(("next", key)) for key in multi_step.reward_keys]
            if self.reward_key in summed:
                self._read_reward_key = ("next", "original_reward")
        self._checked_transforms = tuple(map(id, buffer._transform.transforms))

    @staticmethod
    def _column(buffer: ReplayBuffer, key: NestedKey) -> np.ndarray | torch.Tensor:
        """A flat view of one stored entry: a NumPy view on the CPU, else the device tensor."""
        column = buffer._storage._storage.get(key).view(-1)
        return column.numpy() if column.device.type == "cpu" else column

    def _unstamp(self, buffer: ReplayBuffer, first_address: int, num_rows: int, capacity_rows: int) -> None:
        """Clears the write ids of the slots this batch is about to fill: if the buffer's write then fails,
        the next check sees it, whatever stale memory those slots hold."""
        if not buffer._storage.initialized:
            return
        ids = self._column(buffer, WRITE_ID_KEY)
        end = first_address + min(num_rows, capacity_rows)
        ids[first_address:min(end, capacity_rows)] = -1
        if end > capacity_rows:
            ids[: end - capacity_rows] = -1

    def _check_last_write(self, buffer: ReplayBuffer) -> None:
        """Fails loudly if the previous batch did not land where this transform predicted."""
        if self._last_write is None or not buffer._storage.initialized:
            return
        first_addr, first_id, last_addr, last_id = self._last_write
        ids = self._column(buffer, WRITE_ID_KEY)
        if last_id - first_id + 1 > len(ids):
            return  # that batch wrapped over itself
        if len(ids) <= last_addr or int(ids[first_addr]) != first_id or int(ids[last_addr]) != last_id:
            # Unfinished episodes can no longer be bounded exactly: forget them (they keep -inf).
            self._reset_state_keeping_ids()
            raise RuntimeError(
                "DiscountedReturnToGo: the previous batch was not stored where the round-robin writer would "
                "put it: its write failed, a transform after this one on write changed it, or the buffer was "
                "written to without its transforms. Unfinished episodes were dropped (no bound); this batch "
                "was not written, and later ones will be bounded again."
            )

    # -------------------------------------------------------------- bounds
    def _fill_storage(
        self, buffer: ReplayBuffer, write_id: np.ndarray, returns: np.ndarray, offset: int, capacity_rows: int
    ) -> None:
        """Writes bounds of stored rows in place, skipping slots that now hold other data."""
        if not write_id.size:
            return
        bound_col, id_col = self._column(buffer, self.bound_key), self._column(buffer, WRITE_ID_KEY)
        if isinstance(bound_col, np.ndarray) and isinstance(id_col, np.ndarray):
            write_bounds(bound_col, id_col, write_id, returns, offset, capacity_rows)
            return
        # Storage on an accelerator: the same guarded write with tensor indexing.
        address = torch.from_numpy((write_id + offset) % capacity_rows).to(id_col.device)
        alive = id_col[address] == torch.from_numpy(write_id).to(id_col.device)
        bound_col[address[alive]] = torch.from_numpy(returns).to(bound_col)[alive.to(bound_col.device)]

    def _forget_overwritten(self, capacity_rows: int) -> None:
        """Drops pending rows that newer data has overwritten: the state never outgrows the storage."""
        if self.num_pending > capacity_rows:
            alive = self._pending_keys[:, WRITE_ID] >= self._next_write_id - capacity_rows
            self._pending_keys, self._pending_rewards = self._pending_keys[alive], self._pending_rewards[alive]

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


def _host(value: torch.Tensor, dtype: type) -> np.ndarray:
    """A flat host NumPy array of a per-row entry (a view when it is already on the CPU with that dtype)."""
    return value.numpy(force=True).reshape(-1).astype(dtype, copy=False)
