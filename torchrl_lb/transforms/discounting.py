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

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = [
    "GROUP",
    "SEQUENCE",
    "ADDRESS",
    "GENERATION",
    "NUM_KEYS",
    "RUNNING",
    "TRUNCATED",
    "TERMINATED",
    "BATCH_OK",
    "BATCH_NON_FINITE_REWARD",
    "BATCH_FLOOR_ABOVE_TERMINATION",
    "BATCH_REWARD_BELOW_FLOOR",
    "narrow_down",
    "place_new_rows",
    "resolve_batch",
    "ResolvedBatch",
    "truncated_returns",
    "write_live",
]

#: Columns of a row's keys.
GROUP, SEQUENCE, ADDRESS, GENERATION = 0, 1, 2, 3
NUM_KEYS = 4
#: End codes of a row: its episode goes on, ends by time limit, or terminates here.
RUNNING, TRUNCATED, TERMINATED = 0, 1, 2

#: Unit roundoff of float64, and a margin for results near the bottom of its range (where the error-free
#: transformations below stop being exact).
_U = 2.0**-53
_TINY = 2.0**-1000
_SPLIT = 134217729.0  # 2 ** 27 + 1, Veltkamp's splitter
#: Below this magnitude a product may lose bits to underflow, where Dekker's error term is no longer exact; its
#: error is then at most ``_UNDERFLOW_ERROR`` (half a subnormal step, plus the relative error of the last bits).
_SAFE_PRODUCT = 2.0**-960
_UNDERFLOW_ERROR = 2.0**-1010
_SMALLEST = 5e-324  # the smallest positive float64


@njit(cache=True, nogil=True, inline="always")
def _two_product_error(a: float, b: float, product: float) -> float:
    """``a * b - product`` exactly, where ``product = fl(a * b)`` (Dekker's algorithm, no FMA needed)."""
    t = _SPLIT * a
    a_hi = t - (t - a)
    a_lo = a - a_hi
    t = _SPLIT * b
    b_hi = t - (t - b)
    b_lo = b - b_hi
    return ((a_hi * b_hi - product) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo


@njit(cache=True, nogil=True, inline="always")
def _two_sum_error(a: float, b: float, total: float) -> float:
    """``a + b - total`` exactly, where ``total = fl(a + b)`` (Knuth's TwoSum)."""
    b_virtual = total - a
    return (a - (total - b_virtual)) + (b - b_virtual)


@njit(cache=True, nogil=True, inline="always")
def _discount_step(reward: float, gamma: float, ret: float, correction: float, spread: float, loose: float):
    """One step of ``G_t = r_t + gamma * G_{t+1}`` in float64, with the exact rounding error of the step.

    ``ret`` is the computed return, ``correction`` an estimate of ``exact - ret`` (the rounding errors of every
    step so far, carried exactly up to float64 rounding of the correction itself), ``spread`` the sum of their
    magnitudes, which bounds how wrong ``correction`` can be, and ``loose`` a bound of the errors not carried
    in ``correction`` (products near underflow, whose error term is inexact) (see :func:`_round_down`)."""
    product = gamma * ret
    if abs(product) < _SAFE_PRODUCT and gamma != 0.0 and ret != 0.0:
        product_error = 0.0
        loose = gamma * loose + _UNDERFLOW_ERROR
    else:
        product_error = _two_product_error(gamma, ret, product)
        if loose > 0.0:  # it shrinks with the discount, but never to 0: the errors it bounds are not 0
            loose = max(gamma * loose, _SMALLEST)
    total = reward + product
    sum_error = _two_sum_error(reward, product, total)  # exact, gradual underflow included
    inexact = spread > 0.0
    correction = gamma * correction + product_error + sum_error
    spread = gamma * spread + abs(product_error) + abs(sum_error)
    if inexact and spread < _SMALLEST:  # an inexact step stays inexact, even where its error underflows
        spread = _SMALLEST
    return total, correction, spread, loose


@njit(cache=True, nogil=True, inline="always")
def _round_down(ret: float, correction: float, spread: float, loose: float, steps: int) -> float:
    """The largest float64 at or below the exact return, from :func:`_discount_step`'s running values.

    The exact return is ``ret + correction + e`` with ``|e| <= margin``: each of the ``3 * steps`` float64
    operations on the correction errs by at most ``_U`` times a term bounded by ``spread`` (or, near underflow,
    by ``_TINY``), summed over at most ``steps`` steps, and ``loose`` bounds the errors left out of the
    correction. When every step was exact (``spread == loose == 0``) the computed return is the exact one."""
    if not ret < np.inf:
        return -np.inf  # a return beyond float64's range (or NaN from one): no bound
    if spread == 0.0 and loose == 0.0:
        return ret
    margin = (4.0 * steps + 8.0) * _U * spread + _TINY * (steps + 1) + 2.0 * loose
    high = ret + correction
    low = _two_sum_error(ret, correction, high)  # ret + correction == high + low exactly
    rest = low - margin
    rest = rest - 4.0 * _U * abs(rest) - _TINY  # below fl(low - margin)'s own rounding
    value = high + rest
    if _two_sum_error(high, rest, value) < 0.0:
        value = np.nextafter(value, -np.inf)
    return value


@njit(cache=True, nogil=True)
def truncated_returns(keys: np.ndarray, rewards: np.ndarray, gamma: float, truncation_value: float) -> np.ndarray:
    """Returns of rows sorted by group (each in time order) whose episodes are all cut at their group's last
    row, the tail closed by ``truncation_value`` (itself a lower bound), each rounded toward ``-inf``."""
    count = keys.shape[0]
    out = np.empty(count, dtype=np.float64)
    ret = correction = spread = loose = 0.0
    steps = 0
    for k in range(count - 1, -1, -1):
        if k == count - 1 or keys[k + 1, GROUP] != keys[k, GROUP]:
            ret, correction, spread, loose, steps = truncation_value, 0.0, 0.0, 0.0, 0
        ret, correction, spread, loose = _discount_step(rewards[k], gamma, ret, correction, spread, loose)
        steps += 1
        out[k] = _round_down(ret, correction, spread, loose, steps)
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
def place_new_rows(
    pending_keys: np.ndarray, first: int, slots: np.ndarray, generations: np.ndarray, row_size: int
) -> None:
    """Fills the address and slot generation of the pending rows written by the latest batch (sequence numbers
    from ``first``; item ``i`` of that batch landed in ``slots[i]``, whose generation is ``generations[i]``)."""
    for k in range(pending_keys.shape[0]):
        position = pending_keys[k, SEQUENCE] - first
        if position >= 0:
            item = position // row_size
            pending_keys[k, ADDRESS] = slots[item] * row_size + position % row_size
            pending_keys[k, GENERATION] = generations[item]


@njit(cache=True, nogil=True)
def write_live(
    column: np.ndarray, sequence: np.ndarray, keys: np.ndarray, values: np.ndarray, generations: np.ndarray
) -> None:
    """Writes ``values[k]`` at flat address ``keys[k, ADDRESS]`` of ``column`` where the row's slot still has
    the generation it was stored with (``generations[k]``, read just now) and still holds the row the writer
    stored there (its sequence number, ``sequence[address]``: a row written around the writer, by
    ``rb[i] = ...``, carries -1)."""
    for k in range(keys.shape[0]):
        address = keys[k, ADDRESS]
        if (
            keys[k, GENERATION] >= 0
            and generations[k] == keys[k, GENERATION]
            and sequence[address] == keys[k, SEQUENCE]
        ):
            column[address] = values[k]


#: What :func:`resolve_batch` found wrong with a batch, before changing anything.
BATCH_OK, BATCH_NON_FINITE_REWARD, BATCH_FLOOR_ABOVE_TERMINATION, BATCH_REWARD_BELOW_FLOOR = 0, 1, 2, 3


class ResolvedBatch(NamedTuple):
    """What :func:`resolve_batch` returns: with a ``status`` other than ``BATCH_OK`` nothing else is meaningful."""

    status: int  # BATCH_OK, or what is wrong with the batch
    terminated_any: bool  # whether a row terminated
    bound: np.ndarray  # the new rows' bounds (-inf where the episode goes on, or was truncated without a floor)
    ended_keys: np.ndarray  # the keys of the pending rows whose episode ended
    ended_bounds: np.ndarray  # and their bounds
    pending_keys: np.ndarray  # the rows still pending (sorted by group, each group in time order; new rows
    pending_rewards: np.ndarray  # with address and generation -1), and their rewards
    num_unbounded: int  # how many rows were closed without a bound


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
    reward_floor: float,
):
    """Bounds for every episode that ends in a new batch, from its flat entries and the rows still pending.

    Args:
        pending_keys, pending_rewards: stored rows whose episode had not ended, sorted by group, each group
            in time order.
        group: the new rows' groups (trajectory or env; each group in time order, groups may interleave).
        order: the new rows that belong to an episode, in a stable order by group (NumPy's radix argsort is
            much faster than numba's merge sort); the others (padding) get no bound and are not followed.
        first: the sequence number of the first new row (the others follow).
        reward, done: the new rows' rewards (any numeric dtype) and done flags.
        terminated, truncated: termination and truncation flags, or empty when absent: termination is then
            ``done & ~truncated``, or ``done``.
        starts: the rows that begin an episode (empty when absent): whatever came before them in their group
            and had not ended is closed as truncated.
        gamma: the discount.
        truncation_value: ``r_min / (1 - gamma)`` (rounded down) closes a truncated episode's tail; NaN gives it
            no bound.
        reward_floor: ``r_min`` (NaN when there is none): a reward below it, or a termination when it is
            positive, contradicts it.

    Returns:
        the fields of :class:`ResolvedBatch`, in order (``ResolvedBatch(*resolve_batch(...))`` names them): a status (``BATCH_OK``, or what is wrong with the batch: then
        nothing else is meaningful), whether a row terminated, the new rows' bounds (``-inf`` where the episode goes on, or was truncated without a
        floor), the keys and bounds of the pending rows whose episode ended, the keys and rewards of the rows
        still pending (sorted by group, each group in time order; new rows with address and generation -1),
        and how many rows were closed without a bound. Every bound is rounded toward ``-inf`` from the exact
        discounted return of the float64 rewards (:func:`_round_down`).
    """
    num_old, num_new, num_merged = pending_keys.shape[0], group.shape[0], order.shape[0]
    rewards = np.empty(num_new, dtype=np.float64)
    code = np.empty(num_new, dtype=np.int8)
    any_terminated = False
    total = 0.0
    below_floor = False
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
    for j in range(num_merged):
        below_floor |= rewards[order[j]] < reward_floor  # False when there is no floor (NaN)
    no_keys = np.zeros((0, NUM_KEYS), dtype=np.int64)
    no_values = np.zeros(0, dtype=np.float64)
    if not np.isfinite(total):
        return BATCH_NON_FINITE_REWARD, any_terminated, no_values, no_keys, no_values, no_keys, no_values, 0
    if below_floor:
        return BATCH_REWARD_BELOW_FLOOR, any_terminated, no_values, no_keys, no_values, no_keys, no_values, 0
    if reward_floor > 0 and any_terminated:
        return BATCH_FLOOR_ABOVE_TERMINATION, any_terminated, no_values, no_keys, no_values, no_keys, no_values, 0

    # Merge the new rows, stably sorted by group, into the sorted pending ones: source[k] is a pending row
    # (>= 0) or new row m (encoded -m - 1).
    count = num_old + num_merged
    source = np.empty(count, dtype=np.int64)
    row_group = np.empty(count, dtype=np.int64)
    row_code = np.empty(count, dtype=np.int8)
    i = j = 0
    for k in range(count):
        if j == num_merged or (i < num_old and pending_keys[i, GROUP] <= group[order[j]]):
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
    ret, correction, spread, loose, steps, closed, valid = 0.0, 0.0, 0.0, 0.0, 0, False, False
    for k in range(count - 1, -1, -1):
        if k == count - 1 or row_group[k + 1] != row_group[k] or row_code[k] != RUNNING:
            closed = row_code[k] != RUNNING
            has_tail = row_code[k] == TRUNCATED and not np.isnan(truncation_value)
            valid = row_code[k] == TERMINATED or has_tail
            ret = truncation_value if has_tail else 0.0
            correction, spread, loose, steps = 0.0, 0.0, 0.0, 0
        src = source[k]
        ret, correction, spread, loose = _discount_step(
            pending_rewards[src] if src >= 0 else rewards[-src - 1], gamma, ret, correction, spread, loose
        )
        steps += 1
        running[k] = not closed
        if not closed:
            num_running += 1
            continue
        if not valid:
            num_unbounded += 1
        bound = _round_down(ret, correction, spread, loose, steps) if valid else -np.inf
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
    return (
        BATCH_OK,
        any_terminated,
        new_bound,
        ended_keys,
        ended_bound[:num_ended],
        still_keys,
        still_rewards,
        num_unbounded,
    )
