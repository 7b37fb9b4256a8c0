"""Sub-trajectory sampling (``td_lambda``, ``retrace``, ``opt_tight``) follows real trajectories across writes.

The training loop writes each collector batch flattened env by env, so with ``E`` envs and ``T``-step batches a
trajectory is stored as ``T``-row chunks interleaved with the other envs' chunks. The reference here is a
simulation that knows every row: the rows of each episode in time order, by a row id stored with them. A
sampled slice must be ``slice_len`` consecutive rows of one episode that are all still stored.
"""

from __future__ import annotations

import random

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, SliceSampler, TensorDictReplayBuffer
from transitions import transitions

from torchrl_lb.trainer.methods import sequence_sampler


class ChunkedEpisodes:
    """``num_envs`` envs whose episodes (random lengths, ending terminated or truncated) are written as the loop
    writes collector batches: ``[num_envs, steps]``, flattened env-major. Each row carries its id, the
    collector's trajectory id (a new one per episode) and the ``StepCounter`` step."""

    def __init__(self, num_envs: int, seed: int, max_len: int = 16) -> None:
        self.rng = random.Random(seed)
        self.max_len = max_len
        self.episodes: dict[int, list[int]] = {}  # trajectory id -> row ids, in time order
        self.terminated: dict[int, bool] = {}  # trajectory id -> whether it ends terminated (else truncated)
        self.terminal_rows: set[int] = set()  # row ids whose next state is terminal
        self.num_rows = 0
        self.next_traj = 0
        self.envs = [self._new_episode() for _ in range(num_envs)]

    def _new_episode(self) -> dict:
        traj, self.next_traj = self.next_traj, self.next_traj + 1
        self.episodes[traj] = []
        self.terminated[traj] = self.rng.random() < 0.5
        return {"traj": traj, "step": 0, "length": self.rng.randint(1, self.max_len)}

    def batch(self, steps: int) -> TensorDict:
        rows = []
        for env_index in range(len(self.envs)):
            for _ in range(steps):
                env = self.envs[env_index]
                ends = env["step"] + 1 == env["length"]
                terminated = ends and self.terminated[env["traj"]]
                rows.append((self.num_rows, env["traj"], env["step"], terminated, ends and not terminated))
                self.episodes[env["traj"]].append(self.num_rows)
                if terminated:
                    self.terminal_rows.add(self.num_rows)
                self.num_rows += 1
                env["step"] += 1
                if ends:
                    self.envs[env_index] = self._new_episode()
        row_id, traj, step, terminated, truncated = (torch.tensor(column) for column in zip(*rows))
        return transitions(terminated, truncated=truncated, traj_ids=traj, step_count=step, entries={"row_id": row_id})

    def windows(self, alive: set[int], slice_len: int) -> set[tuple[int, ...]]:
        """Every run of ``slice_len`` consecutive rows of one episode whose rows are all stored."""
        out = set()
        for rows in self.episodes.values():
            for start in range(len(rows) - slice_len + 1):
                window = tuple(rows[start : start + slice_len])
                if all(row in alive for row in window):
                    out.add(window)
        return out


def check_batch(batch: TensorDict, sim: ChunkedEpisodes, windows: set, slice_len: int) -> list[tuple[int, ...]]:
    """Checks a sampled batch against the reference; returns its slices as row-id tuples."""
    slices = batch.view(-1, slice_len)
    found = []
    for b in range(slices.shape[0]):
        window = tuple(slices[b]["row_id"].tolist())
        assert window in windows, f"slice {window} is not {slice_len} consecutive stored rows of one episode"
        found.append(window)
        truncated = slices[b]["next", "truncated"].reshape(-1).tolist()
        done = slices[b]["next", "done"].reshape(-1).tolist()
        terminated = slices[b]["next", "terminated"].reshape(-1).tolist()
        # the sampler marks the slice end truncated and done; inside, no row ends anything
        assert truncated == [False] * (slice_len - 1) + [True]
        assert done == [False] * (slice_len - 1) + [True]
        # termination is the stored one: only at the last row, and only if the episode terminates there
        assert terminated == [False] * (slice_len - 1) + [window[-1] in sim.terminal_rows]
    return found


@pytest.mark.parametrize(
    "num_envs,steps,slice_len,storage",
    [
        (2, 4, 6, "tensor"),
        (2, 4, 11, "tensor"),
        (3, 2, 5, "tensor"),
        (1, 3, 4, "tensor"),
        (2, 4, 6, "memmap"),
    ],
)
def test_slices_span_chunks_and_follow_episodes_through_the_ring(num_envs, steps, slice_len, storage, tmp_path):
    """Flattened env-major writes of short chunks, a ring of a size no chunk divides (it wraps mid-episode):
    every slice is a stored run of one episode, and over many samples most such runs come up."""
    torch.manual_seed(0)
    sim = ChunkedEpisodes(num_envs, seed=num_envs * 10 + steps)
    capacity = 61
    storage = LazyTensorStorage(capacity) if storage == "tensor" else LazyMemmapStorage(capacity, scratch_dir=tmp_path)
    rb = TensorDictReplayBuffer(storage=storage, sampler=sequence_sampler(slice_len), batch_size=4 * slice_len)
    seen, possible = set(), set()
    across_writes = across_seam = ending_terminated = 0
    for iteration in range(40):
        rb.extend(sim.batch(steps))
        alive = set(rb[:]["row_id"].tolist())
        windows = sim.windows(alive, slice_len)
        if not windows:
            continue
        possible |= windows
        batch = rb.sample()
        for window, slots in zip(check_batch(batch, sim, windows, slice_len), batch["index"].view(-1, slice_len)):
            seen.add(window)
            across_writes += window[0] // (num_envs * steps) != window[-1] // (num_envs * steps)
            across_seam += bool((slots.diff() < 0).any())  # from the ring's last slots to its first ones
            ending_terminated += window[-1] in sim.terminal_rows
    assert len(rb) == capacity
    assert across_writes > 0 and across_seam > 0 and ending_terminated > 0
    assert len(seen) > 0.5 * len(possible)  # the sampler reaches runs all over the storage


def test_a_trajectory_id_reused_with_repeated_steps_is_refused():
    """Ids repeat only if a collector restarts its numbering with rows of the old one still stored; TorchRL's
    fragmented index then raises instead of mixing the two trajectories."""
    sim = ChunkedEpisodes(1, seed=0, max_len=50)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), sampler=sequence_sampler(3), batch_size=6)
    first = sim.batch(5)
    rb.extend(first)
    rb.extend(first.clone().set("row_id", first["row_id"] + 100))
    with pytest.raises(RuntimeError, match="duplicate"):
        rb.sample()


def test_without_fragmented_the_chunks_were_the_trajectories():
    """What this replaced: TorchRL's SliceSampler without ``fragmented`` cuts trajectories at every chunk of the
    flattened env-major writes, so slices longer than a chunk cannot be drawn at all."""
    sim = ChunkedEpisodes(2, seed=1, max_len=40)
    rb = TensorDictReplayBuffer(
        storage=LazyTensorStorage(200),
        batch_size=12,
        sampler=SliceSampler(slice_len=6, traj_key=("collector", "traj_ids"), strict_length=True),
    )
    for _ in range(10):
        rb.extend(sim.batch(4))
    with pytest.raises(RuntimeError, match="sufficient length"):
        rb.sample()


def test_sequence_sampler_refuses_a_bad_slice_length():
    with pytest.raises(ValueError, match="slice_len"):
        sequence_sampler(0)


def test_which_slices_a_seed_draws_follows_the_values_of_the_trajectory_ids():
    """Why the sub-trajectory methods needed the multi-process collectors' ids renumbered in arrival order
    (ArrivalOrderTrajIds; BENCHMARKS.md): the sampler packs the rows sorted by trajectory id, so the same stored
    rows under ids that TorchRL's workers drew from their pool in another order give other samples under one
    seed. (If TorchRL ever packs by position instead, this fails: the renumbering is then no longer needed for
    repeatable runs, and BENCHMARKS.md should say so.)"""

    def draw(ids: list[int]) -> list[float]:
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(16), batch_size=6, sampler=sequence_sampler(3))
        rb.extend(
            TensorDict(
                {
                    "row": torch.arange(10.0),
                    ("collector", "traj_ids"): torch.tensor(ids),
                    "step_count": torch.tensor([0, 1, 2, 3, 4] * 2),
                },
                [10],
            )
        )
        torch.manual_seed(0)
        return rb.sample()["row"].tolist()

    first, swapped = draw([7] * 5 + [8] * 5), draw([8] * 5 + [7] * 5)
    assert sorted(first) == sorted(swapped)  # the same slices of the same two trajectories, ...
    assert first != swapped  # ... drawn in the other order
