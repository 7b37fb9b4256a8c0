"""Discounted return-to-go of many episodes at once, in one compiled pass.

The write path of :class:`~torchrl_lb.DiscountedReturnToGo` runs once per ``extend`` on a few thousand rows.
Expressed with array operations it takes some eighty NumPy or PyTorch calls whose fixed cost dominates; one
``numba``-compiled pass does the same work in a few microseconds, with the exact recursion
``G_t = r_t + gamma * G_{t+1}`` (no ``gamma ** -t`` rescaling that could overflow or cancel on long
episodes). There is no Python loop over steps or environments.

Stored rows whose episode goes on are described by ``keys`` (int64 ``[n, 4]``: group, sequence number, storage
address, slot generation; a group is one trajectory or env, the sequence number orders the rows of all
writes) and ``rewards`` (float64 ``[n]``), sorted by group, each group in time order.
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "GROUP", "SEQUENCE", "ADDRESS", "GENERATION", "NUM_KEYS", "RUNNING", "TRUNCATED", "TERMINATED",
    "BATCH_OK", "BATCH_NON_FINITE_REWARD", "BATCH_FLOOR_ABOVE_TERMINATION",
    "narrow_down", "place_new_rows", "resolve_batch", "truncated_returns", "write_live",
]

#: Columns of a row's keys.
GROUP, SEQUENCE, ADDRESS, GENERATION = 0, 1, 2, 3
NUM_KEYS = 4
#: End codes of a row: its episode goes on, ends by time limit, or terminates here.
RUNNING, TRUNCATED, TERMINATED = 0, 1, 2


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


@njit(cache=True, nogil=True)
def narrow_down(values: np.ndarray) -> np.ndarray:
    """float64 ``values`` as float32, rounded toward ``-inf`` (so that a lower bound never rises; a finite value
    above float32's range becomes its largest finite value, not ``+inf``)."""
    out = np.empty(values.shape[0], dtype=np.float32)
    for k in range(values.shape[0]):
        narrow = np.float32(values[k])
        if np.float64(narrow) > values[k]:
            narrow = np.nextafter(narrow, np.float32(-np.inf))
        out[k] = narrow
    return out


@njit(cache=True, nogil=True)
def place_new_rows(pending_keys: np.ndarray, first: int, slots: np.ndarray, generations: np.ndarray,
                   row_size: int) -> None:
    """Fills the address and slot generation of the pending rows written by the latest batch (sequence numbers
    from ``first``; item ``i`` of that batch landed in ``slots[i]``, whose generation is ``generations[i]``)."""
    for k in range(pending_keys.shape[0]):
        position = pending_keys[k, SEQUENCE] - first
        if position >= 0:
            item = position // row_size
            pending_keys[k, ADDRESS] = slots[item] * row_size + position % row_size
            pending_keys[k, GENERATION] = generations[item]


@njit(cache=True, nogil=True)
def write_live(column: np.ndarray, keys: np.ndarray, values: np.ndarray, generations: np.ndarray) -> None:
    """Writes ``values[k]`` at flat address ``keys[k, ADDRESS]`` of ``column`` where the row's slot still has
    the generation it was stored with (``generations[k]``, read just now)."""
    for k in range(keys.shape[0]):
        if keys[k, GENERATION] >= 0 and generations[k] == keys[k, GENERATION]:
            column[keys[k, ADDRESS]] = values[k]


#: What :func:`resolve_batch` found wrong with a batch, before changing anything.
BATCH_OK, BATCH_NON_FINITE_REWARD, BATCH_FLOOR_ABOVE_TERMINATION = 0, 1, 2


@njit(cache=True, nogil=True)
def resolve_batch(
    pending_keys: np.ndarray,
    pending_rewards: np.ndarray,
    group: np.ndarray,
    order: np.ndarray,
    first: int,
    reward: np.ndarray,
    done: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    starts: np.ndarray,
    gamma: float,
    truncation_value: float,
    positive_floor: bool,
):
    """Bounds for every episode that ends in a new batch, from its flat entries and the rows still pending.

    Args:
        pending_keys, pending_rewards: stored rows whose episode had not ended, sorted by group, each group
            in time order.
        group: the new rows' groups (trajectory or env; each group in time order, groups may interleave).
        order: a stable argsort of ``group`` (NumPy's radix sort is much faster than numba's merge sort).
        first: the sequence number of the first new row (the others follow).
        reward, done: the new rows' rewards (any numeric dtype) and done flags.
        terminated, truncated: termination and truncation flags, or empty when absent: termination is then
            ``done & ~truncated``, or ``done``.
        starts: the rows that begin an episode (empty when absent): whatever came before them in their group
            and had not ended is closed as truncated.
        gamma: the discount.
        truncation_value: ``r_min / (1 - gamma)`` closes a truncated episode's tail; NaN gives it no bound.
        positive_floor: ``r_min > 0``, which a termination contradicts.

    Returns:
        a status (``BATCH_OK``, or what is wrong with the batch: then nothing else is meaningful), whether a row
        terminated, the new rows' bounds (``-inf`` where the episode goes on, or was truncated without a
        floor), the keys and bounds of the pending rows whose episode ended, the keys and rewards of the rows
        still pending (sorted by group, each group in time order; new rows with address and generation -1),
        and how many rows were closed without a bound.
    """
    num_old, num_new = pending_keys.shape[0], group.shape[0]
    rewards = np.empty(num_new, dtype=np.float64)
    code = np.empty(num_new, dtype=np.int8)
    any_terminated = False
    total = 0.0
    for m in range(num_new):
        rewards[m] = np.float64(reward[m])
        total += rewards[m]
        if terminated.shape[0]:
            terminal = terminated[m]
        elif truncated.shape[0]:
            terminal = done[m] and not truncated[m]
        else:
            terminal = done[m]
        any_terminated |= terminal
        code[m] = TERMINATED if terminal else (TRUNCATED if done[m] else RUNNING)
    no_keys = np.zeros((0, NUM_KEYS), dtype=np.int64)
    no_values = np.zeros(0, dtype=np.float64)
    if not np.isfinite(total):
        return BATCH_NON_FINITE_REWARD, any_terminated, no_values, no_keys, no_values, no_keys, no_values, 0
    if positive_floor and any_terminated:
        return BATCH_FLOOR_ABOVE_TERMINATION, any_terminated, no_values, no_keys, no_values, no_keys, no_values, 0

    # Merge the new rows, stably sorted by group, into the sorted pending ones: source[k] is a pending row
    # (>= 0) or new row m (encoded -m - 1).
    count = num_old + num_new
    source = np.empty(count, dtype=np.int64)
    row_group = np.empty(count, dtype=np.int64)
    row_code = np.empty(count, dtype=np.int8)
    i = j = 0
    for k in range(count):
        if j == num_new or (i < num_old and pending_keys[i, GROUP] <= group[order[j]]):
            source[k], row_group[k], row_code[k] = i, pending_keys[i, GROUP], RUNNING
            i += 1
        else:
            m = order[j]
            source[k], row_group[k], row_code[k] = -m - 1, group[m], code[m]
            if starts.shape[0] and starts[m] and k > 0 and row_group[k - 1] == group[m] and row_code[k - 1] == RUNNING:
                row_code[k - 1] = TRUNCATED
            j += 1

    # One backward pass: G_t = r_t + gamma * G_{t+1}, restarted at every episode end.
    new_bound = np.full(num_new, -np.inf)
    ended = np.empty(num_old, dtype=np.int64)
    ended_bound = np.empty(num_old, dtype=np.float64)
    running = np.empty(count, dtype=np.bool_)
    num_ended = num_running = num_unbounded = 0
    ret, closed, valid = 0.0, False, False
    for k in range(count - 1, -1, -1):
        if k == count - 1 or row_group[k + 1] != row_group[k] or row_code[k] != RUNNING:
            closed = row_code[k] != RUNNING
            has_tail = row_code[k] == TRUNCATED and not np.isnan(truncation_value)
            valid = row_code[k] == TERMINATED or has_tail
            ret = truncation_value if has_tail else 0.0
        src = source[k]
        ret = (pending_rewards[src] if src >= 0 else rewards[-src - 1]) + gamma * ret
        running[k] = not closed
        if not closed:
            num_running += 1
            continue
        if not valid:
            num_unbounded += 1
        bound = ret if valid else -np.inf
        if src >= 0:
            ended[num_ended], ended_bound[num_ended] = src, bound
            num_ended += 1
        else:
            new_bound[-src - 1] = bound

    ended_keys = np.empty((num_ended, NUM_KEYS), dtype=np.int64)
    for e in range(num_ended):
        for c in range(NUM_KEYS):
            ended_keys[e, c] = pending_keys[ended[e], c]
    still_keys = np.empty((num_running, NUM_KEYS), dtype=np.int64)
    still_rewards = np.empty(num_running, dtype=np.float64)
    n = 0
    for k in range(count):
        if running[k]:
            src = source[k]
            if src >= 0:
                for c in range(NUM_KEYS):
                    still_keys[n, c] = pending_keys[src, c]
                still_rewards[n] = pending_rewards[src]
            else:
                m = -src - 1
                still_keys[n, GROUP], still_keys[n, SEQUENCE] = group[m], first + m
                still_keys[n, ADDRESS] = still_keys[n, GENERATION] = -1
                still_rewards[n] = rewards[m]
            n += 1
    return (BATCH_OK, any_terminated, new_bound, ended_keys, ended_bound[:num_ended], still_keys, still_rewards,
            num_unbounded)
