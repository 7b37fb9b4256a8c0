"""Trajectory ids numbered in the order trajectories arrive, so that they depend on the collected data alone.

TorchRL's multi-process collectors draw trajectory ids from one pool shared by the workers, in whatever order
the workers happen to ask. Two runs of one config and seed then store the same rows under permuted ids, and
anything that orders rows by id draws other rows from one seed: TorchRL's ``SliceSampler(fragmented=True)``
packs the stored rows sorted by id, so the sub-trajectory methods (``td_lambda``, ``retrace``, ``opt_tight``,
``q_lb``) did not repeat themselves with worker processes, nor resume exactly.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key

__all__ = ["ArrivalOrderTrajIds"]


class ArrivalOrderTrajIds:
    """A collector ``postproc`` that renumbers the trajectory ids ``0, 1, 2, ...`` in the order trajectories
    first appear, each batch read in its flattened (row-major) order, the order the training loop writes it.

    TorchRL's multi-process collectors apply a ``postproc`` in the main process to the gathered batch (when
    they are not given a replay buffer), whose layout is fixed: worker by worker, env by env. The numbering is
    one-to-one over the whole run: a raw id keeps its number for as long as its trajectory may go on, and is
    forgotten only at its done row (after which TorchRL gives the env a new id). So everything that follows
    trajectories by id (the return-to-go, the hindsight buffer, the slice sampler) sees the same trajectories
    as before, under numbers that no longer depend on the workers' timing.

    The state (the next number and the open trajectories' numbers) goes into the run's checkpoints through
    :meth:`state_dict` and :meth:`load_state_dict`, so a resumed run numbers on as an uninterrupted one would.
    A collector reset gives every env a new trajectory: :meth:`forget_open` then drops the cut ones. (The class
    has no ``to`` on purpose: ``MultiAsyncCollector`` deep-copies a postproc that has one, and the copy's state
    would not be the one checkpointed.)

    An episode ends at a ``done_key`` row (TorchRL's ``done`` covers termination and truncation). Negative ids
    (TorchRL's padding of preempted batches) are refused: they are no trajectory.

    Args:
        traj_key: the collector's trajectory ids.
        done_key: the done flags, with as many entries as ``traj_key`` (a trailing singleton dim is fine).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> renumber = ArrivalOrderTrajIds()
        >>> batch = TensorDict({("collector", "traj_ids"): torch.tensor([[9, 9], [4, 4]]),
        ...                     ("next", "done"): torch.tensor([[[False], [True]], [[False], [False]]])}, [2, 2])
        >>> renumber(batch)["collector", "traj_ids"].tolist()
        [[0, 0], [1, 1]]
        >>> batch = TensorDict({("collector", "traj_ids"): torch.tensor([[3, 3], [4, 4]]),
        ...                     ("next", "done"): torch.zeros(2, 2, 1, dtype=torch.bool)}, [2, 2])
        >>> renumber(batch)["collector", "traj_ids"].tolist()  # 4 goes on as 1; 3 is new
        [[2, 2], [1, 1]]
    """

    def __init__(self, traj_key: NestedKey = ("collector", "traj_ids"), done_key: NestedKey = ("next", "done")):
        self.traj_key, self.done_key = unravel_key(traj_key), unravel_key(done_key)
        self.next_id = 0
        self.open_raw = torch.empty(0, dtype=torch.long)  # raw ids of trajectories that may go on, sorted
        self.open_new = torch.empty(0, dtype=torch.long)  # their numbers

    def __call__(self, data: TensorDictBase) -> TensorDictBase:
        raw = data.get(self.traj_key)
        flat = raw.reshape(-1).long()
        done = data.get(self.done_key).reshape(-1).bool()
        if done.numel() != flat.numel():
            raise ValueError(f"{self.done_key} has {done.numel()} entries for {flat.numel()} trajectory ids.")
        if flat.numel() and int(flat.min()) < 0:
            raise ValueError("Negative trajectory ids (TorchRL's padding of preempted batches) are no trajectory.")
        ids, id_of_row = torch.unique(flat, return_inverse=True)  # sorted
        first_row = torch.full_like(ids, flat.numel()).scatter_reduce(0, id_of_row, torch.arange(flat.numel()), "amin")
        # Ids that go on from earlier batches keep their numbers; the others are numbered by first appearance.
        where = torch.searchsorted(self.open_raw, ids).clamp(max=max(self.open_raw.numel() - 1, 0))
        known = (self.open_raw[where] == ids) if self.open_raw.numel() else torch.zeros_like(ids, dtype=torch.bool)
        numbers = torch.empty_like(ids)
        numbers[known] = self.open_new[where[known]]
        fresh = (~known).nonzero().squeeze(-1)
        fresh = fresh[torch.argsort(first_row[fresh])]
        numbers[fresh] = torch.arange(self.next_id, self.next_id + fresh.numel())
        self.next_id += fresh.numel()
        # The trajectories of this batch stay open unless they ended here; those not in this batch stay as they were.
        ended = torch.zeros_like(ids, dtype=torch.bool)
        ended[id_of_row[done]] = True
        elsewhere = ~torch.isin(self.open_raw, ids)
        open_raw = torch.cat([self.open_raw[elsewhere], ids[~ended]])
        open_new = torch.cat([self.open_new[elsewhere], numbers[~ended]])
        order = torch.argsort(open_raw)
        self.open_raw, self.open_new = open_raw[order], open_new[order]
        data.set(self.traj_key, numbers[id_of_row].reshape(raw.shape).to(raw.dtype))
        return data

    def forget_open(self) -> None:
        """Drops the open trajectories, all cut by a collector reset (their envs start new ones, with new ids)."""
        self.open_raw, self.open_new = self.open_raw[:0], self.open_new[:0]

    def state_dict(self) -> dict[str, Any]:
        return {
            "next_id": torch.tensor(self.next_id),
            "open_raw": self.open_raw.clone(),
            "open_new": self.open_new.clone(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.next_id = int(state["next_id"])
        self.open_raw, self.open_new = state["open_raw"].long().clone(), state["open_new"].long().clone()
