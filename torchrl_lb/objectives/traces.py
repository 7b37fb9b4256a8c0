"""Multi-step targets and bounds on sampled sub-trajectories, as batched tensor algebra (no loop over steps).

Every function here takes ``[B, T]`` tensors: ``B`` slices of ``T`` consecutive transitions of one trajectory
each (what :class:`~torchrl.data.replay_buffers.SliceSampler` samples, reshaped). Entry ``[b, t]`` is row ``t``
of slice ``b``; ``done[b, t]`` says that row ``t + 1`` does not continue row ``t`` (an episode end, or the
slice's last row, which the sampler flags as truncated). The look-ahead within a slice is done with ``[B, T, T]``
products, which for the short slices these methods use (``T <= 10``) costs a handful of small tensor ops.

* :func:`retrace_targets`: Munos et al. (2016), ``Q_t = y_t + gamma c_{t+1} (Q_{t+1} - Q'(s_{t+1}, a_{t+1}))``.
* :func:`tightening_bounds`: He et al. (2016), the 2- to (K+1)-step lower and upper bounds of ``Q(s_t, a_t)``.
"""

from __future__ import annotations

import torch

__all__ = ["as_slices", "continues", "retrace_targets", "tightening_bounds"]


def as_slices(value: torch.Tensor, slice_len: int) -> torch.Tensor:
    """A flat ``[B * T]`` (or ``[B * T, 1]``) tensor as ``[B, T]``; refuses a batch that is not whole slices."""
    flat = value.reshape(-1)
    if flat.numel() % slice_len:
        raise ValueError(
            f"A batch of {flat.numel()} rows is not made of whole slices of {slice_len} transitions: sample it "
            f"with SliceSampler(slice_len={slice_len}, strict_length=True) and a batch size divisible by it."
        )
    return flat.view(-1, slice_len)


def _later(slice_len: int, device: torch.device) -> torch.Tensor:
    """``[T, T]`` mask of ``i >= t`` (row ``t``, column ``i``)."""
    steps = torch.arange(slice_len, device=device)
    return steps.view(1, -1) >= steps.view(-1, 1)


def continues(done: torch.Tensor) -> torch.Tensor:
    """``[B, T, T]`` mask: ``True`` at ``[b, t, i]`` iff ``i >= t`` and rows ``t .. i`` are one run of
    transitions (no ``done`` among rows ``t .. i - 1``)."""
    later = _later(done.shape[-1], done.device)
    ended = torch.where(later, done.unsqueeze(-2).to(torch.int64), 0)  # done of rows t..i, zero before t
    ended_before = ended.cumsum(-1) - ended  # how many of rows t..i-1 are done
    return later & (ended_before == 0)


def retrace_targets(
    target: torch.Tensor, taken_value: torch.Tensor, traces: torch.Tensor, gamma: torch.Tensor, done: torch.Tensor
) -> torch.Tensor:
    """The Retrace target of every row: ``Q_t = y_t + gamma_t c_{t+1} (Q_{t+1} - Q'(s_{t+1}, a_{t+1}))``.

    Unrolled, ``Q_t = y_t + sum_{j > t} (prod_{i = t}^{j - 1} gamma_i c_{i + 1}) (y_j - Q'(s_j, a_j))``, with no
    term past a ``done`` (a slice end or an episode end) and the one-step target ``y`` at the last row.

    Args:
        target: ``y_t = r_t + gamma_t (1 - terminated_t) V'(s_{t + 1})``, the one-step target (``V'`` the
            target policy's expected target value, as the loss computes it).
        taken_value: ``Q'(s_t, a_t)``, the target critic at the stored action.
        traces: ``c_t = lambda * min(1, pi(a_t | s_t) / mu(a_t | s_t))``.
        gamma: the discount of each row's target (``gamma`` or ``gamma ** steps_to_next_obs``), broadcastable.
        done: see the module docstring; the last row of each slice must be done.
    """
    gamma = torch.as_tensor(gamma, dtype=target.dtype, device=target.device).expand_as(target)
    # a_i = gamma_i c_{i+1} (1 - done_i): the weight of row i+1's correction in row i's target
    step = torch.zeros_like(target)
    step[:, :-1] = gamma[:, :-1] * traces[:, 1:] * (~done[:, :-1])
    later = _later(target.shape[-1], target.device)
    products = torch.where(later, step.unsqueeze(-2), 1.0).cumprod(-1)  # [b, t, i] = prod_{k=t}^{i} a_k
    products = torch.where(later, products, 0.0)
    correction = target - taken_value  # y_j - Q'(s_j, a_j), used for j >= t + 1
    return target + (products[..., :-1] * correction[:, None, 1:]).sum(-1)


def tightening_bounds(
    reward: torch.Tensor,
    next_value: torch.Tensor,
    taken_value: torch.Tensor,
    terminated: torch.Tensor,
    done: torch.Tensor,
    gamma: float,
    n_steps: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """He et al.'s (2016) bounds of ``Q(s_t, a_t)`` from the transitions after and before row ``t``.

    With ``K = n_steps`` and ``m = k + 1`` for their ``k = 1..K`` (the one-step target is the TD loss's own):
    lower ``L_t = max_{m = 2..K+1} sum_{i < m} gamma^i r_{t+i} + gamma^m V'(s_{t+m})`` (after a termination the
    bootstrap term is 0); upper ``U_t = min_{m = 2..K+1} gamma^-m Q'(s_{t-m}, a_{t-m}) - sum_{i < m}
    gamma^(i - m) r_{t-m+i}``, the past transitions' values read backwards. Only rows of the same run count (no
    ``done`` in between); with none, ``L_t = -inf`` and ``U_t = +inf`` (no bound).

    Args:
        reward: ``r_t``. next_value: ``V'(s_{t+1})`` (the loss's target next value, before masking).
        taken_value: ``Q'(s_t, a_t)``. terminated, done: the row's flags (``done`` as in the module docstring).
    Returns:
        ``(lower, upper)``, both ``[B, T]``.
    """
    slice_len = reward.shape[-1]
    steps = torch.arange(slice_len, device=reward.device, dtype=reward.dtype)
    ahead = steps.view(1, -1) - steps.view(-1, 1)  # [t, i] = i - t
    run = continues(done)  # [b, t, i]: rows t..i form one run
    in_reach = run & (ahead >= 1) & (ahead <= n_steps)  # m = ahead + 1 steps, 2 .. K + 1
    # partial[b, t, i] = sum_{k=t}^{i} gamma^(k - t) r_k
    discount = torch.where(ahead >= 0, torch.as_tensor(gamma, dtype=reward.dtype) ** ahead.clamp_min(0), 0.0)
    partial = (discount * reward.unsqueeze(-2)).cumsum(-1)
    bootstrap = torch.where(terminated, 0.0, next_value)
    returns = partial + discount * gamma * bootstrap.unsqueeze(-2)  # the (i - t + 1)-step return of row t
    lower = torch.where(in_reach, returns, -torch.inf).amax(-1)
    # Row t bounds row t' = i + 1 > t from above: Q(s_{t'}) <= gamma^-(t' - t) (Q'(s_t, a_t) - partial[t, t' - 1])
    upper_of_later = (taken_value.unsqueeze(-1) - partial) / (discount * gamma)  # [b, t, i] bounds row i + 1
    upper_of_later = torch.where(in_reach & ~done.unsqueeze(-2), upper_of_later, torch.inf)
    upper = torch.full_like(reward, torch.inf)
    upper[:, 1:] = upper_of_later[..., :-1].amin(-2)
    return lower, upper
