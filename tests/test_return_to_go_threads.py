"""``DiscountedReturnToGo`` under concurrency: several threads extending one buffer, and a prefetching sampler.

The bookkeeping runs in the buffer's writer, inside ``ReplayBuffer.extend``'s write lock, so each batch and the
back-fill it triggers are one step for every other thread. The expected bound of every transition comes from
an independent plain-Python computation over the episodes each thread generated.
"""

from __future__ import annotations

import math
import random
import sys
import threading

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from transitions import transitions

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo

GAMMA = 0.9


class EnvStream:
    """One thread's envs: flat time-major batches of random length, episodes spanning batches, each row tagged
    with a unique id whose true bound is recorded in ``expected``."""

    def __init__(self, thread: int, num_envs: int, expected: dict[int, float], seed: int) -> None:
        self.rng = random.Random(seed)
        self.thread, self.num_envs, self.expected = thread, num_envs, expected
        self.next_traj = thread * 1_000_000
        self.next_uid = thread * 1_000_000
        self.episodes = [self._new_episode() for _ in range(num_envs)]

    def _new_episode(self) -> dict:
        length = self.rng.randint(1, 25)
        end = self.rng.choice(["terminated", "terminated", "truncated"])
        rewards = [self.rng.choice([-1.0, 0.0, 0.5, 2.0]) for _ in range(length)]
        uids = list(range(self.next_uid, self.next_uid + length))
        self.next_uid += length
        ret = 0.0
        for uid, reward in zip(reversed(uids), reversed(rewards)):
            ret = reward + GAMMA * ret
            self.expected[uid] = ret if end == "terminated" else -math.inf
        self.next_traj += 1
        return {"traj": self.next_traj, "rewards": rewards, "uids": uids, "end": end, "t": 0}

    def batch(self) -> TensorDict:
        rows = []
        for _ in range(self.rng.randint(1, 12)):
            for env in range(self.num_envs):
                ep = self.episodes[env]
                t = ep["t"]
                last = t == len(ep["rewards"]) - 1
                rows.append((ep["traj"], ep["rewards"][t], ep["uids"][t], last, last and ep["end"] == "terminated"))
                ep["t"] += 1
                if last:
                    self.episodes[env] = self._new_episode()
        traj, reward, uid, done, terminated = zip(*rows)
        done, terminated = torch.tensor(done), torch.tensor(terminated)
        return transitions(
            terminated, reward, truncated=done & ~terminated, traj_ids=traj, entries={"uid": torch.tensor(uid)}
        )

    def unfinished(self) -> None:
        """Episodes still running when the stream stops have no bound."""
        for ep in self.episodes:
            for uid in ep["uids"]:
                self.expected[uid] = -math.inf


@pytest.fixture
def fast_thread_switches():
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as possible, to interleave extends
    yield
    sys.setswitchinterval(interval)


def _check_stored(rb, expected):
    stored = rb.storage[:]
    got = stored[LOWER_BOUND_KEY].reshape(-1).double().tolist()
    want = [expected[u] for u in stored["uid"].tolist()]
    bad = [
        (u, g, w)
        for u, g, w in zip(stored["uid"].tolist(), got, want)
        if not (g == w or (math.isfinite(w) and abs(g - w) <= 1e-5 * max(1.0, abs(w))))
    ]
    assert not bad, f"{len(bad)} of {len(got)} stored bounds are wrong, e.g. (uid, stored, true) {bad[:5]}"


@pytest.mark.parametrize("capacity", [100_000, 300])  # never full, and wrapping around many times
@pytest.mark.parametrize("seed", range(3))
def test_threads_extending_one_buffer_give_exact_bounds(seed, capacity, fast_thread_switches):
    num_threads, batches_per_thread = 3, 40
    expected: dict[int, float] = {}
    streams = [EnvStream(k, num_envs=k + 1, expected=expected, seed=100 * seed + k) for k in range(num_threads)]
    rb = DiscountedReturnToGo(GAMMA).attach(TensorDictReplayBuffer(storage=LazyTensorStorage(capacity)))
    batches = [[s.batch() for _ in range(batches_per_thread)] for s in streams]
    for s in streams:
        s.unfinished()
    order = []
    start = threading.Barrier(num_threads)

    def write(k):
        start.wait()
        for batch in batches[k]:
            rb.extend(batch)
            order.append(k)

    threads = [threading.Thread(target=write, args=(k,)) for k in range(num_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(order) == num_threads * batches_per_thread >= 100
    switches = sum(a != b for a, b in zip(order, order[1:]))
    assert switches >= 10, f"the threads barely interleaved ({switches} switches): the test proves nothing"
    _check_stored(rb, expected)


def test_prefetching_sampler_never_sees_a_half_written_back_fill(fast_thread_switches):
    """A writer thread and a prefetching sampler: every sampled bound is -inf or the true one, and the rows of
    one episode in a sample are back-filled all together or not at all."""
    expected: dict[int, float] = {}
    stream = EnvStream(0, num_envs=3, expected=expected, seed=7)
    batches = [stream.batch() for _ in range(150)]
    stream.unfinished()
    episode_of = {}
    for batch in batches:
        for traj, uid in zip(batch["collector", "traj_ids"].tolist(), batch["uid"].tolist()):
            episode_of[uid] = traj
    rb = DiscountedReturnToGo(GAMMA).attach(
        TensorDictReplayBuffer(storage=LazyTensorStorage(400), batch_size=256, prefetch=3)
    )
    rb.extend(batches[0])
    done = threading.Event()

    def write():
        for batch in batches[1:]:
            rb.extend(batch)
        done.set()

    writer = threading.Thread(target=write)
    writer.start()
    samples = 0
    while not done.is_set() or samples < 20:
        sample = rb.sample()
        samples += 1
        by_episode: dict[int, set[bool]] = {}
        for uid, bound in zip(sample["uid"].tolist(), sample[LOWER_BOUND_KEY].reshape(-1).double().tolist()):
            want = expected[uid]
            assert bound == -math.inf or abs(bound - want) <= 1e-5 * max(1.0, abs(want)), (uid, bound, want)
            if math.isfinite(want):
                by_episode.setdefault(episode_of[uid], set()).add(math.isfinite(bound))
        torn = [ep for ep, states in by_episode.items() if len(states) > 1]
        assert not torn, f"episodes {torn} are half back-filled in one sample"
    writer.join()
    _check_stored(rb, expected)
