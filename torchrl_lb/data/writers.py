"""Round-robin writers that fill the lb-DR bound of each stored transition once its episode ends.

They do the bookkeeping of :class:`~torchrl_lb.DiscountedReturnToGo` (which installs them with
:meth:`~torchrl_lb.DiscountedReturnToGo.attach`) where TorchRL itself decides where rows land: inside
:meth:`~torchrl.data.ReplayBuffer.extend`'s write lock, on the rows as stored (after every write-time
transform), from the indices the round-robin writer returns. Rows of unfinished episodes are remembered by
``(storage address, slot generation)``; a slot whose generation moved on (ring-buffer wrap-around, ``empty()``,
another buffer sharing the storage) holds other data and is never back-filled.
"""
from __future__ import annotations

import math
import threading
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data.replay_buffers.writers import RoundRobinWriter, TensorDictRoundRobinWriter

from torchrl_lb.transforms.discounting import (
    ADDRESS,
    GENERATION,
    GROUP,
    NUM_KEYS,
    SEQUENCE,
    BATCH_FLOOR_ABOVE_TERMINATION,
    BATCH_NON_FINITE_REWARD,
    narrow_down,
    place_new_rows,
    resolve_batch,
    truncated_returns,
    write_live,
)

if TYPE_CHECKING:
    from torchrl_lb.transforms.return_to_go import DiscountedReturnToGo

__all__ = ["ReturnToGoWriter", "TensorDictReturnToGoWriter"]

_STATE_FILE = "return_to_go.pt"


class ReturnToGoWriter(RoundRobinWriter):
    """A :class:`~torchrl.data.RoundRobinWriter` that stores the discounted return-to-go lower bound.

    Made by :meth:`DiscountedReturnToGo.attach <torchrl_lb.DiscountedReturnToGo.attach>`, which gives it its
    settings (``spec``). Each ``extend``/``add``:

    1. reads the rows as they are about to be stored and resolves, in one compiled pass, every episode that
       ends in them (:func:`~torchrl_lb.transforms.discounting.resolve_batch`);
    2. writes the rows with their bound (``-inf`` while the episode goes on) through the round-robin writer,
       which returns the slots it used and stamps their generations (``track_generations=True``);
    3. back-fills the bounds of earlier rows whose episode just ended, in slots whose generation is unchanged.

    Everything runs inside the buffer's write lock, so concurrent ``extend`` calls and a prefetching sampler
    see each batch and its back-fill as one step. The unfinished episodes are part of :meth:`state_dict` and
    of :meth:`dumps`, hence of the buffer's.

    Rows of one trajectory (or env, without trajectory ids) must reach the buffer in time order: one writer
    thread or collector per trajectory, as TorchRL's collectors do.
    """

    #: After this many transitions closed without a bound, on a task that has never terminated and without a
    #: ``reward_floor``, warn (once) that the bound does nothing there.
    unbounded_warning_after: int = 10_000

    def __init__(self, spec: DiscountedReturnToGo, *, compilable: bool = False) -> None:
        super().__init__(compilable=compilable, track_generations=True)
        self.spec = spec
        self._lock = threading.Lock()
        self._column_ready = False  # the storage is known to hold the bound column
        self._layout: tuple[torch.Size, torch.Size, torch.dtype] | None = None  # row, reward shape, bound dtype
        self._warned_positions = False
        # For the one warning about a task that never terminates: kept across end_episodes() and empty().
        self._num_unbounded, self._seen_termination, self._warned_unbounded = 0, False, False
        self._reset_bookkeeping()

    # ---------------------------------------------------------------- state
    def _reset_bookkeeping(self) -> None:
        # Rows stored whose episode has not ended: keys (group, sequence, address, generation) and rewards,
        # sorted by group, each episode in time order.
        self._pending_keys = np.zeros((0, NUM_KEYS), dtype=np.int64)
        self._pending_rewards = np.zeros(0, dtype=np.float64)
        self._next_sequence = 0
        self._grouping: str | None = None  # "trajectory" or "position" while rows are pending
        self._num_envs: int | None = None  # envs followed by position

    def _bookkeeping_state(self) -> dict[str, Any]:
        return {
            "pending_keys": torch.from_numpy(self._pending_keys.copy()),
            "pending_rewards": torch.from_numpy(self._pending_rewards.copy()),
            "next_sequence": self._next_sequence,
            "grouping": self._grouping or "",
            "num_envs": -1 if self._num_envs is None else self._num_envs,
            "layout": [] if self._layout is None else
            [list(self._layout[0]), list(self._layout[1]), str(self._layout[2]).removeprefix("torch.")],
        }

    def _load_bookkeeping(self, state: dict[str, Any] | None) -> None:
        """Restores the unfinished episodes; ``None`` (a buffer saved before the bound was added) leaves none,
        so the rows stored then keep no bound."""
        self._reset_bookkeeping()
        self._column_ready = False
        if state is None:
            return
        missing = {"pending_keys", "pending_rewards", "next_sequence", "grouping", "num_envs"} - set(state)
        if missing:
            raise ValueError(f"Corrupt return-to-go writer state: missing {sorted(missing)}.")
        keys, rewards = state["pending_keys"], state["pending_rewards"]
        if (keys.dtype != torch.int64 or keys.ndim != 2 or keys.shape[1] != NUM_KEYS
                or rewards.shape != keys.shape[:1]):
            raise ValueError(
                f"Corrupt return-to-go writer state: pending keys of shape {tuple(keys.shape)} ({keys.dtype}) and "
                f"rewards of shape {tuple(rewards.shape)}; expected [N, {NUM_KEYS}] int64 and [N]."
            )
        self._pending_keys = keys.cpu().numpy().copy()
        self._pending_rewards = rewards.cpu().numpy().astype(np.float64)
        self._next_sequence = int(state["next_sequence"])
        self._grouping = state["grouping"] or None
        self._num_envs = None if int(state["num_envs"]) < 0 else int(state["num_envs"])
        layout = state.get("layout") or []
        if layout:  # what end_episodes needs before the next write
            self._layout = (torch.Size(layout[0]), torch.Size(layout[1]), getattr(torch, layout[2]))

    def state_dict(self) -> dict[str, Any]:
        with self._lock:
            return {**super().state_dict(), "return_to_go": self._bookkeeping_state()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        with self._lock:
            super().load_state_dict(state_dict)
            self._load_bookkeeping(state_dict.get("return_to_go"))

    def dumps(self, path) -> None:
        with self._lock:
            super().dumps(path)
            torch.save(self._bookkeeping_state(), Path(path) / _STATE_FILE)

    def loads(self, path) -> None:
        with self._lock:
            super().loads(path)
            file = Path(path) / _STATE_FILE
            self._load_bookkeeping(torch.load(file, weights_only=True) if file.exists() else None)

    def _empty(self, empty_write_count: bool = True) -> None:
        with self._lock:
            super()._empty(empty_write_count=empty_write_count)
            self._reset_bookkeeping()

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state.pop("_lock", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        self._lock = threading.Lock()

    @property
    def num_pending(self) -> int:
        """How many stored transitions still wait for their episode to end."""
        return len(self._pending_rewards)

    # ---------------------------------------------------------------- writes
    def extend(self, data: TensorDictBase) -> torch.Tensor:
        if not isinstance(data, TensorDictBase):
            raise TypeError(f"DiscountedReturnToGo writes TensorDict batches, got {type(data).__name__}.")
        if data.ndim == 0:
            raise ValueError("extend() needs a batch dimension; use add() for a single transition.")
        with self._lock:
            return self._write(data, data.shape[1:], super().extend)

    def add(self, data: TensorDictBase) -> int | torch.Tensor:
        if not isinstance(data, TensorDictBase):
            raise TypeError(f"DiscountedReturnToGo writes TensorDicts, got {type(data).__name__}.")
        with self._lock:
            return self._write(data, data.shape, super().add)

    def write_at(self, index, data) -> torch.Tensor:
        raise TypeError(
            "DiscountedReturnToGo follows episodes through the round-robin cursor; writing at explicit indices "
            "(consuming samplers, write_at) is not supported."
        )

    def _write(self, data: TensorDictBase, row_shape: torch.Size, write) -> int | torch.Tensor:
        """Resolves the episodes ending in ``data``, writes it with its bounds, back-fills earlier rows.

        ``row_shape`` is the shape of one stored item (``[T]`` for ``[N, T]`` batches, ``[]`` for flat ones).
        """
        spec = self.spec
        num_rows, row_size = data.numel(), row_shape.numel()
        if num_rows == 0:
            return write(data)
        reward_entry, reward, done, terminated, truncated, starts = _read_steps(spec, data, num_rows)
        group, grouping = self._groups(data)
        first = self._next_sequence
        floor_value = math.nan if spec.reward_floor is None else spec.reward_floor / (1.0 - spec.gamma)
        dtype = torch.float64 if reward_entry.dtype == torch.float64 else torch.float32
        (status, terminated_any, bound, ended_keys, ended_bounds, pending_keys, pending_rewards,
         num_unbounded) = resolve_batch(
            self._pending_keys, self._pending_rewards, group, np.argsort(group, kind="stable"), first, reward, done,
            terminated, truncated, starts, spec.gamma, floor_value,
            spec.reward_floor is not None and spec.reward_floor > 0,
        )
        if status == BATCH_NON_FINITE_REWARD:
            raise ValueError("DiscountedReturnToGo: the batch has NaN or infinite rewards; nothing was written.")
        if status == BATCH_FLOOR_ABOVE_TERMINATION:
            raise ValueError(
                f"DiscountedReturnToGo: reward_floor={spec.reward_floor} > 0, but an episode terminated in this "
                "batch. After a termination every reward is 0, below the floor, so the floor would over-estimate "
                "the value of truncated episodes. Use reward_floor <= 0 on tasks that terminate; nothing was "
                "written."
            )
        # Everything is validated; from here on the batch is accepted.
        feature_shape = reward_entry.shape[data.ndim:]
        if dtype == torch.float32:
            bound = narrow_down(bound)  # rounded toward -inf: narrowing never raises a bound
        data.set(spec.bound_key, torch.from_numpy(bound).to(reward_entry.device).view(reward_entry.shape))
        self._prepare_column(row_shape, feature_shape, dtype)
        try:
            index = write(data)
        except BaseException:
            # Whatever the storage kept of this batch, its episodes now have a gap: their earlier rows keep no
            # bound rather than one stitched across it.
            self._drop_groups(np.unique(group))
            raise
        self._column_ready = True
        self._layout = (row_shape, feature_shape, dtype)

        # Where this batch landed, and the generation of each slot, for its rows whose episode goes on.
        if len(pending_keys) > len(self._pending_keys) - len(ended_keys):
            slots = torch.as_tensor(index, dtype=torch.long).reshape(-1)
            generations = self.generations_of(slots).numpy(force=True)
            overwritten = len(slots) - self._storage.max_size
            if overwritten > 0:
                generations[:overwritten] = -1  # overwritten within this very batch
            place_new_rows(pending_keys, first, slots.numpy(force=True), generations, row_size)
        self._fill(ended_keys, ended_bounds, *self._layout)
        self._pending_keys, self._pending_rewards = pending_keys, pending_rewards
        self._next_sequence = first + num_rows
        self._grouping = grouping if len(pending_rewards) else None
        self._forget_overwritten(row_size)
        self._count_unbounded(num_unbounded, terminated_any)
        return index

    def end_episodes(self) -> None:
        """Closes every unfinished episode as truncated (e.g. before the collector's envs are reset): their
        transitions keep ``-inf``, or get the ``reward_floor`` bound, and nothing is left pending."""
        with self._lock:
            spec = self.spec
            if spec.reward_floor is not None and self.num_pending and self._layout is not None:
                floor_value = spec.reward_floor / (1.0 - spec.gamma)
                returns = truncated_returns(self._pending_keys, self._pending_rewards, spec.gamma, floor_value)
                self._fill(self._pending_keys, returns, *self._layout)
            self._reset_bookkeeping()  # nothing pending: sequence numbers may start again

    # ---------------------------------------------------------------- helpers
    def _groups(self, data: TensorDictBase) -> tuple[np.ndarray, str]:
        """One id per row (the trajectory id, or the env's position when there is none), and which."""
        spec, shape = self.spec, data.shape
        traj = None if spec.traj_key is None else data.get(spec.traj_key, None)
        grouping = "trajectory" if traj is not None else "position"
        if self._grouping is not None and grouping != self._grouping and self.num_pending:
            raise ValueError(
                f"DiscountedReturnToGo had unfinished episodes followed by {self._grouping}, and this batch "
                f"{'has' if traj is not None else 'lacks'} trajectory ids ({spec.traj_key}): the two kinds of ids "
                "cannot be matched, so it was refused. Write every batch with trajectory ids, or none."
            )
        if traj is not None:
            if traj.numel() != shape.numel():
                raise ValueError(
                    f"DiscountedReturnToGo expects one trajectory id per transition under {spec.traj_key}, got "
                    f"shape {tuple(traj.shape)} for a batch of shape {tuple(shape)}."
                )
            return _host(traj, np.int64), grouping
        if len(shape) > 2:
            raise ValueError(
                f"DiscountedReturnToGo follows episodes by position when the data has no trajectory ids "
                f"({spec.traj_key}), which needs [T] or [num_envs, T] batches; got {tuple(shape)}, whose "
                "layout it cannot tell. Add trajectory ids (TorchRL collectors write them), or reshape."
            )
        if not self._warned_positions:
            self._warned_positions = True
            warnings.warn(
                f"DiscountedReturnToGo: no trajectory ids ({spec.traj_key}) in the data; following episodes by "
                "position: env i must be row i of every [num_envs, T] batch, and a flat batch is one env.",
                stacklevel=6,
            )
        steps = shape[-1] if len(shape) else 1
        num_envs = shape.numel() // max(steps, 1)
        if self._num_envs is not None and num_envs != self._num_envs and self.num_pending:
            raise ValueError(
                f"DiscountedReturnToGo follows episodes by position (no {spec.traj_key} in the data) and had "
                f"{self._num_envs} envs with unfinished episodes, but this batch has {num_envs}. Keep the same "
                "[num_envs, T] layout, or add trajectory ids."
            )
        self._num_envs = num_envs
        return np.repeat(np.arange(num_envs, dtype=np.int64), steps), grouping

    def _prepare_column(self, row_shape: torch.Size, feature_shape: torch.Size, dtype: torch.dtype) -> None:
        """Makes sure the storage holds the bound column before rows are written with it.

        A storage filled before the bound was added (e.g. restored from an older checkpoint) lacks it, and
        TorchRL's tensor storage would create it filled with 0.0, which over-estimates with negative rewards:
        it is created here with ``-inf`` (no bound) in every slot.
        """
        storage, key = self._storage, self.spec.bound_key
        if self._column_ready or not storage.initialized:
            return
        if key not in storage.get(slice(0, 1)).keys(True, True):
            shape = (storage.max_size, *row_shape, *feature_shape)
            storage.set(torch.arange(storage.max_size), TensorDict(
                {key: torch.full(shape, -math.inf, dtype=dtype)}, batch_size=shape[:1 + len(row_shape)],
                device=_device(storage),
            ), set_cursor=False)
            if key not in storage.get(slice(0, 1)).keys(True, True):
                raise RuntimeError(
                    f"DiscountedReturnToGo: this {type(storage).__name__} was filled without the bound column "
                    f"{key!r} (e.g. restored from a checkpoint made before the bound was added) and cannot add "
                    "one (memory-mapped files are fixed once written). Start from an empty buffer, or copy the "
                    "rows into a new one."
                )
        self._column_ready = True

    def _fill(self, keys: np.ndarray, bounds: np.ndarray, row_shape: torch.Size, feature_shape: torch.Size,
              dtype: torch.dtype) -> None:
        """Writes ``bounds`` into the stored rows ``keys`` whose slot still holds them (same generation)."""
        if not len(keys):
            return
        row_size = row_shape.numel()
        generations = self.generations_of(torch.from_numpy(keys[:, ADDRESS] // row_size)).numpy(force=True)
        values = bounds if dtype == torch.float64 else narrow_down(bounds)
        # A view of the stored column (TorchRL's own ReplayBuffer.set_at_ writes through the same view).
        column = self._storage.get(slice(None)).get(self.spec.bound_key)
        if column.device.type == "cpu" and column.is_contiguous():
            write_live(column.view(-1).numpy(), keys, values, generations)
            return
        live = torch.from_numpy((generations == keys[:, GENERATION]) & (keys[:, GENERATION] >= 0))
        slots, within = keys[live.numpy(), ADDRESS] // row_size, keys[live.numpy(), ADDRESS] % row_size
        index = torch.from_numpy(slots)
        if len(row_shape):
            index = (index, *(torch.from_numpy(i) for i in np.unravel_index(within, tuple(row_shape))))
        patch = torch.from_numpy(values[live.numpy()]).view(len(slots), *feature_shape)
        self._storage.set(index, TensorDict({self.spec.bound_key: patch}, batch_size=[len(slots)]),
                          set_cursor=False)

    def _drop_groups(self, groups: np.ndarray) -> None:
        """Forgets the unfinished episodes of ``groups``: their stored rows keep ``-inf``."""
        keep = ~np.isin(self._pending_keys[:, GROUP], groups)
        self._pending_keys, self._pending_rewards = self._pending_keys[keep], self._pending_rewards[keep]

    def _forget_overwritten(self, row_size: int) -> None:
        """Drops pending rows whose slot now holds other data, and the older rows of their episodes (whose
        return would need the dropped rewards): the state never outgrows the storage."""
        if self.num_pending <= self._storage.max_size * row_size:
            return
        keys = self._pending_keys
        slots = torch.from_numpy(keys[:, ADDRESS] // row_size)
        dead = self.generations_of(slots).cpu().numpy() != keys[:, GENERATION]
        starts = np.flatnonzero(np.diff(keys[:, GROUP], prepend=keys[0, GROUP] - 1))
        position = np.arange(len(keys))
        last_dead = np.maximum.reduceat(np.where(dead, position, -1), starts)
        keep = position > np.repeat(last_dead, np.diff(starts, append=len(keys)))
        self._pending_keys, self._pending_rewards = keys[keep], self._pending_rewards[keep]

    def _count_unbounded(self, num_unbounded: int, terminated: bool) -> None:
        self._num_unbounded += num_unbounded
        self._seen_termination |= terminated
        if (not self._warned_unbounded and not self._seen_termination and self.spec.reward_floor is None
                and self._num_unbounded >= self.unbounded_warning_after):
            self._warned_unbounded = True
            warnings.warn(
                f"DiscountedReturnToGo: {self._num_unbounded} transitions have been stored and closed without a "
                "bound, and no episode has terminated: every episode so far ended by truncation (a time limit), "
                "whose return-to-go is not a lower bound. On a task that never terminates (Pendulum, HalfCheetah) "
                "the bound does nothing unless you pass reward_floor= (a known minimum reward, which closes each "
                "truncated tail with r_min / (1 - gamma)).",
                stacklevel=2,
            )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(cursor={int(self._cursor)}, pending={self.num_pending})"


class TensorDictReturnToGoWriter(ReturnToGoWriter, TensorDictRoundRobinWriter):
    """:class:`ReturnToGoWriter` for tensordict buffers: also writes each row's ``"index"``, as
    :class:`~torchrl.data.TensorDictRoundRobinWriter` does (the default writer of ``TensorDictReplayBuffer``)."""


def _read_steps(spec: DiscountedReturnToGo, data: TensorDictBase, num_rows: int) -> tuple:
    """The reward entry and flat host views of the reward, done, terminated, truncated and episode-start
    entries (the last three empty when absent), each checked to hold one value per row."""
    reward_entry = data.get(spec.read_reward_key, None)
    if reward_entry is None:
        raise KeyError(
            f"DiscountedReturnToGo: reward key {spec.read_reward_key} not found in the batch "
            f"(keys: {sorted(map(str, data.keys(True, True)))})."
        )
    done = data.get(spec.done_key, None)
    if done is None:
        raise KeyError(f"DiscountedReturnToGo: done key {spec.done_key} not found in the batch.")
    terminated = data.get(spec.terminated_key, None)
    truncated = data.get(spec.truncated_key, None) if terminated is None else None
    starts = None if spec.init_key is None else data.get(spec.init_key, None)
    flat = []
    for name, value in (("reward", reward_entry), ("done", done), ("terminated", terminated),
                        ("truncated", truncated), ("init", starts)):
        if value is None:
            flat.append(_ABSENT)
            continue
        if value.numel() != num_rows:
            raise ValueError(
                f"DiscountedReturnToGo expects one {name} per transition: got shape {tuple(value.shape)} for a "
                f"batch of shape {tuple(data.shape)}."
            )
        if value.dtype == torch.bfloat16 or value.dtype == torch.float16:
            value = value.float()  # NumPy has no bfloat16; the kernel reads float32 exactly
        flat.append(value.numpy(force=True).reshape(-1))
    reward, done, terminated, truncated, starts = flat
    return reward_entry, reward, done.astype(bool, copy=False), terminated.astype(bool, copy=False), \
        truncated.astype(bool, copy=False), starts.astype(bool, copy=False)


#: An absent optional entry, for the kernel.
_ABSENT = np.zeros(0, dtype=bool)


def _host(value: torch.Tensor, dtype: type) -> np.ndarray:
    """A flat host NumPy array of a per-row entry (a view when it is already on the CPU with that dtype)."""
    return value.numpy(force=True).reshape(-1).astype(dtype, copy=False)


def _device(storage) -> torch.device | None:
    device = getattr(storage, "device", None)
    return device if isinstance(device, torch.device) else None
