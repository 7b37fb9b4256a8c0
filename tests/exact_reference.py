"""Exact (rational) ground truth for ``tests/test_bound_invariant.py``.

Written from the specification of the lb-DR bound only, never from the implementation:

* the discount is the user's Python float ``gamma``, taken exactly as ``Fraction(gamma)``;
* every reward is taken exactly as ``Fraction(float(reward))``;
* the true return-to-go of a step ``t`` of an episode that TERMINATES at step ``L - 1`` is
  ``sum_{k=0}^{L-1-t} gamma^k r_{t+k}``, in exact rational arithmetic;
* a step of an episode that has not terminated (yet, or ever: truncated, reset without a flag, still going)
  may carry no finite bound, unless a ``reward_floor`` ``r_min`` is configured: then at most
  ``sum_{k<L} gamma^k r_{t+k} + gamma^L r_min / (1 - gamma)`` over the ``L`` steps generated so far from ``t``
  (all rewards are ``>= r_min``, so this only grows as the episode goes on);
* a step at or before a NaN reward of its episode has no true return: only ``-inf`` is allowed.

Episodes are the generator's ground truth: the reference never infers them from the data. Every generated step
gets a unique id (``uid``), written into the data, by which stored rows are matched to their step.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from fractions import Fraction

NEG_INF = float("-inf")


def f32(x: float) -> float:
    """``x`` rounded to the nearest float32 (returned as a Python float, exactly that float32's value)."""
    return struct.unpack("f", struct.pack("f", float(x)))[0]


def narrow_down_f32(x: float) -> float:
    """The largest float32 that is ``<= x`` (``x`` a finite float64, or ``-inf``)."""
    if x == NEG_INF:
        return x
    try:
        y = f32(x)
    except OverflowError:  # beyond float32's range
        return -math.inf if x < 0 else struct.unpack("f", struct.pack("I", 0x7F7FFFFF))[0]
    if Fraction(y) > Fraction(x):
        bits = struct.unpack("I", struct.pack("f", y))[0]
        if y > 0:
            bits -= 1
        elif y == 0:
            bits = 0x80000001  # the smallest negative subnormal
        else:
            bits += 1
        y = struct.unpack("f", struct.pack("I", bits))[0]
    return y


@dataclass
class Episode:
    rewards: list = field(default_factory=list)  # Python floats, exactly as written
    end: str | None = None  # None (going on), "terminated", "truncated", "reset"
    nan_last: int = -1  # index of the last NaN reward (-1: none)
    orphan: bool = False  # a row written with rb[i] = rows: its own unfinished episode
    _cache_len: int = -1
    _cache: list = field(default_factory=list)


class Truth:
    """Ground truth of every generated step, and the highest bound each one may carry."""

    def __init__(self, gamma: float, reward_floor: float | None):
        self.gamma = Fraction(float(gamma))
        self.floor_tail = None if reward_floor is None else Fraction(float(reward_floor)) / (1 - self.gamma)
        self.reward_floor = reward_floor
        self.episodes: list[Episode] = []
        self.where: dict[int, tuple[int, int]] = {}  # uid -> (episode, index in episode)
        self.next_uid = 0

    # ------------------------------------------------------------ building
    def new_episode(self, orphan: bool = False) -> int:
        self.episodes.append(Episode(orphan=orphan))
        return len(self.episodes) - 1

    def add_step(self, episode: int, reward: float) -> int:
        ep = self.episodes[episode]
        if ep.end is not None:
            raise AssertionError("step added to an ended episode")
        if math.isnan(reward):
            ep.nan_last = len(ep.rewards)
        elif self.reward_floor is not None and not reward >= self.reward_floor:
            raise AssertionError(f"generator bug: reward {reward} below the floor {self.reward_floor}")
        ep.rewards.append(float(reward))
        uid = self.next_uid
        self.next_uid += 1
        self.where[uid] = (episode, len(ep.rewards) - 1)
        return uid

    def end(self, episode: int, how: str) -> None:
        assert how in ("terminated", "truncated", "reset")
        self.episodes[episode].end = how

    def orphan(self, reward: float) -> int:
        """A row written by ``rb[i] = rows``: its own episode, which never terminates."""
        return self.add_step(self.new_episode(orphan=True), reward)

    # ------------------------------------------------------------ queries
    def step(self, uid: int) -> tuple[Episode, int]:
        if uid not in self.where:
            raise KeyError(uid)
        e, t = self.where[uid]
        return self.episodes[e], t

    def _suffix(self, ep: Episode) -> list:
        """``partial[t] = sum_k gamma^k r_{t+k}`` over the steps generated so far (``None`` at/before a NaN)."""
        n = len(ep.rewards)
        if ep._cache_len != n:
            out = [None] * n
            acc = Fraction(0)
            for t in range(n - 1, ep.nan_last, -1):
                acc = Fraction(ep.rewards[t]) + self.gamma * acc
                out[t] = acc
            ep._cache, ep._cache_len = out, n
        return ep._cache

    def allowed(self, uid: int) -> Fraction | None:
        """The highest bound the step ``uid`` may carry now; ``None``: only ``-inf`` is allowed."""
        ep, t = self.step(uid)
        if t <= ep.nan_last:
            return None
        partial = self._suffix(ep)[t]
        if ep.end == "terminated":
            return partial
        if self.floor_tail is None:
            return None
        return partial + self.gamma ** (len(ep.rewards) - t) * self.floor_tail

    def describe(self, uid: int) -> str:
        ep, t = self.step(uid)
        e = self.where[uid][0]
        kind = "orphan(setitem)" if ep.orphan else f"end={ep.end}"
        return f"uid={uid} ep={e} t={t}/{len(ep.rewards)} {kind} rewards[t:]={ep.rewards[t : t + 8]}"
