"""Vectorised discounted return-to-go over many concatenated episodes (host-side NumPy kernels).

These run on the small per-transition arrays of the replay-buffer bookkeeping, where NumPy's per-call cost
is a fraction of PyTorch's; neither kernel loops over steps.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["discounted_suffix_sum", "segment_returns"]

# Largest exponent for which gamma ** -steps stays far from float64 overflow (e^709).
_MAX_LOG_WEIGHT = 600.0


def discounted_suffix_sum(values: np.ndarray, discounts: np.ndarray) -> np.ndarray:
    """Solves ``G[k] = values[k] + discounts[k] * G[k + 1]`` (``G[n] = 0``) for a flat float64 sequence.

    ``discounts[k]`` is ``gamma`` inside an episode and ``0`` on its last step, so one call handles any number
    of concatenated episodes. A parallel (Hillis-Steele) scan: ``ceil(log2(longest episode))`` rounds of
    whole-array operations.
    """
    total = np.array(values, dtype=np.float64)
    link = np.array(discounts, dtype=np.float64)
    shift = 1
    while shift < total.size and link.any():
        total[:-shift] += link[:-shift] * total[shift:]
        link[:-shift] = link[:-shift] * link[shift:]
        link[-shift:] = 0.0
        shift *= 2
    return total


def segment_returns(
    rewards: np.ndarray, segment: np.ndarray, steps_to_end: np.ndarray, num_segments: int, gamma: float
) -> np.ndarray:
    """Discounted return-to-go of every row of episodes laid end to end (float64).

    ``segment`` numbers the episodes in order and ``steps_to_end`` counts the steps from a row to its
    episode's last row. The returns are ``gamma ** q * cumsum(gamma ** -q * r)`` on a
    ``[num_segments, longest]`` grid: each episode is summed on its own row from its last step backwards,
    so no episode's sum cancels against another's and terms are added smallest first. Episodes too long
    for ``gamma ** -q`` in float64, or too uneven for the grid, go to :func:`discounted_suffix_sum`.
    """
    if gamma == 0.0:
        return np.array(rewards, dtype=np.float64)
    longest = int(steps_to_end.max()) + 1
    log_gamma = math.log(gamma)
    if -log_gamma * longest > _MAX_LOG_WEIGHT or num_segments * longest > 4 * rewards.size + 4096:
        return discounted_suffix_sum(rewards, np.where(steps_to_end > 0, gamma, 0.0))
    weight = np.exp(steps_to_end * -log_gamma)  # gamma ** -q
    grid = np.zeros((num_segments, longest))
    grid[segment, steps_to_end] = rewards * weight
    return np.cumsum(grid, axis=1)[segment, steps_to_end] / weight
