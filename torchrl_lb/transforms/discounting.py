"""Discounted return-to-go of many episodes at once, in one compiled pass.

The write path of :class:`~torchrl_lb.DiscountedReturnToGo` runs once per ``extend`` on a few thousand rows.
Expressed with array operations it takes some eighty NumPy or PyTorch calls whose fixed cost dominates; one
``numba``-compiled pass does the same work in a few microseconds, with the exact recursion
``G_t = r_t + gamma * G_{t+1}`` (no ``gamma ** -t`` rescaling that could overflow or cancel on long
episodes). There is no Python loop over steps or environments.

Rows are described by ``keys`` (int64 ``[n, 2]``: group, write id; a group is one trajectory or env) and
``rewards`` (float64 ``[n]``).
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["GROUP", "WRITE_ID", "RUNNING", "TRUNCATED", "TERMINATED", "resolve_episodes", "truncated_returns", "write_bounds"]

#: Columns of a row's keys.
GROUP, WRITE_ID = 0, 1
#: End codes of a row: its episode goes on, ends by time limit, or terminates here.
RUNNING, TRUNCATED, TERMINATED = 0, 1, 2


@njit(cache=True, nogil=True)
def resolve_episodes(
    pending_keys: np.ndarray,
    pending_rewards: np.ndarray,
    keys: np.ndarray,
    rewards: np.ndarray,
    code: np.ndarray,
    starts: np.ndarray,
    new_order: np.ndarray,
    gamma: float,
    truncation_value: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bounds for every episode that has ended, from the rows still pending and a new batch.

    Args:
        pending_keys, pending_rewards: stored rows whose episode had not ended, sorted by group, each group
            in time order.
        keys, rewards, code: the new rows (each group in time order; groups may interleave) and their end
            codes.
        starts: the new rows that begin an episode: whatever came before them in their group and had not
            ended is closed as truncated.
        new_order: a stable argsort of the new rows by group (NumPy's adaptive sort is the fastest here).
        gamma: the discount.
        truncation_value: ``r_min / (1 - gamma)`` closes a truncated episode's tail; NaN gives it no bound.

    Returns:
        the new rows' bounds (``-inf`` where the episode goes on, or was truncated without a floor), the write
        ids and bounds of the pending rows whose episode ended, and the keys and rewards of the rows still
        pending (sorted by group, each group in time order).
    """
    num_old, num_new = pending_keys.shape[0], keys.shape[0]
    count = num_old + num_new
    # Merge the new rows, stably sorted by group, into the sorted pending rows.
    row_keys = np.empty((count, 2), dtype=np.int64)
    row_rewards = np.empty(count, dtype=np.float64)
    row_code = np.empty(count, dtype=np.int8)
    i = j = 0
    for k in range(count):
        if j == num_new or (i < num_old and pending_keys[i, GROUP] <= keys[new_order[j], GROUP]):
            row_keys[k, GROUP], row_keys[k, WRITE_ID] = pending_keys[i, GROUP], pending_keys[i, WRITE_ID]
            row_rewards[k] = pending_rewards[i]
            row_code[k] = RUNNING
            i += 1
        else:
            m = new_order[j]
            row_keys[k, GROUP], row_keys[k, WRITE_ID] = keys[m, GROUP], keys[m, WRITE_ID]
            row_rewards[k] = rewards[m]
            row_code[k] = code[m]
            if starts[m] and k > 0 and row_keys[k - 1, GROUP] == keys[m, GROUP] and row_code[k - 1] == RUNNING:
                row_code[k - 1] = TRUNCATED
            j += 1

    # One backward pass: G_t = r_t + gamma * G_{t+1}, restarted at every episode end.
    first_new_id = keys[0, WRITE_ID]
    new_bound = np.full(num_new, -np.inf)
    old_id = np.empty(num_old, dtype=np.int64)
    old_bound = np.empty(num_old, dtype=np.float64)
    running = np.empty(count, dtype=np.bool_)
    num_ended_old = num_running = 0
    ret, ended, valid = 0.0, False, False
    for k in range(count - 1, -1, -1):
        if k == count - 1 or row_keys[k + 1, GROUP] != row_keys[k, GROUP] or row_code[k] != RUNNING:
            ended = row_code[k] != RUNNING
            has_tail = row_code[k] == TRUNCATED and not np.isnan(truncation_value)
            valid = row_code[k] == TERMINATED or has_tail
            ret = truncation_value if has_tail else 0.0
        ret = row_rewards[k] + gamma * ret
        running[k] = not ended
        if not ended:
            num_running += 1
            continue
        bound = ret if valid else -np.inf
        position = row_keys[k, WRITE_ID] - first_new_id
        if position >= 0:
            new_bound[position] = bound
        else:
            old_id[num_ended_old] = row_keys[k, WRITE_ID]
            old_bound[num_ended_old] = bound
            num_ended_old += 1

    still_keys = np.empty((num_running, 2), dtype=np.int64)
    still_rewards = np.empty(num_running, dtype=np.float64)
    n = 0
    for k in range(count):
        if running[k]:
            still_keys[n, GROUP], still_keys[n, WRITE_ID] = row_keys[k, GROUP], row_keys[k, WRITE_ID]
            still_rewards[n] = row_rewards[k]
            n += 1
    return new_bound, old_id[:num_ended_old], old_bound[:num_ended_old], still_keys, still_rewards


@njit(cache=True, nogil=True)
def write_bounds(
    bound_column: np.ndarray, id_column: np.ndarray, write_id: np.ndarray, bound: np.ndarray, offset: int,
    capacity: int,
) -> None:
    """Writes ``bound`` into flat storage columns at ``(write_id + offset) % capacity``, skipping every slot
    whose stored write id shows it now holds other data (it was overwritten)."""
    for k in range(write_id.shape[0]):
        address = (write_id[k] + offset) % capacity
        if id_column[address] == write_id[k]:
            bound_column[address] = bound[k]


@njit(cache=True, nogil=True)
def truncated_returns(keys: np.ndarray, rewards: np.ndarray, gamma: float, truncation_value: float) -> np.ndarray:
    """Returns of rows sorted by group (each in time order) whose episodes are all cut at their group's last
    row, the tail closed by ``truncation_value``."""
    count = keys.shape[0]
    out = np.empty(count, dtype=np.float64)
    ret = 0.0
    for k in range(count - 1, -1, -1):
        if k == count - 1 or keys[k + 1, GROUP] != keys[k, GROUP]:
            ret = truncation_value
        ret = rewards[k] + gamma * ret
        out[k] = ret
    return out
