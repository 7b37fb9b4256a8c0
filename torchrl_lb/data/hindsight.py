"""Hindsight relabelling that knows how far the relabelled goal is: the goal-distance bound (lb-GD).

If a transition's goal is replaced by the goal achieved ``d`` steps later in the same episode, the stored
actions reach it within ``d`` steps, so in a deterministic episodic task with -1/0 rewards its value is at least
``-(1 - gamma^d) / (1 - gamma)`` (paper, Section 3.1.1); with 0/1 rewards at least ``gamma^d``.
"""

from __future__ import annotations

import math
import threading
import weakref
from pathlib import Path
from typing import Any, Callable, Literal, NamedTuple

import torch
from tensordict import TensorDict, TensorDictBase, unravel_key
from tensordict.utils import NestedKey
from torchrl.data import TensorDictReplayBuffer
from torchrl.data.replay_buffers import PrioritizedSampler, SampleUnit, Sequence
from torchrl.data.replay_buffers.storages import Storage, TensorStorage
from torchrl.data.replay_buffers.writers import RoundRobinWriter

from torchrl_lb._keys import BOUND_KIND_GOAL, BOUND_KIND_KEY, BOUND_KIND_NONE, BOUND_KIND_RETURN, LOWER_BOUND_KEY
from torchrl_lb._rounding import round_down_to

__all__ = ["HindsightReplayBuffer", "goal_distance_bound", "OFFSET_KEY"]

#: Per-row bookkeeping written with each transition: its episode, its step and how many of the episode's
#: transitions (itself included) follow it in storage.
EPISODE_KEY = ("_hindsight", "episode")
STEP_KEY = ("_hindsight", "step")
STEPS_LEFT_KEY = ("_hindsight", "steps_left")
#: Written at sample time: the offset ``d`` to the relabelled goal, 0 on rows that keep their goal.
OFFSET_KEY = ("_hindsight", "offset")

RewardFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


class _Goals(NamedTuple):
    """The relabelling of a batch, as drawn from storage: rows ``her`` of the batch get ``goal``, the achieved
    goal ``offset`` steps later; ``steps`` is the distance their goal bound uses (``offset``, or with ``tight``
    the first step within reach)."""

    her: torch.Tensor
    offset: torch.Tensor
    goal: torch.Tensor
    steps: torch.Tensor


#: Per thread, the buffers sampling now (by ``id``) and the goals drawn for the batch each one is sampling.
_SAMPLING = threading.local()


#: Relative error allowed for the float64 formulas below, which avoid cancellation (``expm1``, ``log1p``): far
#: above their few float64 roundings, far below float32's resolution.
_GOAL_BOUND_MARGIN = 2.0**-40


def goal_distance_bound(
    steps: torch.Tensor, gamma: float, rewards: str = "-1/0", dtype: torch.dtype = torch.float32
) -> torch.Tensor:
    """The value of reaching a goal within ``steps`` (>= 1) steps: ``-(1 - gamma^d)/(1 - gamma)`` for -1/0
    rewards, ``gamma^d`` for 0/1 rewards; computed in float64, lowered by a margin that covers its rounding,
    and rounded toward ``-inf`` into ``dtype``, so that it is never above the exact value."""
    if rewards not in ("-1/0", "0/1"):
        raise ValueError(f"rewards must be '-1/0' or '0/1', got {rewards!r}.")
    gamma = float(gamma)
    # log(gamma) without cancellation: gamma - 1 is exact for gamma in [0.5, 1] (Sterbenz)
    log_gamma = math.log1p(gamma - 1.0) if gamma >= 0.5 else math.log(gamma) if gamma > 0 else -math.inf
    exponent = steps.to(torch.float64) * log_gamma
    if rewards == "-1/0":  # -(1 - gamma^d) / (1 - gamma), with 1 - gamma^d = -expm1(d log gamma)
        value = torch.expm1(exponent) / (1.0 - gamma)
    else:
        value = torch.exp(exponent)
    lowered = value - value.abs() * _GOAL_BOUND_MARGIN - 2.0**-1000
    return round_down_to(lowered, dtype)


class HindsightReplayBuffer(TensorDictReplayBuffer):
    """A replay buffer that relabels a share of each sample with future achieved goals, and bounds them.

    TorchRL's :class:`~torchrl.data.HERReplayBuffer` relabels rewards only: it does not recompute termination,
    does not expose the offset ``d`` to the new goal, finds episodes by scanning the whole storage after each
    write and assumes each episode is stored contiguously. This buffer keeps the same arguments and makes that
    last assumption true: rows are held back until their episode ends and each episode is then written in one
    piece, in time order (as OpenAI's HER stores whole episodes), with its bookkeeping. Sampling then finds
    the goal ``d`` steps ahead by slot arithmetic, with no scan.

    At sample time a share ``her_ratio`` of the batch (exactly ``round(her_ratio * B)`` rows) gets the
    achieved goal of the state ``d`` steps later, ``d`` uniform in ``1..`` the episode's last stored step:

    - its ``goal_key`` (root and ``"next"``) becomes that goal and its reward ``reward_fn(next achieved goal,
      new goal)``;
    - with ``episodic=True`` it terminates exactly when the new goal is reached (an original terminal whose
      new goal is not reached is not terminal);
    - its bound (``bound_key``) becomes the goal-distance bound when ``goal_bound`` is set (``tight=True``:
      with the first step ``k <= d`` at which the stored trajectory is within reach of the new goal), else
      ``-inf``: a stored return-to-go belongs to the original goal and never survives relabelling.

    ``bound_kind_key`` tells the estimator which bound each row carries (none / return / goal), for the
    paper's per-kind diagnostics.

    Args:
        reward_fn: ``(achieved_goal, desired_goal) -> reward``, vectorised over leading dims (the env's own
            ``compute_reward``; see :func:`torchrl_lb.envs.goal_reward_fn`).
        gamma: the loss's discount (for the goal bound).

    Keyword Args:
        her_ratio: share of each batch to relabel, in ``[0, 1]``. Defaults to 0.8.
        goal_bound: write the goal-distance bound on relabelled rows (lb-GD). Defaults to ``False`` (HER).
        tight: use the first step within reach of the new goal instead of ``d``. Defaults to ``False``.
        rewards: ``"-1/0"`` (Fetch, Pioneer) or ``"0/1"``: which bound formula, and which reward means success.
        episodic: recompute termination of relabelled rows. Defaults to ``True``.
        goal_key, achieved_goal_key: as in ``HERReplayBuffer``. The goal ``d`` steps ahead is read from
            ``("next", achieved_goal_key)`` of the transition ``d - 1`` steps ahead.
        traj_key: the collector's trajectory ids, which group rows into episodes (a done row, or a row
            flagged by ``init_key``, also starts a new one).
        reward_key, done_key, terminated_key, truncated_key, bound_key, bound_kind_key: the keys used.
        **kwargs: for :class:`~torchrl.data.TensorDictReplayBuffer` (storage, sampler, sample_unit, collate_fn,
            pin_memory, prefetch, transform, batch_size, ...). The storage must be a 1-D ``TensorStorage`` with a
            round-robin writer.

    Sampling is TorchRL's own (``TensorDictReplayBuffer._sample``: sample units, slot generations,
    ``collate_fn``, ``pin_memory``, prefetching): the relabelling hooks into it through two of its public
    arguments. The buffer's sample unit (a wrapper of the one given, if any) draws the relabelling from the stored
    rows at the final indices, inside the buffer's sampling locks, so no concurrent ``extend`` (e.g. during
    prefetching) can change the goals it looks up; its ``collate_fn`` (a wrapper of the one given) writes the
    relabelled entries into the batch before the given ``collate_fn`` and before any sample-time transform, which
    therefore sees the new goal (e.g. a ``CatTensors`` of observation and goal). Each record of a batch is
    relabelled on its own, whatever sampler or sample unit chose it.
    """

    def __init__(
        self,
        reward_fn: RewardFn,
        gamma: float,
        *,
        her_ratio: float = 0.8,
        goal_bound: bool = False,
        tight: bool = False,
        rewards: Literal["-1/0", "0/1"] = "-1/0",
        episodic: bool = True,
        goal_key: NestedKey = "desired_goal",
        achieved_goal_key: NestedKey = "achieved_goal",
        traj_key: NestedKey = ("collector", "traj_ids"),
        init_key: NestedKey | None = "is_init",
        reward_key: NestedKey = ("next", "reward"),
        done_key: NestedKey = ("next", "done"),
        terminated_key: NestedKey = ("next", "terminated"),
        truncated_key: NestedKey = ("next", "truncated"),
        bound_key: NestedKey = LOWER_BOUND_KEY,
        bound_kind_key: NestedKey = BOUND_KIND_KEY,
        **kwargs,
    ) -> None:
        if not 0.0 <= her_ratio <= 1.0:
            raise ValueError(f"her_ratio must be in [0, 1], got {her_ratio}.")
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {gamma}.")
        if rewards not in ("-1/0", "0/1"):
            raise ValueError(f"rewards must be '-1/0' or '0/1', got {rewards!r}.")
        if tight and not goal_bound:
            raise ValueError("tight=True refines the goal bound: it needs goal_bound=True.")
        if goal_bound and not episodic:
            raise ValueError(
                "The goal-distance bound assumes an episodic task (the value is 0 once the goal is reached); "
                "without termination at success, what follows the goal can cost more. Use episodic=True."
            )
        sample_unit = kwargs.pop("sample_unit", None)
        if sample_unit is not None and not isinstance(sample_unit, SampleUnit):
            raise TypeError(f"sample_unit must be a SampleUnit instance, got {type(sample_unit).__name__}.")
        if isinstance(sample_unit, Sequence) and isinstance(kwargs.get("sampler"), PrioritizedSampler):
            raise NotImplementedError(
                "HindsightReplayBuffer wraps its sample unit, and TorchRL reduces the priorities of a Sequence "
                "unit's windows to their anchors only when the buffer's own unit is a Sequence: use a "
                "non-prioritized sampler with a Sequence sample unit."
            )
        super().__init__(
            sample_unit=_RelabelUnit(self, sample_unit),
            collate_fn=_RelabelCollate(self, kwargs.pop("collate_fn", None)),
            **kwargs,
        )
        if not isinstance(self._storage, TensorStorage) or self._storage.ndim != 1:
            raise ValueError("HindsightReplayBuffer needs a 1-D TensorStorage (LazyTensorStorage, LazyMemmapStorage).")
        if not isinstance(self._writer, RoundRobinWriter):
            raise ValueError("HindsightReplayBuffer needs a RoundRobinWriter: episodes are found by slot arithmetic.")
        self.reward_fn = reward_fn
        self.gamma = float(gamma)
        self.her_ratio = float(her_ratio)
        self.goal_bound = goal_bound
        self.tight = tight
        self.rewards = rewards
        self.success_reward = 0.0 if rewards == "-1/0" else 1.0
        self.episodic = episodic
        self.goal_key = unravel_key(goal_key)
        self.achieved_goal_key = unravel_key(achieved_goal_key)
        self.traj_key = unravel_key(traj_key)
        self.init_key = None if init_key is None else unravel_key(init_key)
        self.reward_key = unravel_key(reward_key)
        self.done_key = unravel_key(done_key)
        self.terminated_key = unravel_key(terminated_key)
        self.truncated_key = unravel_key(truncated_key)
        self.bound_key = unravel_key(bound_key)
        self.bound_kind_key = unravel_key(bound_kind_key)
        self._pending: TensorDictBase | None = None  # rows of episodes that have not ended yet
        self._next_episode = 0

    # ------------------------------------------------------------------ write
    @property
    def num_pending(self) -> int:
        """Rows held back until their episode ends."""
        return 0 if self._pending is None else self._pending.shape[0]

    def extend(self, data: TensorDictBase, *, update_priority: bool | None = None) -> torch.Tensor:
        """Holds ``data`` back until each row's episode ends, then writes whole episodes; returns the storage
        indices written by this call (rows of this and of earlier calls, in the order written).

        An episode ends at a done row. A trajectory is also closed, and written as it stands, when a later row
        of it is flagged ``init_key`` (a reset without a done) or when it is missing from ``data``: TorchRL
        collectors yield every env in every batch, so its env was reset to a new trajectory.
        """
        if not isinstance(data, TensorDictBase):
            raise TypeError(f"HindsightReplayBuffer stores TensorDicts, got {type(data).__name__}.")
        if data.batch_size.numel() == 0:  # TensorDict.numel() is max(1, n)
            return torch.zeros(0, dtype=torch.long)
        data = data.reshape(-1)
        for key in (self.traj_key, self.done_key):
            if key not in data.keys(True):
                raise KeyError(f"HindsightReplayBuffer needs {key!r} in every batch (a TorchRL collector writes it).")
        rows = data if self._pending is None else torch.cat([self._pending, data])
        num_old = rows.shape[0] - data.shape[0]
        position = torch.arange(rows.shape[0])
        trajs, traj_of_row = torch.unique(rows[self.traj_key].reshape(-1), return_inverse=True)
        # A row is ready once a later (or its own) row of the same trajectory ends the episode: a done row,
        # or the row before a reset.
        ends = rows[self.done_key].reshape(-1).clone()
        if self.init_key is not None and self.init_key in rows.keys(True):
            ends |= _last_before_reset(traj_of_row, rows[self.init_key].reshape(-1))
        last_end = torch.full((trajs.numel(),), -1).scatter_reduce(0, traj_of_row[ends], position[ends], "amax")
        ready = position <= last_end[traj_of_row]
        # Trajectories absent from this batch were cut by a collector reset: write them as they stand.
        present = torch.zeros(trajs.numel(), dtype=torch.bool)
        present[traj_of_row[num_old:]] = True
        ready |= ~present[traj_of_row]
        self._pending = rows[~ready] if not bool(ready.all()) else None
        return self._write_episodes(rows[ready], update_priority=update_priority)

    def add(self, data: TensorDictBase) -> torch.Tensor:
        """One transition: held back like any other (see :meth:`extend`)."""
        return self.extend(data.unsqueeze(0))

    def __setitem__(self, index, value) -> None:
        raise RuntimeError("HindsightReplayBuffer slots cannot be overwritten: write whole episodes with extend().")

    def end_episodes(self) -> torch.Tensor:
        """Writes every held-back episode as it stands (e.g. before the collector's envs are reset, or to
        sample them now): relabelling then goes up to each one's latest step."""
        pending, self._pending = self._pending, None
        if pending is None:
            return torch.zeros(0, dtype=torch.long)
        return self._write_episodes(pending)

    def _write_episodes(self, rows: TensorDictBase, update_priority: bool | None = None) -> torch.Tensor:
        if rows.shape[0] == 0:
            return torch.zeros(0, dtype=torch.long)
        # Trajectories contiguous, each in arrival (= time) order, and ordered by their first row: the layout
        # follows the order rows arrived in, not the ids' values, which TorchRL's multi-process collectors hand
        # out in whatever order their workers ask (a sort by id made those runs irreproducible).
        order = torch.sort(_first_row_of_trajectory(rows[self.traj_key].reshape(-1)), stable=True).indices
        rows = rows[order]
        traj = rows[self.traj_key].reshape(-1)
        # An episode starts where the trajectory id changes, after a done row, or at an InitTracker reset.
        first = torch.ones_like(traj, dtype=torch.bool)
        first[1:] = (traj[1:] != traj[:-1]) | rows[self.done_key].reshape(-1)[:-1]
        if self.init_key is not None and self.init_key in rows.keys(True):
            first |= rows[self.init_key].reshape(-1)
        episode_of_row = torch.cumsum(first, 0) - 1
        starts = torch.nonzero(first).squeeze(-1)
        lengths = torch.diff(starts, append=torch.tensor([traj.numel()]))
        step = torch.arange(traj.numel()) - starts[episode_of_row]
        rows.set(EPISODE_KEY, self._next_episode + episode_of_row)
        rows.set(STEP_KEY, step)
        rows.set(STEPS_LEFT_KEY, lengths[episode_of_row] - step)
        self._next_episode += int(starts.numel())
        index = super().extend(rows, update_priority=update_priority)
        self._check_contiguous(index, rows.shape[0])
        return index

    def _check_contiguous(self, index: torch.Tensor, num_rows: int) -> None:
        index = torch.as_tensor(index).reshape(-1)
        capacity = self._storage.max_size
        if index.numel() != num_rows or (index.numel() > 1 and not bool(((index.diff() % capacity) == 1).all())):
            raise RuntimeError(
                "HindsightReplayBuffer wrote an episode to non-consecutive slots (or a transform dropped rows, "
                "as MultiStepTransform does); relabelling needs each episode in consecutive slots."
            )

    # ------------------------------------------------------------------ read
    def _sample(self, batch_size: int) -> tuple[TensorDictBase, dict]:
        # TorchRL's own sampling, with this buffer marked as sampling in this thread: its sample unit then draws
        # the goals of the batch (inside the locks), and its collate_fn relabels the rows read from storage.
        sampling = _sampling()
        if id(self) in sampling:
            raise RuntimeError("HindsightReplayBuffer.sample was called again while sampling, in the same thread.")
        sampling[id(self)] = None
        try:
            return super()._sample(batch_size)
        finally:
            del sampling[id(self)]

    def set_storage(self, storage: Storage, collate_fn: Callable | None = None) -> Storage:
        """As :meth:`~torchrl.data.ReplayBuffer.set_storage`, keeping the relabelling in ``collate_fn``."""
        if not isinstance(storage, TensorStorage) or storage.ndim != 1:
            raise ValueError("HindsightReplayBuffer needs a 1-D TensorStorage (LazyTensorStorage, LazyMemmapStorage).")
        return super().set_storage(storage, collate_fn=_RelabelCollate(self, collate_fn))

    def _draw_goals(self, index: torch.Tensor | tuple, storage: Storage) -> _Goals | None:
        """Which rows of the batch at ``index`` (its final storage indices) get which goal: the part of the
        relabelling that reads other stored rows, so it runs inside the sampling locks. ``None``: no row."""
        if isinstance(index, tuple):
            if len(index) != 1:
                raise RuntimeError("HindsightReplayBuffer samples 1-D batches of transitions.")
            index = index[0]
        stored = storage.get(slice(None))  # views of the stored rows (the lookups below gather)
        index = torch.as_tensor(index, device=stored.device)
        if index.ndim != 1:
            raise RuntimeError("HindsightReplayBuffer samples 1-D batches of transitions.")
        size, device = index.numel(), stored.device
        num_her = round(self.her_ratio * size)
        if num_her == 0:
            return None
        # Drawn on the CPU (the same numbers whatever the storage's device), then moved.
        her = torch.randperm(size)[:num_her].to(device)
        rows = index[her]
        steps_left = stored[STEPS_LEFT_KEY][rows].reshape(-1)
        offset = torch.floor(torch.rand(num_her).to(device) * steps_left).long() + 1  # d, uniform in 1..steps_left
        goal_rows = (rows + offset - 1) % storage.max_size
        episode, step = stored[EPISODE_KEY], stored[STEP_KEY]
        if not (
            torch.equal(episode[goal_rows], episode[rows]) and torch.equal(step[goal_rows], step[rows] + offset - 1)
        ):
            raise RuntimeError("Hindsight goal lookup left its episode: the storage was changed outside extend().")
        next_achieved = stored[unravel_key(("next", self.achieved_goal_key))]
        goal = next_achieved[goal_rows]
        steps = offset
        if self.goal_bound and self.tight:
            steps = self._first_reach(next_achieved, rows, offset, goal)
        return _Goals(her, offset, goal, steps)

    def _relabel(self, data: TensorDictBase, goals: _Goals | None) -> None:
        """Writes the drawn goals into the batch ``data`` as read from storage: goal, reward, termination, bound,
        offset and bound kind."""
        size, device = data.shape[0], data.device
        has_bound = self.bound_key in data.keys(True)
        kind = torch.where(
            torch.isfinite(data[self.bound_key].reshape(-1))
            if has_bound
            else torch.zeros(size, dtype=torch.bool, device=device),
            BOUND_KIND_RETURN,
            BOUND_KIND_NONE,
        ).to(torch.int8)
        offsets = torch.zeros(size, dtype=torch.long, device=device)
        if goals is None:
            data.set(OFFSET_KEY, offsets)
            data.set(self.bound_kind_key, kind)
            return
        her, goal = goals.her, goals.goal
        num_her = her.numel()
        offsets[her] = goals.offset
        data.set(OFFSET_KEY, offsets)
        achieved = data[unravel_key(("next", self.achieved_goal_key))][her]
        reward = self.reward_fn(achieved, goal).reshape(num_her)
        for key in (self.goal_key, unravel_key(("next", self.goal_key))):
            _set_rows(data, key, her, goal)
        _set_rows(data, self.reward_key, her, reward)
        if self.episodic:
            reached = reward == self.success_reward
            truncated = torch.zeros_like(reached)
            if self.truncated_key in data.keys(True):
                truncated = data[self.truncated_key].reshape(-1)[her] & ~reached
                _set_rows(data, self.truncated_key, her, truncated)
            _set_rows(data, self.terminated_key, her, reached)
            _set_rows(data, self.done_key, her, reached | truncated)
        if self.goal_bound:
            self._check_rewards(reward)
            bound = goal_distance_bound(goals.steps, self.gamma, self.rewards, dtype=torch.float64)
            kind[her] = BOUND_KIND_GOAL
        else:
            bound = torch.full((num_her,), -torch.inf, device=device)
            kind[her] = BOUND_KIND_NONE
        if not has_bound:  # shaped like the reward, as DiscountedReturnToGo writes it
            data.set(self.bound_key, torch.full_like(data[self.reward_key], -torch.inf, dtype=torch.float32))
        column = data[self.bound_key]
        _set_rows(data, self.bound_key, her, round_down_to(bound.to(device), column.dtype))
        data.set(self.bound_kind_key, kind)

    def _check_rewards(self, reward: torch.Tensor) -> None:
        """Refuses relabelled rewards outside the two values the goal bound's formula assumes: a ``reward_fn``
        of the other convention (-1/0 against 0/1) would make the bound of a row worth <= 0 positive."""
        failure = -1.0 if self.rewards == "-1/0" else 0.0
        if not bool(((reward == self.success_reward) | (reward == failure)).all()):
            seen = torch.unique(reward.detach().float().cpu())[:6].tolist()
            raise ValueError(
                f"HindsightReplayBuffer(rewards={self.rewards!r}) bounds relabelled rows by the value of reaching "
                f"their goal with {self.rewards} rewards, but reward_fn returned {seen}: the bound would not bound "
                "those rows. Pass the rewards= convention reward_fn follows."
            )

    def _first_reach(self, next_achieved, rows: torch.Tensor, offset: torch.Tensor, goal: torch.Tensor):
        """The first ``k`` in ``1..d`` at which the stored trajectory's achieved goal already earns the success
        reward for ``goal`` (``k = d`` at the latest: that is where the goal comes from)."""
        width = int(offset.max())
        ahead = torch.arange(width, device=rows.device)
        # past the episode's end (masked below) the look-ahead may leave the stored rows: clamp it in
        slots = ((rows[:, None] + ahead) % self._storage.max_size).clamp_max(len(self._storage) - 1)
        achieved = next_achieved[slots]  # [n, width, goal_dim]
        reached = self.reward_fn(achieved, goal[:, None].expand_as(achieved)).reshape(slots.shape)
        reached = (reached == self.success_reward) & (ahead < offset[:, None])
        reached[torch.arange(rows.numel(), device=rows.device), offset - 1] = True
        return reached.to(torch.int8).argmax(dim=1) + 1  # argmax returns the first maximum

    # ------------------------------------------------------------------ state
    def _hindsight_state(self) -> dict:
        return {
            "next_episode": self._next_episode,
            "pending": None if self._pending is None else self._pending.to_dict(),
        }

    def _load_hindsight_state(self, state: dict) -> None:
        self._next_episode = int(state["next_episode"])
        pending = state["pending"]
        self._pending = None if pending is None else TensorDict(pending).auto_batch_size_(batch_dims=1)

    def state_dict(self) -> dict:
        state = super().state_dict()
        state["_hindsight"] = self._hindsight_state()
        return state

    def load_state_dict(self, state_dict: dict) -> None:
        state_dict = dict(state_dict)
        hindsight = state_dict.pop("_hindsight", None)
        super().load_state_dict(state_dict)
        if hindsight is not None:
            self._load_hindsight_state(hindsight)

    def dumps(self, path) -> None:
        super().dumps(path)
        torch.save(self._hindsight_state(), Path(path) / "hindsight.pt")

    def loads(self, path) -> None:
        super().loads(path)
        self._load_hindsight_state(torch.load(Path(path) / "hindsight.pt", weights_only=True))

    def empty(self, *args, **kwargs) -> None:
        super().empty(*args, **kwargs)
        self._pending = None


def _sampling() -> dict[int, tuple[_Goals | None] | None]:
    """This thread's buffers that are sampling now (see :meth:`HindsightReplayBuffer._sample`)."""
    if not hasattr(_SAMPLING, "buffers"):
        _SAMPLING.buffers = {}
    return _SAMPLING.buffers


class _BufferHook:
    """A hook of a :class:`HindsightReplayBuffer`, holding it by weak reference (the buffer holds the hook), and
    pickled with it (a weak reference cannot be)."""

    def __init__(self, buffer: HindsightReplayBuffer) -> None:
        self._buffer = weakref.ref(buffer)

    def __getstate__(self) -> dict[str, Any]:
        return {**vars(self), "_buffer": self._buffer()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._buffer = weakref.ref(state["_buffer"])


class _RelabelUnit(_BufferHook, SampleUnit):
    """The buffer's sample unit: ``unit`` (if any), then the relabelling of the rows at the final indices.

    TorchRL calls it inside the buffer's sampling locks, before the rows are read; the goals drawn wait in this
    thread's sampling state for :class:`_RelabelCollate`. Outside :meth:`HindsightReplayBuffer._sample`
    (a direct ``expand`` call) it relabels nothing.
    """

    def __init__(self, buffer: HindsightReplayBuffer, unit: SampleUnit | None) -> None:
        super().__init__(buffer)
        self.unit = unit

    def expand(
        self, index: torch.Tensor | tuple, info: dict[str, Any], storage: Storage
    ) -> tuple[torch.Tensor | tuple, dict[str, Any]]:
        if self.unit is not None:
            index, info = self.unit.expand(index, info, storage)
        buffer, sampling = self._buffer(), _sampling()
        if buffer is not None and id(buffer) in sampling:
            sampling[id(buffer)] = (buffer._draw_goals(index, storage),)
        return index, info

    def __repr__(self) -> str:
        return f"{type(self).__name__}(unit={self.unit!r})"


class _RelabelCollate(_BufferHook):
    """The buffer's ``collate_fn``: relabels the batch being sampled (the rows as read from storage) with the goals
    drawn for it, then applies ``collate_fn`` (if any). Reads outside sampling (``rb[index]``) pass unchanged."""

    def __init__(self, buffer: HindsightReplayBuffer, collate_fn: Callable | None) -> None:
        super().__init__(buffer)
        self.collate_fn = collate_fn

    def __call__(self, data: Any) -> Any:
        buffer, sampling = self._buffer(), _sampling()
        if buffer is not None and id(buffer) in sampling:
            drawn, sampling[id(buffer)] = sampling[id(buffer)], None
            if drawn is None:
                raise RuntimeError(
                    "HindsightReplayBuffer's sample unit did not run before its collate_fn: the "
                    "batch could not be relabelled."
                )
            if not isinstance(data, TensorDictBase) or data.ndim != 1:
                raise RuntimeError(
                    "HindsightReplayBuffer samples 1-D TensorDict batches of transitions, got "
                    f"{type(data).__name__} of shape {getattr(data, 'shape', None)}."
                )
            buffer._relabel(data, drawn[0])
        return data if self.collate_fn is None else self.collate_fn(data)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(collate_fn={self.collate_fn!r})"


def _first_row_of_trajectory(traj: torch.Tensor) -> torch.Tensor:
    """For each row, the position of the first row with its trajectory id."""
    trajs, traj_of_row = torch.unique(traj, return_inverse=True)
    position = torch.arange(traj.numel())
    first = torch.full((trajs.numel(),), traj.numel()).scatter_reduce(0, traj_of_row, position, "amin")
    return first[traj_of_row]


def _last_before_reset(traj_of_row: torch.Tensor, init: torch.Tensor) -> torch.Tensor:
    """Marks, for each row flagged ``init``, the latest earlier row of the same trajectory (which then ends
    its episode): rows of one trajectory are in time order but need not be adjacent."""
    ends = torch.zeros_like(init)
    if not bool(init.any()):
        return ends
    position = torch.arange(init.numel())
    for_init = torch.nonzero(init).squeeze(-1)
    # latest earlier row of the same trajectory: per trajectory, rows sorted by position
    order = torch.argsort(traj_of_row * init.numel() + position)
    rank = torch.empty_like(order)
    rank[order] = position
    previous = order[(rank[for_init] - 1).clamp_min(0)]
    valid = (rank[for_init] > 0) & (traj_of_row[previous] == traj_of_row[for_init])
    ends[previous[valid]] = True
    return ends


def _set_rows(data: TensorDictBase, key: NestedKey, rows: torch.Tensor, values: torch.Tensor) -> None:
    """Writes ``values`` into ``data[key]`` (a 1-D batch) at ``rows``, keeping the stored shape and dtype."""
    current = data[key].clone()
    current.reshape(current.shape[0], -1)[rows] = values.reshape(rows.numel(), -1).to(current.dtype)
    data.set(key, current)
