"""Independent reference for the ``DiscountedReturnToGo`` replay-buffer transform tests.

Written from the transform's specification only, never from its implementation. Two parts:

1. A random *layout generator*: ``generate_layout(seed, ...)`` simulates ``N`` environments, each
   running an endless sequence of episodes (random lengths, length 1 and long ones spanning many
   batches, ended by termination or truncation), and cuts their steps into collector-like batches.
   Every step keeps its ground truth (env, episode number, index in the episode), so the reference
   never has to *infer* episode boundaries: it knows them.
2. A pure-Python reference, ``ReferenceBuffer``: plain loops in float64. It simulates the
   round-robin ring storage of a 1-D TorchRL storage (slot = global item count modulo capacity,
   one item per row of the written data along dim 0) and answers, for each live slot, the bound the
   spec says the stored transition(s) must carry given everything written so far.

The expected bound of a stored transition is a function of its episode and of how much of that
episode the transform has seen; which slots still hold it is pure ring-buffer bookkeeping. Slots
overwritten by newer data simply hold the newer transitions, whose own bounds are expected.
"""

from __future__ import annotations

import math
import random
import struct
from dataclasses import dataclass, field

NEG_INF = float("-inf")

LAYOUTS = ("nt", "t", "flat", "add")
FLAT_ORDERS = ("env_major", "time_major", "shuffle")
REWARD_PROFILES = ("gauss", "fetch", "negative", "positive", "int", "big")


def f32(x: float) -> float:
    """Round a Python float to the nearest float32 (so the reference sees exactly what is stored)."""
    return struct.unpack("f", struct.pack("f", float(x)))[0]


# --------------------------------------------------------------------------------------------------
# Ground truth of the generated data
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Step:
    """One transition, with its ground-truth identity."""

    env: int  # which environment produced it
    episode: int  # global, unique episode number (ground truth, never written to the data)
    t: int  # index of this step inside its episode (0 = first step)
    traj_id: int  # the id written under ("collector", "traj_ids"): unique per episode
    reward: float  # exactly representable in float32
    done: bool
    terminated: bool
    truncated: bool
    obs: float  # a per-env step counter, written as the observation (debug aid)


@dataclass
class Batch:
    """One ``extend`` call's worth of data.

    layout "nt": ``rows`` is a list of N lists of T steps (env i's next T steps), written as [N, T].
    layout "t": ``rows`` is a list of T steps of env 0, written as [T].
    layout "flat": ``rows`` is a list of B steps from several envs (``order`` says how they were
      interleaved), written as [B]; needs traj ids unless there is a single env.
    layout "add": ``rows`` is a list with exactly one step, written with ``rb.add`` as batch_size [].
    """

    layout: str
    rows: list
    order: str | None = None

    def items(self) -> list:
        """What a 1-D storage stores: one item per row along dim 0 (an [N, T] batch is N items)."""
        return list(self.rows)

    def steps(self) -> list:
        """All steps in the row-major (flattened) order of the batch."""
        if self.layout == "nt":
            return [s for row in self.rows for s in row]
        return list(self.rows)

    @property
    def n_items(self) -> int:
        return len(self.rows)


@dataclass
class Layout:
    seed: int
    n_envs: int
    layout: str
    has_traj: bool
    gamma: float
    reward_profile: str
    batches: list = field(default_factory=list)
    T_fixed: int | None = None  # for "nt": every batch is [N, T_fixed]

    def floor(self, choice: float | None) -> float | None:
        """A reward floor for this layout: ``choice``, lowered to the smallest reward generated (a floor above a
        reward is refused: it is no floor)."""
        if choice is None:
            return None
        steps = [s for b in self.batches for s in b.steps()]
        return min([choice] + [s.reward for s in steps])

    @property
    def max_items(self) -> int:
        return max(b.n_items for b in self.batches)

    @property
    def total_items(self) -> int:
        return sum(b.n_items for b in self.batches)


class _Env:
    """One simulated environment: an endless stream of episodes."""

    def __init__(self, index, rng, cfg, new_episode_ids):
        self.index = index
        self.rng = rng
        self.cfg = cfg
        self.new_episode_ids = new_episode_ids
        self.obs = 0.0
        self._start_episode()

    def _episode_length(self) -> int:
        rng = self.rng
        u = rng.random()
        p1, p_short, p_med = self.cfg["p_len1"], self.cfg["p_short"], self.cfg["p_med"]
        if u < p1:
            return 1
        if u < p1 + p_short:
            return rng.randint(2, 5)
        if u < p1 + p_short + p_med:
            return rng.randint(6, 20)
        return rng.randint(21, self.cfg["max_len"])

    def _start_episode(self):
        self.episode, self.traj_id = self.new_episode_ids()
        self.length = self._episode_length()
        self.t = 0
        r = self.rng.random()
        if r < self.cfg["p_term"]:
            self.end = "terminated"
        else:
            self.end = "truncated"
        # with a small probability, a terminal step carries terminated *and* truncated
        self.both_flags = self.end == "terminated" and self.rng.random() < self.cfg["p_both_flags"]

    def _reward(self, last: bool) -> float:
        rng = self.rng
        prof = self.cfg["reward_profile"]
        if prof == "gauss":
            return f32(rng.gauss(0.0, 2.0))
        if prof == "fetch":  # -1 per step, 0 on success (the terminal step), a few stray 0s
            if last and self.end == "terminated":
                return 0.0
            return 0.0 if rng.random() < 0.1 else -1.0
        if prof == "negative":
            return f32(-rng.uniform(0.0, 3.0))
        if prof == "positive":
            return f32(rng.uniform(0.0, 3.0))
        if prof == "int":
            return float(rng.randint(-3, 3))
        if prof == "big":
            return f32(rng.gauss(0.0, 30.0))
        raise ValueError(prof)

    def step(self) -> Step:
        last = self.t == self.length - 1
        term = last and self.end == "terminated"
        trunc = last and (self.end == "truncated" or self.both_flags)
        s = Step(
            env=self.index,
            episode=self.episode,
            t=self.t,
            traj_id=self.traj_id,
            reward=self._reward(last),
            done=last,
            terminated=term,
            truncated=trunc,
            obs=self.obs,
        )
        self.obs += 1.0
        self.t += 1
        if last:
            self._start_episode()
        return s


def generate_layout(
    seed: int,
    *,
    n_envs: int | None = None,
    layout: str | None = None,
    has_traj: bool | None = None,
    n_batches: int | None = None,
    T_max: int | None = None,
    T_fixed: int | None = None,
    first_T_extra: int = 0,
    flat_order: str | None = None,
    gamma: float | None = None,
    reward_profile: str | None = None,
    p_term: float | None = None,
    p_both_flags: float = 0.0,
    max_len: int | None = None,
    permute_nt_rows: bool | None = None,
) -> Layout:
    """Make a random list of collector-like batches for ``n_envs`` environments.

    Any argument left ``None`` is drawn at random from the seed. ``layout`` is one of
    "nt" ([N, T] batches, T fixed for the whole run so that a 1-D storage accepts them), "t"
    ([T] batches of a single env), "flat" ([B] batches of several envs interleaved env-major,
    time-major or randomly: ``flat_order`` fixes one, else each batch draws one), "add" (one
    transition at a time). ``permute_nt_rows`` (only with traj ids): shuffle which row of an [N, T]
    batch each env occupies, batch by batch (legal when episodes are identified by traj id).
    ``first_T_extra`` lengthens the first batch (used with MultiStep, which
    holds back ``n`` steps of the first batch, so that every written [N, T] batch has the same T).
    """
    rng = random.Random(seed)
    if layout is None:
        layout = rng.choice(["nt", "nt", "t", "flat", "flat", "flat"])
    if n_envs is None:
        n_envs = 1 if layout in ("t",) else rng.randint(1, 8)
    if layout == "t" and n_envs != 1:
        raise ValueError("layout 't' is a single env")
    if has_traj is None:
        # flat batches of several envs only make sense with traj ids
        has_traj = True if (layout in ("flat", "add") and n_envs > 1) else rng.random() < 0.5
    if layout in ("flat", "add") and n_envs > 1 and not has_traj:
        raise ValueError("interleaved envs need traj ids")
    if gamma is None:
        gamma = rng.choice([0.0, 1e-6, 0.1, 0.5, 0.9, 0.98, 0.99, 0.999, round(rng.uniform(0.0, 0.999), 4)])
    if reward_profile is None:
        reward_profile = rng.choice(REWARD_PROFILES)
    if p_term is None:
        p_term = rng.choice([0.0, 0.3, 0.5, 0.8, 1.0])
    if max_len is None:
        max_len = rng.choice([25, 40, 80])
    if n_batches is None:
        n_batches = rng.randint(5, 25) if layout != "add" else rng.randint(20, 80)
    if T_max is None:
        T_max = rng.choice([1, 3, 8, 20])
    if layout == "nt" and T_fixed is None:
        T_fixed = rng.randint(1, T_max)
    if permute_nt_rows is None:
        permute_nt_rows = layout == "nt" and has_traj and rng.random() < 0.5
    if permute_nt_rows and not has_traj:
        raise ValueError("permuting env rows needs traj ids")
    mix = rng.random()
    cfg = dict(
        p_len1=0.15 * mix + 0.05,
        p_short=0.3,
        p_med=0.3,
        max_len=max_len,
        p_term=p_term,
        p_both_flags=p_both_flags,
        reward_profile=reward_profile,
    )

    # traj ids: collector-like sequential numbering, or arbitrary unique (non-negative) ints
    id_mode = rng.choice(["sequential", "sequential_offset", "random"])
    counter = {"episode": 0, "next_id": 0 if id_mode == "sequential" else rng.randint(1, 10_000)}
    used_ids = set()

    def new_episode_ids():
        ep = counter["episode"]
        counter["episode"] += 1
        if id_mode == "random":
            while True:
                tid = rng.randrange(0, 2**40)
                if tid not in used_ids:
                    break
        else:
            tid = counter["next_id"]
            counter["next_id"] += 1
        used_ids.add(tid)
        return ep, tid

    envs = [_Env(i, rng, cfg, new_episode_ids) for i in range(n_envs)]
    out = Layout(
        seed=seed,
        n_envs=n_envs,
        layout=layout,
        has_traj=has_traj,
        gamma=gamma,
        reward_profile=reward_profile,
        T_fixed=T_fixed,
    )
    for b in range(n_batches):
        extra = first_T_extra if b == 0 else 0
        if layout == "nt":
            T = T_fixed + extra
            rows = [[envs[i].step() for _ in range(T)] for i in range(n_envs)]
            if permute_nt_rows:
                rng.shuffle(rows)
            out.batches.append(Batch("nt", rows))
        elif layout == "t":
            T = rng.randint(1, T_max) + extra
            out.batches.append(Batch("t", [envs[0].step() for _ in range(T)]))
        elif layout == "add":
            out.batches.append(Batch("add", [envs[rng.randrange(n_envs)].step()]))
        elif layout == "flat":
            order = flat_order or rng.choice(FLAT_ORDERS)
            T = rng.randint(1, T_max)
            if order == "env_major":
                rows = [envs[i].step() for i in range(n_envs) for _ in range(T)]
            elif order == "time_major":
                per_env = [[envs[i].step() for _ in range(T)] for i in range(n_envs)]
                rows = [per_env[i][t] for t in range(T) for i in range(n_envs)]
            else:  # random interleaving, per-env counts differ, each env's steps stay in order
                counts = [rng.randint(0, T) for _ in range(n_envs)]
                if sum(counts) == 0:
                    counts[rng.randrange(n_envs)] = 1
                tickets = [i for i in range(n_envs) for _ in range(counts[i])]
                rng.shuffle(tickets)
                rows = [envs[i].step() for i in tickets]
            out.batches.append(Batch("flat", rows, order=order))
        else:
            raise ValueError(layout)
    return out


# --------------------------------------------------------------------------------------------------
# Turning batches into TensorDicts
# --------------------------------------------------------------------------------------------------


def _grid(batch: Batch):
    """The steps of a batch as a nested list with the batch's shape."""
    if batch.layout == "add":
        return batch.rows[0]
    return batch.rows


def _map(grid, fn):
    if isinstance(grid, list):
        return [_map(g, fn) for g in grid]
    return fn(grid)


def batch_to_tensordict(
    batch: Batch,
    *,
    has_traj: bool,
    reward_dtype=None,
    reward_key=("next", "reward"),
    done_key=("next", "done"),
    terminated_key=("next", "terminated"),
    truncated_key=("next", "truncated"),
    traj_key=("collector", "traj_ids"),
):
    """A collector-like TensorDict for ``batch``: shape [N, T], [T], [B] or [] (layout "add").

    Pass ``None`` for a key to leave that entry out.
    """
    import torch
    from transitions import transitions

    grid = _grid(batch)

    def col(fn, dtype=None):
        return torch.tensor(_map(grid, fn), dtype=dtype)

    td = transitions(  # the rewards as Python numbers: made straight in reward_dtype
        col(lambda s: s.terminated),
        _map(grid, lambda s: s.reward),
        truncated=col(lambda s: s.truncated),
        done=col(lambda s: s.done),
        traj_ids=col(lambda s: s.traj_id) if has_traj else None,
        step_count=col(lambda s: s.t),
        observation=col(lambda s: s.obs, torch.float32).unsqueeze(-1),
        next_observation=col(lambda s: s.obs + 1.0, torch.float32).unsqueeze(-1),
        action=col(lambda s: 0.0, torch.float32).unsqueeze(-1),
        root_flags=True,
        reward_dtype=torch.float32 if reward_dtype is None else reward_dtype,
    )
    # the entries under other keys, or left out (None)
    for default, key in (
        (("next", "reward"), reward_key),
        (("next", "done"), done_key),
        (("next", "terminated"), terminated_key),
        (("next", "truncated"), truncated_key),
        (("collector", "traj_ids"), traj_key if has_traj else ("collector", "traj_ids")),
    ):
        if key != default:
            value = td.pop(default)
            if key is not None:
                td.set(key, value)
    return td


# --------------------------------------------------------------------------------------------------
# The reference
# --------------------------------------------------------------------------------------------------


class ReferenceBuffer:
    """Expected bounds of a round-robin 1-D storage of ``capacity`` items.

    ``extend(items)``: the transform sees every step of ``items`` (in order), then the items are
    written to slots ``count % capacity``, ``count + 1 % capacity``, ... An item is a ``Step`` or a
    list of ``Step`` (one row of an [N, T] batch).
    """

    def __init__(self, capacity: int, gamma: float, reward_floor: float | None = None):
        self.capacity = capacity
        self.gamma = float(gamma)
        self.reward_floor = reward_floor
        self.slots = [None] * capacity
        self.count = 0
        self.rewards = {}  # episode -> list of rewards seen so far, in order
        self.end = {}  # episode -> None | "terminated" | "truncated"
        self._cache = {}  # (episode, t) -> bound, only for ended episodes (nothing can change them)
        self._env_of = {}  # episode -> its env
        self.cut = {}  # episode -> its first step that may carry a bound (the earlier ones were cut off)

    # -- what the transform has seen ------------------------------------------------------------
    def observe(self, steps):
        for s in steps:
            rewards = self.rewards.setdefault(s.episode, [])
            self.end.setdefault(s.episode, None)
            self._env_of[s.episode] = s.env
            if len(rewards) != s.t or self.end[s.episode] is not None:
                raise AssertionError(f"reference fed steps out of order: {s}")
            rewards.append(float(s.reward))
            if s.done:
                self.end[s.episode] = "terminated" if s.terminated else "truncated"

    def write(self, items):
        for item in items:
            self.slots[self.count % self.capacity] = item
            self.count += 1

    def extend(self, items):
        steps = []
        for item in items:
            if isinstance(item, list):
                steps.extend(item)
            else:
                steps.append(item)
        self.observe(steps)
        self.write(items)

    def __len__(self):
        return min(self.count, self.capacity)

    def cut_pending(self, steps=None):
        """The transform refused a batch: the unfinished episodes of its trajectories (or envs), or of every one
        if ``steps`` is None, lose the bound of the steps seen so far (their return would be stitched across
        the refused rows); their later steps are bounded from where they resume."""
        envs = None if steps is None else {s.env for s in steps}
        for episode, end in self.end.items():
            if end is None and (envs is None or self._env_of.get(episode) in envs):
                self.cut[episode] = len(self.rewards[episode])

    # -- expected values -----------------------------------------------------------------------
    def bound(self, s: Step) -> float:
        end = self.end[s.episode]
        if end is None or s.t < self.cut.get(s.episode, 0):
            return NEG_INF
        key = (s.episode, s.t)
        if key not in self._cache:
            self._cache[key] = self._bound_of_ended(s, end)
        return self._cache[key]

    def _bound_of_ended(self, s: Step, end: str) -> float:
        if end == "truncated" and self.reward_floor is None:
            return NEG_INF
        total = 0.0
        discount = 1.0
        for r in self.rewards[s.episode][s.t :]:
            total += discount * r
            discount *= self.gamma
        # here discount == gamma ** L, L = number of steps from t to the end, inclusive
        if end == "truncated":
            total += discount * self.reward_floor / (1.0 - self.gamma)
        return total

    def expected(self) -> list:
        """For each live slot, in storage order: a float, or a list of floats for [T] items."""
        out = []
        for slot in range(len(self)):
            item = self.slots[slot]
            if isinstance(item, list):
                out.append([self.bound(s) for s in item])
            else:
                out.append(self.bound(item))
        return out

    def expected_steps(self) -> list:
        """The Step(s) held by each live slot (for error messages)."""
        return [self.slots[i] for i in range(len(self))]


class MultiStepDelay:
    """What ``MultiStepTransform(n)`` hands on to the next write-time transform.

    Per env, along the last (time) dim, every step is emitted once ``n`` later steps of that env
    have arrived; nothing else is withheld. ``feed(batch)`` returns the emitted items (same layout
    as the batch: per-env lists for "nt", single steps for "t"), or ``None`` when nothing is emitted.
    """

    def __init__(self, n: int):
        self.n = n
        self.seen = {}  # env -> list of steps
        self.emitted = {}  # env -> how many were emitted

    def feed(self, batch: Batch):
        if batch.layout == "nt":
            per_env = [(row[0].env, row) for row in batch.rows]
        elif batch.layout == "t":
            per_env = [(0, batch.rows)]
        else:
            raise ValueError("MultiStepTransform works along a time dim: layouts 'nt' and 't'")
        out = []
        for env, steps in per_env:
            seen = self.seen.setdefault(env, [])
            seen.extend(steps)
            start = self.emitted.get(env, 0)
            stop = max(start, len(seen) - self.n)
            self.emitted[env] = stop
            out.append(seen[start:stop])
        if all(len(o) == 0 for o in out):
            return None
        if batch.layout == "nt":
            return out  # N items, each a list of steps
        return out[0]  # single steps


def close(actual: float, expected: float, *, rtol=1e-4, atol=1e-3) -> bool:
    if math.isinf(expected) and expected < 0:
        return math.isinf(actual) and actual < 0
    if math.isnan(actual) or math.isinf(actual):
        return False
    return abs(actual - expected) <= atol + rtol * abs(expected)


def flatten(expected: list) -> list:
    out = []
    for e in expected:
        if isinstance(e, list):
            out.extend(e)
        else:
            out.append(e)
    return out
