"""Property-based test of THE INVARIANT of the lb-DR bound, through the public API only.

No stored bound, and no bound used in a bounded target, is ever above the true discounted return-to-go, in
exact rational arithmetic (``Fraction(gamma)``, ``Fraction(float(reward))``; ``-inf`` is always fine). The
ground truth (``tests/exact_reference.py``) is the generator's: several envs, each an endless sequence of
episodes of random lengths ended by termination, truncation or a reset (a new ``is_init`` row / trajectory id
without a done flag), never inferred from the data. Every generated step carries a unique ``uid`` entry, by
which each stored row is matched to its step; rows written by ``rb[i] = rows`` are their own unfinished
episode. With ``reward_floor=r_min`` (all rewards ``>= r_min``) an unfinished episode may carry at most
``partial return + gamma^L r_min / (1 - gamma)``. With n-step transforms the stored bound is compared with the
one-step return-to-go of the row's own step.

Hypothesis draws random sequences of operations (writes of every layout, empty batches, ``rb.add``,
``rb[i] = rows``, NaN batches, switches between trajectory ids and positions, ``end_episodes``, ``empty``,
``state_dict``/``dumps`` round trips into a new identically built buffer, read-outs through a ``DQNLoss`` with
``lower_bound``); after each one every stored bound is checked, and read-outs check that each bounded target is
``max(f, y)`` with ``f`` below the truth. A write refused with a clear ``ValueError``/``TypeError``/
``RuntimeError`` (or TorchRL's ``KeyError`` for a batch whose keys differ from the stored ones) is acceptable:
its steps are then missing from the buffer, and nothing may be stitched across them. An empty batch must store
nothing and not raise. Three modes: ``flat`` (1-D storage of transitions), ``nt`` (``[num_envs, T]`` batches,
stored as ``[T]`` items) and ``nstep`` (the README's ``multi_step_transforms`` recipe; no ``rb[i] = rows``
there, which would feed the rows to TorchRL's MultiStep window as new time steps).

Budget: ``LB_FUZZ_EXAMPLES`` examples per mode (default 25, derandomized: CI is deterministic; about 15 s on 2
cores when it passes). Locally, e.g. ``LB_FUZZ_EXAMPLES=2000 LB_FUZZ_RANDOM=1 pytest tests/test_bound_invariant.py``
(``LB_FUZZ_SHRINK=0`` skips shrinking). For triage, ``LB_FUZZ_SKIP=setitem,empty,float64,underflow,nstep_noids,
nan,switch,roundtrip,floor`` leaves those operations/settings out (``nstep:roundtrip``: in one mode only);
``LB_FUZZ_VERBOSE=1`` (with ``-s``) prints what was checked and the refusals seen.
"""

from __future__ import annotations

import atexit
import collections
import copy
import math
import os
import random
import tempfile
import warnings
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torch import nn
from torchrl.data import (
    LazyMemmapStorage,
    LazyTensorStorage,
    OneHot,
    ReplayBuffer,
    TensorDictPrioritizedReplayBuffer,
    TensorDictReplayBuffer,
)
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss

from exact_reference import Truth, f32, narrow_down_f32
from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo, lower_bound
from torchrl_lb.transforms import N_STEP_TERMINATED_KEY, multi_step_transforms

EXAMPLES = int(os.environ.get("LB_FUZZ_EXAMPLES", "25"))
SHRINK = os.environ.get("LB_FUZZ_SHRINK", "1") != "0"
DERANDOMIZE = not os.environ.get("LB_FUZZ_RANDOM")
SKIP = set(filter(None, os.environ.get("LB_FUZZ_SKIP", "").split(",")))
VERBOSE = bool(os.environ.get("LB_FUZZ_VERBOSE"))
REFUSALS: collections.Counter = collections.Counter()
STATS: collections.Counter = collections.Counter()  # what the checks saw (printed with LB_FUZZ_VERBOSE)
REFUSABLE = (ValueError, TypeError, RuntimeError)
#: TorchRL's tensor storage refuses a batch whose keys differ from the stored ones with a KeyError (a write
#: without trajectory ids into a buffer that has them): a clear refusal too.
REFUSABLE_WRITE = REFUSABLE + (KeyError,)
NEG_INF = float("-inf")
GAMMAS = (0.0, 0.5, 0.9, 0.99, 0.999)
PROFILES = ("int", "gauss", "negative", "positive", "wide", "sparse", "pool")


@atexit.register
def _print_refusals() -> None:
    if VERBOSE:
        print("\nchecks made by test_bound_invariant:", dict(STATS))
    if VERBOSE and REFUSALS:
        print("\nrefusals seen by test_bound_invariant:")
        for (op, message), count in REFUSALS.most_common():
            print(f"  {count:5d} x {op}: {message}")


class InvariantViolation(AssertionError):
    pass


# --------------------------------------------------------------------------------------------------
# configuration of one example
# --------------------------------------------------------------------------------------------------


@dataclass
class Config:
    mode: str  # "flat" (items are transitions), "nt" (items are [T] rows), "nstep" (n-step recipe)
    buffer: str
    storage: str
    capacity: int
    gamma: float
    float64: bool
    floor: float | None
    with_ids: bool
    with_init: bool
    n_envs: int
    T: int  # nt: the fixed row length; nstep/flat: the largest T of a batch
    n: int  # nstep: n
    p_term: float
    max_len: int
    profile: str
    pool: tuple
    seed: int


def draw_config(data, mode: str) -> Config:
    float64 = "float64" not in SKIP and data.draw(st.booleans(), label="float64")
    width = 64 if float64 else 32
    reward = st.floats(-1e6, 1e6, width=width, allow_nan=False)
    if "underflow" in SKIP:  # no subnormal or near-subnormal rewards
        reward = reward.filter(lambda x: x == 0 or abs(x) > 1e-200)
    pool = tuple(data.draw(st.lists(reward, min_size=1, max_size=6), label="reward pool"))
    low = 0.05 if "underflow" in SKIP else 0.0  # tiny gammas: gamma^k r underflows within an episode
    gamma = data.draw(st.one_of(st.sampled_from(GAMMAS), st.floats(low, 0.9999)), label="gamma")
    with_ids = data.draw(st.booleans(), label="with_ids")
    if mode == "nstep" and "nstep_noids" in SKIP:
        with_ids = True
    n_envs = data.draw(st.integers(1, 4), label="n_envs")
    if mode == "flat" and not with_ids:
        n_envs = 1  # a flat batch without trajectory ids is one env
    p_term = data.draw(st.sampled_from([0.0, 0.5, 0.8, 1.0]), label="p_term")
    floor = None
    if "floor" not in SKIP:
        floor = data.draw(st.sampled_from([None, None, None, 0.0, -1.0, -3.0, 0.5]), label="reward_floor")
        if floor is not None and floor > 0:
            p_term = 0.0  # a positive floor is valid only where nothing terminates
    return Config(
        mode=mode,
        buffer=data.draw(st.sampled_from(["rb", "tdrb", "tdprb"]), label="buffer"),
        storage=data.draw(st.sampled_from(["lazy", "lazy", "memmap"]), label="storage"),
        capacity=data.draw(st.integers(2, 16) if mode == "nt" else st.integers(4, 64), label="capacity"),
        gamma=gamma,
        float64=float64,
        floor=floor,
        with_ids=with_ids,
        with_init=data.draw(st.booleans(), label="with_init"),
        n_envs=n_envs,
        T=data.draw(st.integers(1, 6), label="T"),
        n=data.draw(st.integers(1, 3), label="n"),
        p_term=p_term,
        max_len=data.draw(st.sampled_from([6, 30, 80]), label="max_len"),
        profile=data.draw(st.sampled_from(PROFILES), label="reward profile"),
        pool=pool,
        seed=data.draw(st.integers(0, 2**32 - 1), label="seed"),
    )


# --------------------------------------------------------------------------------------------------
# the ground-truth environments
# --------------------------------------------------------------------------------------------------


@dataclass
class StepRec:
    uid: int
    env: int
    reward: float
    done: bool
    terminated: bool
    truncated: bool
    traj: int
    is_init: bool
    obs: float


class World:
    """``n_envs`` envs, each an endless sequence of episodes; every step is recorded in ``truth``."""

    def __init__(self, cfg: Config, truth: Truth):
        self.cfg, self.truth = cfg, truth
        self.rng = random.Random(cfg.seed)
        self.next_traj = self.rng.choice([0, 0, 17, 10_000])
        self.envs = [dict(ep=None, left=0, kind=None, both=False, traj=None, t=0, obs=0.0) for _ in range(cfg.n_envs)]

    def reward(self) -> float:
        cfg, rng = self.cfg, self.rng
        profile = cfg.profile
        if profile == "pool" or rng.random() < 0.3:
            x = rng.choice(cfg.pool)
        elif profile == "int":
            x = float(rng.randint(-3, 3))
        elif profile == "gauss":
            x = rng.gauss(0.0, 2.0)
        elif profile == "negative":
            x = -rng.uniform(0.0, 3.0)
        elif profile == "positive":
            x = rng.uniform(0.0, 3.0)
        elif profile == "wide":
            x = rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-8.0, 6.0)
        else:  # sparse: -1 per step, some 0s
            x = 0.0 if rng.random() < 0.2 else -1.0
        if not cfg.float64:
            x = f32(x)
        if cfg.floor is not None:
            x = max(x, cfg.floor)
        return float(x)

    def length(self) -> int:
        u = self.rng.random()
        if u < 0.2:
            return 1
        if u < 0.5:
            return self.rng.randint(2, 5)
        if u < 0.8:
            return self.rng.randint(2, 20)
        return self.rng.randint(2, self.cfg.max_len)

    def step(self, i: int, nan: bool = False) -> StepRec:
        cfg, env = self.cfg, self.envs[i]
        if env["left"] == 0:
            env["ep"] = self.truth.new_episode()
            env["left"] = self.length()
            env["t"] = 0
            env["traj"] = self.next_traj
            self.next_traj += 1
            u = self.rng.random()
            # a reset without a done flag is visible only through is_init or a new trajectory id
            can_reset = cfg.with_init or cfg.with_ids
            if u < cfg.p_term:
                env["kind"] = "terminated"
            elif can_reset and u < cfg.p_term + (1 - cfg.p_term) * 0.25:
                env["kind"] = "reset"  # ends without a flag: the env's next row is is_init, with a new id
            else:
                env["kind"] = "truncated"
            env["both"] = env["kind"] == "terminated" and self.rng.random() < 0.15
        reward = math.nan if nan else self.reward()
        last = env["left"] == 1
        kind = env["kind"]
        uid = self.truth.add_step(env["ep"], reward)
        rec = StepRec(
            uid=uid,
            env=i,
            reward=reward,
            done=last and kind in ("terminated", "truncated"),
            terminated=last and kind == "terminated",
            truncated=last and (kind == "truncated" or env["both"]),
            traj=env["traj"],
            is_init=env["t"] == 0,
            obs=env["obs"],
        )
        env["obs"] += 1.0
        env["t"] += 1
        env["left"] -= 1
        if last:
            self.truth.end(env["ep"], kind)
        return rec


def to_td(grid, shape, cfg: Config, ids: bool) -> TensorDict:
    """A collector-like TensorDict of ``StepRec``s laid out as ``shape`` (``grid`` a flat list)."""
    shape = torch.Size(shape)
    n = len(grid)
    assert n == shape.numel()
    rdtype = torch.float64 if cfg.float64 else torch.float32

    def col(values, dtype, trailing=True):
        t = torch.tensor(values, dtype=dtype).reshape(shape)
        return t.unsqueeze(-1) if trailing else t

    obs = col([s.obs for s in grid], torch.float32)
    action = torch.zeros(*shape, 2)
    if n:
        action[..., 0] = 1.0
    root = {
        "uid": col([s.uid for s in grid], torch.int64, False),
        "observation": obs,
        "action": action,
        "next": {
            "observation": obs + 1,
            "reward": col([s.reward for s in grid], rdtype),
            "done": col([s.done for s in grid], torch.bool),
            "terminated": col([s.terminated for s in grid], torch.bool),
            "truncated": col([s.truncated for s in grid], torch.bool),
        },
    }
    if ids:
        root["collector"] = {"traj_ids": col([s.traj for s in grid], torch.int64, False)}
    if cfg.with_init:
        root["is_init"] = col([s.is_init for s in grid], torch.bool)
    return TensorDict(root, batch_size=shape)


# --------------------------------------------------------------------------------------------------
# one example: a buffer, a world, and a sequence of operations
# --------------------------------------------------------------------------------------------------


class Harness:
    def __init__(self, cfg: Config, tmp: Path, data):
        self.cfg, self.tmp, self.data = cfg, tmp, data
        self.truth = Truth(cfg.gamma, cfg.floor)
        self.world = World(cfg, self.truth)
        self.rng = random.Random(cfg.seed ^ 0x5EED)
        self.builds = 0
        self.history: list[str] = []
        self.rb, self.rtg = self.build()
        actor = QValueActor(nn.Linear(1, 2), in_keys=["observation"], spec=OneHot(2))
        self.loss = DQNLoss(actor, action_space="one-hot", delay_value=True)
        if cfg.mode == "nstep":
            self.loss.set_keys(terminated=N_STEP_TERMINATED_KEY)

    # -------------------------------------------------------------- buffer
    def build(self):
        cfg = self.cfg
        self.builds += 1
        if cfg.storage == "lazy":
            storage = LazyTensorStorage(cfg.capacity)
        else:
            storage = LazyMemmapStorage(cfg.capacity, scratch_dir=self.tmp / f"mm{self.builds}")
        if cfg.buffer == "rb":
            rb = ReplayBuffer(storage=storage)
        elif cfg.buffer == "tdrb":
            rb = TensorDictReplayBuffer(storage=storage)
        else:
            rb = TensorDictPrioritizedReplayBuffer(alpha=0.7, beta=0.5, storage=storage)
        if cfg.mode == "nstep":  # the README recipe
            for t in multi_step_transforms(cfg.n, cfg.gamma):
                rb.append_transform(t)
        rtg = DiscountedReturnToGo(cfg.gamma, reward_floor=cfg.floor)
        rtg.attach(rb)
        return rb, rtg

    def ops(self) -> list[str]:
        cfg = self.cfg
        ops = ["write"] * 6 + [
            "empty",
            "setitem",
            "setitem_copy",
            "nan",
            "switch",
            "roundtrip_sd",
            "roundtrip_dumps",
            "targets",
            "end_episodes",
            "empty_buffer",
        ]
        if cfg.mode != "nstep":
            ops += ["add"] * 2
        if cfg.mode == "nt":
            ops += ["empty_flatmask"]
        if cfg.mode == "nstep":
            # rb[i] = rows runs the write-time transforms on the rows: TorchRL's MultiStepTransform would take
            # them for the next time steps of its [num_envs, T] window (it raises IndexError on flat rows)
            ops = [op for op in ops if not op.startswith("setitem")]
        skip = set(SKIP) | {name.split(":", 1)[1] for name in SKIP if name.startswith(cfg.mode + ":")}
        if cfg.with_ids and not cfg.with_init:
            skip.add("switch")  # a write without ids nor is_init could not show the resets the ids show
        if cfg.floor is not None:
            # a NaN reward breaks the promise "every reward >= r_min" that a floor bound rests on
            skip.add("nan")
        if "roundtrip" in skip:
            skip |= {"roundtrip_sd", "roundtrip_dumps"}
        if "setitem" in skip:
            skip |= {"setitem_copy"}
        if "empty" in skip:
            skip |= {"empty_flatmask"}
        return [op for op in ops if op not in skip]

    # -------------------------------------------------------------- batches
    def env_subset(self, ids: bool) -> list[int]:
        n = self.cfg.n_envs
        if not ids or self.cfg.mode == "nstep":
            return list(range(n))
        envs = list(range(n))
        self.rng.shuffle(envs)
        return envs[: self.rng.randint(1, n)]

    def make_write(self, ids: bool, nan: bool = False):
        """Steps the world and returns ``(td, method, description)`` for one write of the example's layout."""
        cfg, rng, world = self.cfg, self.rng, self.world
        nan_at = None
        if cfg.mode in ("nt", "nstep"):
            T = cfg.T if cfg.mode == "nt" else rng.randint(1, cfg.T)
            envs = self.env_subset(ids)
            if nan:
                nan_at = (rng.randrange(len(envs)), rng.randrange(T))
            rows = [[world.step(e, nan=(nan_at == (k, t))) for t in range(T)] for k, e in enumerate(envs)]
            return (
                to_td([s for r in rows for s in r], (len(envs), T), cfg, ids),
                "extend",
                f"[{len(envs)},{T}] envs={envs}",
            )
        # flat: a flattening of an [N, T] batch, env-major, time-major or randomly interleaved
        envs = self.env_subset(ids)
        if not ids:
            envs = [0]
        order = rng.choice(["env_major", "time_major", "interleaved"])
        T = rng.randint(1, cfg.T)
        if order == "interleaved":
            tickets = [e for e in envs for _ in range(rng.randint(0, T))] or [envs[0]]
            rng.shuffle(tickets)
        elif order == "env_major":
            tickets = [e for e in envs for _ in range(T)]
        else:
            tickets = [e for _ in range(T) for e in envs]
        k_nan = rng.randrange(len(tickets)) if nan else None
        steps = [world.step(e, nan=(k == k_nan)) for k, e in enumerate(tickets)]
        return to_td(steps, (len(steps),), cfg, ids), "extend", f"flat[{len(steps)}] {order} envs={envs}"

    def make_add(self, ids: bool):
        cfg, world = self.cfg, self.world
        e = self.rng.randrange(cfg.n_envs) if ids else 0
        if cfg.mode == "nt":
            return to_td([world.step(e) for _ in range(cfg.T)], (cfg.T,), cfg, ids), "add", f"add [{cfg.T}] env={e}"
        return to_td([world.step(e)], (), cfg, ids), "add", f"add [] env={e}"

    def fake_rows(self, shape) -> TensorDict:
        """Rows that are never part of the ground truth (uid -1): for empty batches, which must store nothing."""
        n = torch.Size(shape).numel()
        grid = [StepRec(-1, 0, 1.0, True, True, False, 99_999, True, 0.0) for _ in range(n)]
        return to_td(grid, shape, self.cfg, self.cfg.with_ids)

    # -------------------------------------------------------------- operations
    def do(self, op: str) -> None:
        cfg = self.cfg
        STATS[f"{cfg.mode}:{op}"] += 1
        self.history.append(op)
        if op == "write":
            self.write(*self.make_write(cfg.with_ids))
        elif op == "add":
            self.write(*self.make_add(cfg.with_ids))  # without ids: env 0 (a [T] / [] batch is one env)
        elif op == "nan":
            self.write(*self.make_write(cfg.with_ids, nan=True))
        elif op == "switch":  # a write in the other id mode: accepted, or refused clearly
            ids = not cfg.with_ids
            if cfg.mode == "flat" and not ids:
                steps = [self.world.step(0) for _ in range(self.rng.randint(1, cfg.T))]
                self.write(to_td(steps, (len(steps),), cfg, False), "extend", f"switch flat[{len(steps)}] no ids env=0")
            else:
                self.write(*self.make_write(ids))
        elif op in ("empty", "empty_flatmask"):
            self.write_empty(op)
        elif op in ("setitem", "setitem_copy"):
            self.setitem(copy_rows=op == "setitem_copy")
        elif op in ("roundtrip_sd", "roundtrip_dumps"):
            self.roundtrip(op)
        elif op == "targets":
            self.check_targets()
        elif op == "end_episodes":
            self.rtg.end_episodes()
        elif op == "empty_buffer":
            self.rb.empty()
        else:
            raise AssertionError(op)

    def write(self, td: TensorDict, method: str, what: str) -> None:
        self.history[-1] += f"({what})"
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                getattr(self.rb, method)(td)
        except REFUSABLE_WRITE as error:
            message = str(error).strip()
            if not message:
                raise InvariantViolation(f"{what}: refused without a message ({type(error).__name__})") from error
            key = (self.history[-1].split("(")[0], f"{type(error).__name__}: {message[:90]}")
            REFUSALS[key] += 1
            event(f"refused {key[0]}: {key[1][:60]}")
            self.history[-1] += " -> refused"

    def write_empty(self, op: str) -> None:
        cfg = self.cfg
        if cfg.mode == "flat":
            full = (self.rng.randint(1, 5),)
        else:
            full = (self.rng.randint(1, cfg.n_envs), cfg.T)
        td = self.fake_rows(full)
        mask = torch.zeros(full[:1] if op == "empty" else full, dtype=torch.bool)
        empty = td[mask]
        before = self.snapshot()
        self.history[-1] += f"(shape {tuple(empty.shape)})"
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self.rb.extend(empty)
        except Exception as error:
            raise InvariantViolation(
                f"rb.extend of an EMPTY batch (shape {tuple(empty.shape)}) raised {type(error).__name__}: {error}"
            ) from error
        after = self.snapshot()
        if after[:2] != before[:2]:
            raise InvariantViolation(f"rb.extend of an EMPTY batch changed the buffer: {before} -> {after}")

    def snapshot(self):
        if len(self.rb) == 0:
            return (0, [], [])
        data = self.rb[:]
        return (
            len(self.rb),
            data["uid"].reshape(-1).tolist(),
            data.get(LOWER_BOUND_KEY).reshape(-1).tolist() if LOWER_BOUND_KEY in data.keys(True, True) else [],
        )

    def setitem(self, copy_rows: bool) -> None:
        """``rb[index] = rows``: rows that are their own unfinished episode (fresh rewards, no flags)."""
        cfg, rb = self.cfg, self.rb
        if len(rb) == 0:
            return
        k = self.rng.randint(1, min(3, len(rb)))
        index = torch.tensor(self.rng.sample(range(len(rb)), k))
        if copy_rows:  # rows read from the buffer (they carry a bound), given new contents
            value = rb[torch.tensor([self.rng.randrange(len(rb)) for _ in range(k)])]
        else:
            shape = (k, cfg.T) if cfg.mode == "nt" else (k,)
            value = self.fake_rows(shape)
        n = value.numel()
        rewards = [self.world.reward() for _ in range(n)]
        uids = [self.truth.orphan(r) for r in rewards]
        value.set("uid", torch.tensor(uids).reshape(value.shape))
        rdtype = value.get(("next", "reward")).dtype
        value.set(("next", "reward"), torch.tensor(rewards, dtype=rdtype).reshape(value.get(("next", "reward")).shape))
        if ("next", "original_reward") in value.keys(True, True):
            value.set(("next", "original_reward"), value.get(("next", "reward")).clone())
        for flag in ("done", "terminated", "truncated", N_STEP_TERMINATED_KEY):
            if ("next", flag) in value.keys(True, True):
                value.set(("next", flag), torch.zeros_like(value.get(("next", flag))))
        if ("collector", "traj_ids") in value.keys(True, True):
            value.set(
                ("collector", "traj_ids"),
                torch.arange(n).reshape(value.shape) + 50_000_000 + 100 * len(self.truth.episodes),
            )
        self.history[-1] += f"(index={index.tolist()} shape={tuple(value.shape)} copy={copy_rows})"
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rb[index] = value
        except REFUSABLE as error:
            key = ("setitem", f"{type(error).__name__}: {str(error)[:90]}")
            REFUSALS[key] += 1
            event(f"refused setitem: {key[1][:60]}")
            self.history[-1] += " -> refused"

    def roundtrip(self, op: str) -> None:
        new_rb, new_rtg = self.build()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            path = self.tmp / f"ckpt{self.builds}"
            try:  # saving may be refused (TorchRL: "Cannot save a non-initialized storage.")
                if op == "roundtrip_sd":
                    state = self.rb.state_dict()
                else:
                    self.rb.dumps(path)
            except REFUSABLE as error:
                key = (op, f"{type(error).__name__}: {str(error)[:90]}")
                REFUSALS[key] += 1
                event(f"refused {op}: {key[1][:60]}")
                self.history[-1] += " -> refused"
                return
            if op == "roundtrip_sd":
                new_rb.load_state_dict(copy.deepcopy(state) if self.rng.random() < 0.5 else state)
            else:
                new_rb.loads(path)
        self.rb, self.rtg = new_rb, new_rtg

    # -------------------------------------------------------------- checks
    def fail(self, what: str, uid: int, bound: float, allowed) -> None:
        cfg = self.cfg
        raise InvariantViolation(
            f"{what}: bound {bound!r} of {self.truth.describe(uid)} exceeds the truth "
            f"(allowed: {'only -inf' if allowed is None else float(allowed)!r}, exact {allowed})\n"
            f"  config: {cfg}\n  ops: {' ; '.join(self.history)}"
        )

    def check_storage(self) -> None:
        rb = self.rb
        if len(rb) == 0:
            return
        data = rb[:]
        if LOWER_BOUND_KEY not in data.keys(True, True):
            return  # no stored bound at all: nothing can be above the truth
        uids = data["uid"].reshape(-1).tolist()
        bounds = data.get(LOWER_BOUND_KEY).reshape(-1).tolist()
        assert len(uids) == len(bounds), (data["uid"].shape, data.get(LOWER_BOUND_KEY).shape)
        reward_key = ("next", "original_reward") if self.cfg.mode == "nstep" else ("next", "reward")
        rewards = data.get(reward_key).reshape(-1).tolist()
        for uid, bound, reward in zip(uids, bounds, rewards):
            try:
                ep, t = self.truth.step(uid)
            except KeyError:
                raise InvariantViolation(
                    f"a stored row has uid {uid}, never written (an empty batch stored rows?)"
                    f"\n  ops: {' ; '.join(self.history)}"
                )
            truth_reward = ep.rewards[t]
            assert (math.isnan(truth_reward) and math.isnan(reward)) or reward == truth_reward, (
                f"test bug: uid {uid} stored reward {reward} != generated {truth_reward}"
            )
            STATS["stored rows checked"] += 1
            if bound == NEG_INF:
                continue
            STATS["finite stored bounds checked"] += 1
            allowed = self.truth.allowed(uid)
            if math.isnan(bound) or allowed is None or Fraction(bound) > allowed:
                self.fail(f"stored bound after {self.history[-1]}", uid, bound, allowed)

    def check_targets(self) -> None:
        """``lower_bound(DQNLoss, rb)``: each bounded target is ``max(f, y)``, with ``f`` below the truth."""
        rb, cfg = self.rb, self.cfg
        if len(rb) == 0:
            return
        batches = [rb[:]]
        torch.manual_seed(cfg.seed % 2**31 + len(self.history))
        batches.append(rb.sample(self.rng.randint(1, 8)))
        for batch in batches:
            reward = batch.get(("next", "reward"))
            scale = self.rng.choice([0.0, 1.0, 10.0, 1e4])
            next_value = (torch.randn(reward.shape, dtype=torch.float64) * scale).to(reward.dtype)
            loss = self.loss
            loss.make_value_estimator(gamma=cfg.gamma)
            y = loss.value_estimator.value_estimate(batch.clone(), next_value=next_value.clone())
            try:
                lower_bound(loss, rb)
            except REFUSABLE as error:
                # e.g. a gamma that the loss's float32 discount tensor rounds to a different value (1e-150 -> 0)
                key = ("lower_bound", f"{type(error).__name__}: {str(error)[:90]}")
                REFUSALS[key] += 1
                event(f"refused lower_bound: {key[1][:60]}")
                return
            target = loss.value_estimator.value_estimate(batch.clone(), next_value=next_value.clone())
            uids = batch["uid"].reshape(-1).tolist()
            bounds = batch.get(LOWER_BOUND_KEY).reshape(-1).tolist()
            ys, ts = y.reshape(-1).tolist(), target.reshape(-1).tolist()
            narrow = target.dtype == torch.float32 and batch.get(LOWER_BOUND_KEY).dtype == torch.float64
            for uid, f, yy, tt in zip(uids, bounds, ys, ts):
                fd = narrow_down_f32(f) if narrow else f
                expected = math.nan if math.isnan(yy) or math.isnan(fd) else max(fd, yy)  # torch.maximum
                if not (tt == expected or (math.isnan(tt) and math.isnan(expected))):
                    raise InvariantViolation(
                        f"bounded target {tt!r} != max(f={fd!r}, y={yy!r}) for {self.truth.describe(uid)}"
                        f"\n  ops: {' ; '.join(self.history)}"
                    )
                STATS["targets checked"] += 1
                if tt > yy:
                    STATS["targets raised by the bound"] += 1
                    allowed = self.truth.allowed(uid)
                    if allowed is None or Fraction(tt) > allowed:
                        self.fail("bounded target (the bound it used)", uid, tt, allowed)


def run_example(mode: str, data) -> None:
    cfg = draw_config(data, mode)
    with tempfile.TemporaryDirectory() as tmp:
        harness = Harness(cfg, Path(tmp), data)
        ops = harness.ops()
        for _ in range(data.draw(st.integers(1, 25), label="number of operations")):
            harness.do(data.draw(st.sampled_from(ops), label="op"))
            harness.check_storage()
        harness.check_targets()


@pytest.mark.parametrize("mode", ["flat", "nt", "nstep"])
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=DERANDOMIZE,
    database=None,
    phases=tuple(Phase) if SHRINK else tuple(p for p in Phase if p != Phase.shrink),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_bound_invariant(mode, data):
    run_example(mode, data)
