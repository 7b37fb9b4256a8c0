"""Tensordict keys shared by the transforms that make bounds and the estimator that uses them."""

from __future__ import annotations

#: Where a transition's lower bound ``f`` of the optimal value lives, shaped like the reward.
#: ``-inf`` means "no bound known": ``max(f, y) = y`` leaves the Bellman target unchanged.
LOWER_BOUND_KEY = "lower_bound"

#: A copy of the stored action made at sample time, for methods that need ``Q(s, a)`` or ``pi(a | s)`` of the
#: action actually taken: TorchRL's ``DQNLoss`` overwrites ``"action"`` with the greedy one before its
#: estimator sees the batch.
STORED_ACTION_KEY = "stored_action"

#: Which bound a sampled transition carries, for per-kind diagnostics (the paper's Figures 5 and 7):
#: written at sample time by :class:`~torchrl_lb.data.HindsightReplayBuffer`.
BOUND_KIND_KEY = "lower_bound_kind"
BOUND_KIND_NONE, BOUND_KIND_RETURN, BOUND_KIND_GOAL = 0, 1, 2
BOUND_KIND_NAMES = {BOUND_KIND_RETURN: "return", BOUND_KIND_GOAL: "goal"}

#: Stored with every row that :class:`~torchrl_lb.data.ReturnToGoWriter` writes: the row's sequence number in the
#: writer's bookkeeping, or ``-1`` for a row stored around it (``rb[i] = rows``). A back-fill lands only in a
#: slot that still holds the row it was computed for.
WRITE_SEQUENCE_KEY = ("_return_to_go", "sequence")

#: Written by :class:`~torchrl_lb.transforms.FlattenBatch` on ``[num_envs, T]`` batches that carry no trajectory
#: ids: each row's env, which the flattened rows would otherwise lose (the return-to-go follows episodes by it).
FLAT_ENV_KEY = ("_flatten_batch", "env")
