"""The one factory of transition batches for the tests, in the layout TorchRL's collectors write."""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict

from torchrl_lb import LOWER_BOUND_KEY


def _column(values: Any, shape: torch.Size, dtype: torch.dtype, trailing: bool = True) -> torch.Tensor:
    tensor = torch.as_tensor(values, dtype=dtype).reshape(shape)
    return tensor.unsqueeze(-1) if trailing else tensor


def transitions(
    terminated: Any,
    reward: Any = None,
    *,
    truncated: Any = None,
    done: Any = None,
    traj_ids: Any = None,
    step_count: Any = None,
    is_init: Any = None,
    observation: Any = None,
    next_observation: Any = None,
    action: Any = None,
    bound: Any = None,
    steps_to_next_obs: Any = None,
    root_flags: bool = False,
    reward_dtype: torch.dtype = torch.float32,
    terminated_key: str = "terminated",
    entries: dict[str, Any] | None = None,
    next_entries: dict[str, Any] | None = None,
) -> TensorDict:
    """A batch shaped like ``terminated`` (``[N]`` or ``[envs, steps]``): the ``("next", ...)`` reward and
    flags (``done = terminated | truncated`` unless given; ``truncated`` all False unless given), each with a
    trailing dim of 1 as TorchRL's envs write them, and the optional root entries: trajectory ids
    (``("collector", "traj_ids")``, no trailing dim), ``step_count``, ``is_init``, ``observation`` and
    ``action`` (as given), the stored bound, n-step counts, root flags (all False: the collector's), and any
    other ``entries`` / ``next_entries`` as given. ``terminated_key`` names the termination entry (Atari:
    ``end-of-life``)."""
    terminated = torch.as_tensor(terminated, dtype=torch.bool)
    shape = terminated.shape
    truncated = (
        torch.zeros(shape, dtype=torch.bool) if truncated is None else _column(truncated, shape, torch.bool, False)
    )
    done = terminated | truncated if done is None else _column(done, shape, torch.bool, False)
    nxt = {terminated_key: terminated.unsqueeze(-1), "truncated": truncated.unsqueeze(-1), "done": done.unsqueeze(-1)}
    if reward is not None:
        nxt["reward"] = _column(reward, shape, reward_dtype)
    if next_observation is not None:
        nxt["observation"] = torch.as_tensor(next_observation)
    nxt.update(next_entries or {})
    root: dict[str, Any] = {"next": nxt}
    if traj_ids is not None:
        root["collector"] = {"traj_ids": _column(traj_ids, shape, torch.int64, False)}
    for key, values, dtype in (
        ("step_count", step_count, torch.int64),
        ("is_init", is_init, torch.bool),
        (LOWER_BOUND_KEY, bound, torch.float32),
        ("steps_to_next_obs", steps_to_next_obs, torch.int64),
    ):
        if values is not None:
            root[key] = _column(values, shape, dtype)
    if observation is not None:
        root["observation"] = torch.as_tensor(observation)
    if action is not None:
        root["action"] = torch.as_tensor(action)
    if root_flags:
        root.update({key: torch.zeros(*shape, 1, dtype=torch.bool) for key in ("done", "terminated", "truncated")})
    root.update(entries or {})
    return TensorDict(root, batch_size=shape)
