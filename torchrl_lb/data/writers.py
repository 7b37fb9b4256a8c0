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
from typing import Any, Protocol

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data.replay_buffers.writers import RoundRobinWriter, TensorDictRoundRobinWriter

from torchrl_lb._keys import FLAT_ENV_KEY, WRITE_SEQUENCE_KEY
from torchrl_lb.transforms.discounting import (
    ADDRESS,
    GENERATION,
    GROUP,
    NUM_KEYS,
    SEQUENCE,
    BATCH_FLOOR_ABOVE_TERMINATION,
    BATCH_NON_FINITE_REWARD,
    BATCH_OK,
    narrow_down,
    place_new_rows,
    ResolvedBatch,
    resolve_batch,
    truncated_returns,
    write_live,
)
from torchrl_lb.transforms.multi_step import empty_windows, held_back


class ReturnToGoSettings(Protocol):
    """What the writer reads of the :class:`~torchrl_lb.DiscountedReturnToGo` that attached it: its settings and
    the hooks through which it learns of rows that other write-time transforms hold back or lose. (A protocol,
    so that the writer does not import the transform, which imports the writer.)"""

    gamma: float
    reward_floor: float | None
    floor_value: float
    bound_key: Any
    read_reward_key: Any
    done_key: Any
    terminated_key: Any
    truncated_key: Any
    init_key: Any
    traj_key: Any

    @property
    def upstream_holds_rows(self) -> bool: ...

    def made_with(self) -> dict[str, Any]: ...

    def arrived(self) -> None: ...

    def take_lost_rows(self) -> bool: ...


__all__ = ["ReturnToGoWriter", "TensorDictReturnToGoWriter"]

_STATE_FILE = "return_to_go.pt"

#: TorchRL's ``split_trajs`` marks its padding rows with ``False`` here: they belong to no episode.
_MASK_KEY = ("collector", "mask")


class ReturnToGoWriter(RoundRobinWriter):
    """A :class:`~torchrl.data.RoundRobinWriter` that stores the discounted return-to-go lower bound.

    Made by :meth:`DiscountedReturnToGo.attach <torchrl_lb.DiscountedReturnToGo.attach>`, which passes itself
    (``transform``: the settings, :class:`ReturnToGoSettings`). Each ``extend``/``add``:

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

    Every row it stores carries its sequence number under :data:`~torchrl_lb._keys.WRITE_SEQUENCE_KEY`; a row
    stored around it (``rb[i] = rows`` passes through the transform, which gives it ``-inf`` and ``-1``) is never
    back-filled. What the bound is made with (:meth:`DiscountedReturnToGo.made_with
    <torchrl_lb.DiscountedReturnToGo.made_with>`) is saved with the state, and a state made otherwise is refused
    on load.
    """

    #: After this many transitions closed without a bound, on a task that has never terminated and without a
    #: ``reward_floor``, warn (once) that the bound does nothing there.
    unbounded_warning_after: int = 10_000

    def __init__(self, transform: ReturnToGoSettings, *, compilable: bool = False) -> None:
        super().__init__(compilable=compilable, track_generations=True)
        self.transform = transform
        self._lock = threading.Lock()
        self._column_ready = False  # the storage is known to hold the bound column
        self._layout: tuple[torch.Size, torch.Size, torch.dtype] | None = None  # row, reward shape, bound dtype
        self._warned_positions = False
        # For the one warning about a task that never terminates: kept across end_episodes() and empty().
        self._num_unbounded, self._seen_termination, self._warned_unbounded = 0, False, False
        # Set when the batches contradicted the reward floor: every later write is refused with this message.
        self._refuted: str | None = None
        # Sequence numbers only grow (a slot's stored number then names one row for good).
        self._next_sequence = 0
        self._reset_bookkeeping()

    # ---------------------------------------------------------------- state
    def _reset_bookkeeping(self) -> None:
        # Rows stored whose episode has not ended: keys (group, sequence, address, generation) and rewards,
        # sorted by group, each episode in time order.
        self._pending_keys = np.zeros((0, NUM_KEYS), dtype=np.int64)
        self._pending_rewards = np.zeros(0, dtype=np.float64)
        self._grouping: str | None = None  # "trajectory" or "position" while rows are pending
        self._num_envs: int | None = None  # envs followed by position

    def _bookkeeping_state(self) -> dict[str, Any]:
        return {
            "made_with": self.transform.made_with(),
            "refuted": self._refuted or "",
            "pending_keys": torch.from_numpy(self._pending_keys.copy()),
            "pending_rewards": torch.from_numpy(self._pending_rewards.copy()),
            "next_sequence": self._next_sequence,
            "grouping": self._grouping or "",
            "num_envs": -1 if self._num_envs is None else self._num_envs,
            "layout": []
            if self._layout is None
            else [list(self._layout[0]), list(self._layout[1]), str(self._layout[2]).removeprefix("torch.")],
        }

    def _load_bookkeeping(self, state: dict[str, Any] | None) -> None:
        """Restores the unfinished episodes; ``None`` (a buffer saved before the bound was added) leaves none,
        and the rows stored then keep no bound. A state whose bounds were made with other settings (another
        gamma, reward or termination key, floor) is refused, and the bounds it brought into the storage are
        dropped."""
        self._reset_bookkeeping()
        self._column_ready = False
        if state is None:
            self._clear_columns()
            return
        made_with, expected = state.get("made_with"), self.transform.made_with()
        if made_with != expected:
            self._clear_columns()
            if made_with is None:
                reason = (
                    "it does not say what its bounds were made with (saved by an older torchrl-lb), so they "
                    "may bound another objective"
                )
            else:
                differ = [
                    f"{name}={made_with.get(name)!r} (this transform: {expected[name]!r})"
                    for name in expected
                    if made_with.get(name) != expected[name]
                ]
                reason = f"its bounds were made with {', '.join(differ)}"
            raise ValueError(
                f"DiscountedReturnToGo refuses this replay-buffer state: {reason}. Its stored bounds were set to -inf "
                "and nothing is pending. Load it into a buffer attached with the same settings, or load the rows "
                "into a buffer without the bound and attach a new DiscountedReturnToGo (rows stored before keep "
                "no bound)."
            )
        missing = {"pending_keys", "pending_rewards", "next_sequence", "grouping", "num_envs"} - set(state)
        if missing:
            raise ValueError(f"Corrupt return-to-go writer state: missing {sorted(missing)}.")
        keys, rewards = state["pending_keys"], state["pending_rewards"]
        if keys.dtype != torch.int64 or keys.ndim != 2 or keys.shape[1] != NUM_KEYS or rewards.shape != keys.shape[:1]:
            raise ValueError(
                f"Corrupt return-to-go writer state: pending keys of shape {tuple(keys.shape)} ({keys.dtype}) and "
                f"rewards of shape {tuple(rewards.shape)}; expected [N, {NUM_KEYS}] int64 and [N]."
            )
        self._next_sequence = int(state["next_sequence"])
        self._refuted = state.get("refuted") or None
        layout = state.get("layout") or []
        if layout:  # what end_episodes needs before the next write
            self._layout = (torch.Size(layout[0]), torch.Size(layout[1]), getattr(torch, layout[2]))
        if self.transform.upstream_holds_rows:
            # The rows a MultiStepTransform held back when the state was saved are not in it: the unfinished
            # episodes would go on across them. They are closed without a bound.
            return
        self._pending_keys = keys.cpu().numpy().copy()
        self._pending_rewards = rewards.cpu().numpy().astype(np.float64)
        self._grouping = state["grouping"] or None
        self._num_envs = None if int(state["num_envs"]) < 0 else int(state["num_envs"])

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

    def recover_lost(self, stamp: int, transforms: list) -> None:
        """A batch the transform let through (its rows stamped ``stamp``) never reached this writer. Stored by
        ``rb[i] = rows`` (rows with that stamp in storage), or held back by a MultiStep that says so, nothing is
        lost. Otherwise it failed on the way, in another write-time transform: the unfinished episodes are closed
        without a bound and MultiStep windows emptied, so that nothing is stitched across the lost rows."""
        with self._lock:
            if held_back(transforms):
                return
            storage = self._storage
            if storage is not None and storage.initialized and len(storage):
                sequence = storage.get(slice(None)).get(WRITE_SEQUENCE_KEY, None)
                if sequence is not None and bool((sequence == stamp).any()):
                    return
            self._reset_bookkeeping()
        empty_windows(transforms)  # the n-step recipe's MultiStep: its window may hold rows from before

    def forget_stored_bounds(self) -> None:
        """Sets the bound of every stored row to ``-inf`` and forgets the unfinished episodes (e.g. when the
        transform is attached to a buffer that already holds rows: they keep no bound)."""
        with self._lock:
            self._reset_bookkeeping()
            self._clear_columns()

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

    @property
    def storage(self):
        """The storage this writer writes (and back-fills)."""
        return self._storage

    @property
    def layout(self) -> tuple[torch.Size, torch.Size, torch.dtype] | None:
        """How stored rows hold their bound: the item's shape, the reward's trailing shape and the bound's dtype
        (``None`` before the first write)."""
        return self._layout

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

        ``row_shape`` is the shape of one stored item (``[T]`` for ``[N, T]`` batches, ``[]`` for flat ones). A
        batch that is refused, or whose write fails, leaves a gap in its episodes: their earlier rows keep no
        bound rather than one stitched across it.
        """
        if self._refuted is not None:
            raise ValueError(self._refuted)
        self.transform.arrived()
        if self.transform.take_lost_rows():  # a batch failed in another write-time transform: its rows are gone
            self._reset_bookkeeping()
        num_rows, row_size = data.batch_size.numel(), row_shape.numel()  # TensorDict.numel() is max(1, n)
        if num_rows == 0:
            return torch.zeros(0, dtype=torch.long)  # nothing to store, as TorchRL's tensordict buffers do
        group = None
        try:
            group, grouping, real = self._groups(data)
            reward_entry, reward, done, terminated, truncated, starts = _read_steps(self.transform, data, num_rows)
            if grouping == "trajectory" and len(row_shape):
                _check_rows(group, row_shape[-1], real, self.transform.traj_key)
            merged = np.argsort(group, kind="stable")
            if real is not None:
                merged = merged[real[merged]]
            resolved = self._resolve(group, merged, reward, done, terminated, truncated, starts)
        except Exception:
            self._drop_groups(None if group is None else np.unique(group))
            raise
        if resolved.status != BATCH_OK:
            self._refuse(resolved.status, group)
        bound, pending_keys, pending_rewards = resolved.bound, resolved.pending_keys, resolved.pending_rewards
        # Everything is validated; from here on the batch is accepted.
        settings, first = self.transform, self._next_sequence
        feature_shape = reward_entry.shape[data.ndim :]
        dtype = torch.float64 if reward_entry.dtype == torch.float64 else torch.float32
        if dtype == torch.float32:
            bound = narrow_down(bound)  # rounded toward -inf: narrowing never raises a bound
        device = reward_entry.device
        data.set(settings.bound_key, torch.from_numpy(bound).to(device).view(reward_entry.shape))
        data.set(WRITE_SEQUENCE_KEY, torch.arange(first, first + num_rows, device=device).view(data.batch_size))
        fresh = not self._storage.initialized
        self._prepare_columns(row_shape, feature_shape, dtype)
        try:
            index = write(data)
        except BaseException:
            self._drop_groups(np.unique(group))
            raise
        self._column_ready = True
        self._layout = (row_shape, feature_shape, dtype)
        if fresh:
            self._clear_columns(keep=index)  # the storage was just made: its other slots hold no rows yet

        # Where this batch landed, and the generation of each slot, for its rows whose episode goes on.
        if len(pending_keys) > len(self._pending_keys) - len(resolved.ended_keys):
            slots = torch.as_tensor(index, dtype=torch.long).reshape(-1)
            generations = self.generations_of(slots).numpy(force=True)
            overwritten = len(slots) - self._storage.max_size
            if overwritten > 0:
                generations[:overwritten] = -1  # overwritten within this very batch
            place_new_rows(pending_keys, first, slots.numpy(force=True), generations, row_size)
        self._fill(resolved.ended_keys, resolved.ended_bounds, *self._layout)
        self._pending_keys, self._pending_rewards = pending_keys, pending_rewards
        self._next_sequence = first + num_rows
        self._grouping = grouping if len(pending_rewards) else None
        self._forget_overwritten(row_size)
        self._count_unbounded(resolved.num_unbounded, resolved.terminated_any)
        return index

    def _resolve(self, group, merged, reward, done, terminated, truncated, starts) -> ResolvedBatch:
        """:func:`~torchrl_lb.transforms.discounting.resolve_batch` on this writer's pending rows."""
        settings = self.transform
        return ResolvedBatch(
            *resolve_batch(
                self._pending_keys,
                self._pending_rewards,
                group,
                merged,
                self._next_sequence,
                reward,
                done,
                terminated,
                truncated,
                starts,
                settings.gamma,
                settings.floor_value,
                math.nan if settings.reward_floor is None else settings.reward_floor,
            )
        )

    def _refuse(self, status: int, group: np.ndarray) -> None:
        """Raises for a batch ``resolve_batch`` refused, after dropping what it makes untrustworthy."""
        settings = self.transform
        if status == BATCH_NON_FINITE_REWARD:
            self._drop_groups(np.unique(group))
            raise ValueError(
                "DiscountedReturnToGo: the batch has NaN or infinite rewards; nothing was written, and the "
                "unfinished episodes of its trajectories were closed without a bound."
            )
        if status == BATCH_FLOOR_ABOVE_TERMINATION:
            reason = (
                f"reward_floor={settings.reward_floor} > 0, but an episode terminated. After a termination every reward "
                "is 0, below the floor, so the floor over-estimates the value of truncated episodes"
            )
        else:
            reason = f"a reward in the batch is below reward_floor={settings.reward_floor}, so the floor is no floor"
        self._refuted = (
            f"DiscountedReturnToGo: {reason}. Every bound made with it was set to -inf and nothing is pending; this "
            "transform refuses every later batch. Attach a new DiscountedReturnToGo with a true floor (<= every "
            "reward, and <= 0 on a task that can terminate), or none."
        )
        self._reset_bookkeeping()
        self._clear_columns()
        raise ValueError(self._refuted)

    def end_episodes(self) -> None:
        """Closes every unfinished episode as truncated (e.g. before the collector's envs are reset): their
        transitions keep ``-inf``, or get the ``reward_floor`` bound, and nothing is left pending."""
        with self._lock:
            settings = self.transform
            if settings.reward_floor is not None and self.num_pending and self._layout is not None:
                returns = truncated_returns(
                    self._pending_keys, self._pending_rewards, settings.gamma, settings.floor_value
                )
                self._fill(self._pending_keys, returns, *self._layout)
            self._reset_bookkeeping()

    # ---------------------------------------------------------------- helpers
    def _groups(self, data: TensorDictBase) -> tuple[np.ndarray, str, np.ndarray | None]:
        """One id per row (the trajectory id, or the env's position when there is none), which of the two, and
        which rows belong to an episode (``None``: all; TorchRL's ``split_trajs`` padding, flagged by
        ``("collector", "mask")``, belongs to none)."""
        settings, shape = self.transform, data.batch_size
        traj = None if settings.traj_key is None else data.get(settings.traj_key, None)
        grouping = "trajectory" if traj is not None else "position"
        if self._grouping is not None and grouping != self._grouping and self.num_pending:
            raise ValueError(
                f"DiscountedReturnToGo had unfinished episodes followed by {self._grouping}, and this batch "
                f"{'has' if traj is not None else 'lacks'} trajectory ids ({settings.traj_key}): the two kinds of ids "
                "cannot be matched, so it was refused. Write every batch with trajectory ids, or none."
            )
        mask = data.get(_MASK_KEY, None)
        real = None if mask is None else _host(mask, bool)
        if real is not None and len(real) != shape.numel():
            raise ValueError(
                f"DiscountedReturnToGo expects one {_MASK_KEY} flag per transition, got shape "
                f"{tuple(mask.shape)} for a batch of shape {tuple(shape)}."
            )
        if traj is not None:
            if traj.numel() != shape.numel():
                raise ValueError(
                    f"DiscountedReturnToGo expects one trajectory id per transition under {settings.traj_key}, got "
                    f"shape {tuple(traj.shape)} for a batch of shape {tuple(shape)}."
                )
            group = _host(traj, np.int64)
        else:
            group = self._positions(data, shape)
        return group, grouping, real

    def _positions(self, data: TensorDictBase, shape: torch.Size) -> np.ndarray:
        """Each row's env when the data has no trajectory ids: from :class:`~torchrl_lb.transforms.FlattenBatch`
        if it flattened the batch, else from the ``[num_envs, T]`` layout."""
        settings = self.transform
        env = data.get(FLAT_ENV_KEY, None)
        if env is not None:
            group = _host(env, np.int64)
            num_envs = int(group.max()) + 1
        else:
            if len(shape) > 2:
                raise ValueError(
                    f"DiscountedReturnToGo follows episodes by position when the data has no trajectory ids "
                    f"({settings.traj_key}), which needs [T] or [num_envs, T] batches; got {tuple(shape)}, whose "
                    "layout it cannot tell. Add trajectory ids (TorchRL collectors write them), or reshape."
                )
            steps = shape[-1] if len(shape) else 1
            num_envs = shape.numel() // max(steps, 1)
            group = np.repeat(np.arange(num_envs, dtype=np.int64), steps)
        if not self._warned_positions:
            self._warned_positions = True
            warnings.warn(
                f"DiscountedReturnToGo: no trajectory ids ({settings.traj_key}) in the data; following episodes by "
                "position: env i must be row i of every [num_envs, T] batch, and a flat batch is one env.",
                stacklevel=7,
            )
        if self._num_envs is not None and num_envs != self._num_envs and self.num_pending:
            raise ValueError(
                f"DiscountedReturnToGo follows episodes by position (no {settings.traj_key} in the data) and had "
                f"{self._num_envs} envs with unfinished episodes, but this batch has {num_envs}. Keep the same "
                "[num_envs, T] layout, or add trajectory ids."
            )
        self._num_envs = num_envs
        return group

    def _prepare_columns(self, row_shape: torch.Size, feature_shape: torch.Size, dtype: torch.dtype) -> None:
        """Makes sure the storage holds the bound and sequence columns before rows are written with them.

        A storage filled before the bound was added (e.g. restored from an older checkpoint) lacks them, and
        TorchRL's tensor storage would create them filled with 0, which over-estimates with negative rewards and
        looks like a row of the writer's: they are created here with ``-inf`` (no bound) and ``-1`` in every slot.
        """
        storage = self._storage
        if self._column_ready or not storage.initialized:
            return
        present = set(storage.get(slice(0, 1)).keys(True, True))
        if self.transform.bound_key not in present or WRITE_SEQUENCE_KEY not in present:
            rows = (storage.max_size, *row_shape)
            storage.set(
                torch.arange(storage.max_size),
                TensorDict(
                    {
                        self.transform.bound_key: torch.full((*rows, *feature_shape), -math.inf, dtype=dtype),
                        WRITE_SEQUENCE_KEY: torch.full(rows, -1, dtype=torch.long),
                    },
                    batch_size=rows,
                    device=_device(storage),
                ),
                set_cursor=False,
            )
            present = set(storage.get(slice(0, 1)).keys(True, True))
            if self.transform.bound_key not in present or WRITE_SEQUENCE_KEY not in present:
                raise RuntimeError(
                    f"DiscountedReturnToGo: this {type(storage).__name__} was filled without the bound column "
                    f"{self.transform.bound_key!r} (e.g. restored from a checkpoint made before the bound was added) and "
                    "cannot add one (memory-mapped files are fixed once written). Start from an empty buffer, or "
                    "copy the rows into a new one."
                )
        self._column_ready = True

    def _clear_columns(self, keep: torch.Tensor | int | None = None) -> None:
        """Sets the bound of every slot of the storage (but the ``keep`` slots), stored or not yet, to ``-inf``
        and its sequence number to ``-1``: a slot another writer of a shared storage counts in its length, but
        never wrote, must not be sampled with whatever its memory held."""
        storage = getattr(self, "_storage", None)
        if storage is None or not storage.initialized:
            return
        template = storage.get(slice(0, 1))
        columns = {
            key: value
            for key, value in ((self.transform.bound_key, -math.inf), (WRITE_SEQUENCE_KEY, -1))
            if key in template.keys(True, True)
        }
        if not columns:
            return
        slots = torch.ones(storage.max_size, dtype=torch.bool)
        if keep is not None:
            slots[torch.as_tensor(keep, dtype=torch.long).reshape(-1).cpu()] = False
        index = slots.nonzero().squeeze(-1)
        if not len(index):
            return
        rows = (len(index), *template.batch_size[1:])
        storage.set(
            index,
            TensorDict(
                {
                    key: torch.full(
                        (*rows, *template.get(key).shape[len(rows) :]), value, dtype=template.get(key).dtype
                    )
                    for key, value in columns.items()
                },
                batch_size=rows,
                device=_device(storage),
            ),
            set_cursor=False,
        )

    def _fill(
        self, keys: np.ndarray, bounds: np.ndarray, row_shape: torch.Size, feature_shape: torch.Size, dtype: torch.dtype
    ) -> None:
        """Writes ``bounds`` into the stored rows ``keys`` whose slot still holds them (same generation)."""
        if not len(keys):
            return
        row_size = row_shape.numel()
        generations = self.generations_of(torch.from_numpy(keys[:, ADDRESS] // row_size)).numpy(force=True)
        values = bounds if dtype == torch.float64 else narrow_down(bounds)
        # Views of the stored columns (TorchRL's own ReplayBuffer.set_at_ writes through the same views).
        stored = self._storage.get(slice(None))
        column, sequence = stored.get(self.transform.bound_key), stored.get(WRITE_SEQUENCE_KEY)
        if column.device.type == "cpu" and column.is_contiguous() and sequence.is_contiguous():
            write_live(column.view(-1).numpy(), sequence.view(-1).numpy(), keys, values, generations)
            return
        held = sequence.reshape(-1)[torch.from_numpy(keys[:, ADDRESS]).to(sequence.device)].numpy(force=True)
        live = torch.from_numpy(
            (generations == keys[:, GENERATION]) & (keys[:, GENERATION] >= 0) & (held == keys[:, SEQUENCE])
        )
        slots, within = keys[live.numpy(), ADDRESS] // row_size, keys[live.numpy(), ADDRESS] % row_size
        index = torch.from_numpy(slots)
        if len(row_shape):
            index = (index, *(torch.from_numpy(i) for i in np.unravel_index(within, tuple(row_shape))))
        patch = torch.from_numpy(values[live.numpy()]).view(len(slots), *feature_shape)
        self._storage.set(
            index, TensorDict({self.transform.bound_key: patch}, batch_size=[len(slots)]), set_cursor=False
        )

    def _drop_groups(self, groups: np.ndarray | None) -> None:
        """Forgets the unfinished episodes of ``groups`` (``None``: of every group): their stored rows keep
        ``-inf``."""
        if groups is None:
            self._reset_bookkeeping()
            return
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
        if (
            not self._warned_unbounded
            and not self._seen_termination
            and self.transform.reward_floor is None
            and self._num_unbounded >= self.unbounded_warning_after
        ):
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


def _check_rows(group: np.ndarray, steps: int, real: np.ndarray | None, traj_key) -> None:
    """Refuses a batch of ``[rows, steps]`` items in which one trajectory id spans several rows of the env dim:
    TorchRL's collectors and ``split_trajs`` never write that, but ``split_trajs`` output written without its
    ``("collector", "mask")`` does, as its padding has trajectory id 0 (which would join a real trajectory)."""
    ids = group.reshape(-1, steps)
    rows = np.broadcast_to(np.arange(ids.shape[0])[:, None], ids.shape)
    if real is not None:
        keep = real.reshape(ids.shape)
        ids, rows = ids[keep], rows[keep]
    ids, rows = ids.reshape(-1), rows.reshape(-1)
    if len(np.unique(ids)) != len(np.unique(ids * (rows.max(initial=0) + 1) + rows)):
        raise ValueError(
            f"DiscountedReturnToGo: a trajectory id ({traj_key}) spans several rows of this [rows, time] batch, "
            "which TorchRL's collectors never write (one trajectory per env row), so its episodes cannot be told "
            "apart; nothing was written. split_trajs output must keep its ('collector', 'mask'), whose padding "
            "has trajectory id 0; a time-major batch should be written flat (reshape(-1)), in time order."
        )


def _read_steps(settings: ReturnToGoSettings, data: TensorDictBase, num_rows: int) -> tuple:
    """The reward entry and flat host views of the reward, done, terminated, truncated and episode-start
    entries (the last three empty when absent), each checked to hold one value per row."""
    reward_entry = data.get(settings.read_reward_key, None)
    if reward_entry is None:
        raise KeyError(
            f"DiscountedReturnToGo: reward key {settings.read_reward_key} not found in the batch "
            f"(keys: {sorted(map(str, data.keys(True, True)))})."
        )
    done = data.get(settings.done_key, None)
    if done is None:
        raise KeyError(f"DiscountedReturnToGo: done key {settings.done_key} not found in the batch.")
    terminated = data.get(settings.terminated_key, None)
    truncated = data.get(settings.truncated_key, None) if terminated is None else None
    starts = None if settings.init_key is None else data.get(settings.init_key, None)
    flat = []
    for name, value in (
        ("reward", reward_entry),
        ("done", done),
        ("terminated", terminated),
        ("truncated", truncated),
        ("init", starts),
    ):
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
    return (
        reward_entry,
        reward,
        done.astype(bool, copy=False),
        terminated.astype(bool, copy=False),
        truncated.astype(bool, copy=False),
        starts.astype(bool, copy=False),
    )


#: An absent optional entry, for the kernel.
_ABSENT = np.zeros(0, dtype=bool)


def _host(value: torch.Tensor, dtype: type) -> np.ndarray:
    """A flat host NumPy array of a per-row entry (a view when it is already on the CPU with that dtype)."""
    return value.numpy(force=True).reshape(-1).astype(dtype, copy=False)


def _device(storage) -> torch.device | None:
    device = getattr(storage, "device", None)
    return device if isinstance(device, torch.device) else None
