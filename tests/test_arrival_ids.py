"""ArrivalOrderTrajIds: trajectory ids numbered by first appearance, whatever order the workers drew theirs in.

The reference is a simulation that knows every episode by (row, episode index): rows of ``[rows, steps]``
batches (worker by worker, env by env, as the multi-process collectors gather them) run episodes of random
lengths, ended by a done row or cut by a reset (a checkpoint's, with no done row); the raw ids come from one
shared pool in a random order among the rows that ask at the same step, as TorchRL's workers race for it.
"""

from __future__ import annotations

import random

import pytest
import torch
from tensordict import TensorDict

from torchrl_lb.collectors import ArrivalOrderTrajIds

TRAJ, DONE = ("collector", "traj_ids"), ("next", "done")


def simulate(rows: int, steps: int, batches: int, *, seed: int, race: int, cut_after: tuple[int, ...] = ()):
    """``batches`` batches of raw ids and done flags, and each row's episode identity ``(row, k)``.
    ``race`` seeds the order in which rows that start an episode at the same step draw from the pool;
    after each batch in ``cut_after`` every row starts a new episode without a done row (a reset)."""
    lengths, order_rng = random.Random(seed), random.Random(race)
    pool = 0
    left = [0] * rows  # steps left in each row's episode (0: it must start a new one)
    episode = [-1] * rows
    raw = [0] * rows
    out = []
    for b in range(batches):
        ids = torch.empty(rows, steps, dtype=torch.long)
        done = torch.zeros(rows, steps, 1, dtype=torch.bool)
        identity = [[None] * steps for _ in range(rows)]
        for t in range(steps):
            starting = [r for r in range(rows) if left[r] == 0]
            for r in starting:  # the episodes: the same whatever the race
                episode[r] += 1
                left[r] = lengths.randint(1, 2 * steps)
            order_rng.shuffle(starting)
            for r in starting:  # the race for the shared pool
                raw[r], pool = pool, pool + 1
            for r in range(rows):
                ids[r, t] = raw[r]
                identity[r][t] = (r, episode[r])
                left[r] -= 1
                done[r, t] = left[r] == 0
        out.append((TensorDict({TRAJ: ids, DONE: done}, [rows, steps]), identity))
        if b in cut_after:
            left = [0] * rows
    return out


def reference_numbers(batches) -> list[torch.Tensor]:
    """Each episode numbered by its first row, the batches read row-major."""
    number: dict[tuple[int, int], int] = {}
    out = []
    for data, identity in batches:
        rows, steps = data.batch_size
        expected = torch.empty(rows, steps, dtype=torch.long)
        for r in range(rows):
            for t in range(steps):
                expected[r, t] = number.setdefault(identity[r][t], len(number))
        out.append(expected)
    return out


@pytest.mark.parametrize("rows,steps", [(2, 5), (4, 3), (1, 7), (6, 1)])
@pytest.mark.parametrize("cut_after", [(), (2,), (0, 3)])
@pytest.mark.parametrize("forget_at_cuts", [False, True])
def test_numbers_follow_arrival_not_the_race(rows, steps, cut_after, forget_at_cuts):
    runs = [simulate(rows, steps, 8, seed=rows * steps, race=race, cut_after=cut_after) for race in (0, 1, 2)]
    assert any(not torch.equal(a[TRAJ], b[TRAJ]) for (a, _), (b, _) in zip(runs[0], runs[1])) or rows == 1
    expected = reference_numbers(runs[0])
    for run in runs:
        renumber = ArrivalOrderTrajIds()
        got = []
        for b, (data, _) in enumerate(run):
            got.append(renumber(data.clone())[TRAJ])
            if forget_at_cuts and b in cut_after:  # what the loop's checkpoint reset does
                renumber.forget_open()
                assert renumber.open_raw.numel() == 0
        assert [g.tolist() for g in got] == [e.tolist() for e in expected]


def test_a_restored_numbering_goes_on_as_the_uninterrupted_one():
    batches = simulate(4, 5, 10, seed=3, race=0, cut_after=(3,))
    uninterrupted = ArrivalOrderTrajIds()
    expected = [uninterrupted(data.clone())[TRAJ] for data, _ in batches]
    first = ArrivalOrderTrajIds()
    for data, _ in batches[:4]:
        first(data.clone())
    state = first.state_dict()
    resumed = ArrivalOrderTrajIds()
    resumed.load_state_dict({key: value.clone() for key, value in state.items()})
    assert [resumed(data.clone())[TRAJ].tolist() for data, _ in batches[4:]] == [e.tolist() for e in expected[4:]]


def test_forgets_a_trajectory_at_its_done_row_only():
    renumber = ArrivalOrderTrajIds()
    batch = TensorDict(
        {TRAJ: torch.tensor([[5, 5], [2, 2]]), DONE: torch.tensor([[[False], [True]], [[False], [False]]])}, [2, 2]
    )
    assert renumber(batch)[TRAJ].tolist() == [[0, 0], [1, 1]]
    assert renumber.open_raw.tolist() == [2] and renumber.open_new.tolist() == [1]
    # row 1's trajectory is absent from the next batch (a worker of an async collector): it stays open
    batch = TensorDict({TRAJ: torch.tensor([[7, 7]]), DONE: torch.zeros(1, 2, 1, dtype=torch.bool)}, [1, 2])
    assert renumber(batch)[TRAJ].tolist() == [[2, 2]]
    batch = TensorDict({TRAJ: torch.tensor([[2, 2]]), DONE: torch.zeros(1, 2, 1, dtype=torch.bool)}, [1, 2])
    assert renumber(batch)[TRAJ].tolist() == [[1, 1]]


def test_refuses_padding_ids():
    batch = TensorDict({TRAJ: torch.tensor([[-1, -1], [4, 4]]), DONE: torch.zeros(2, 2, 1, dtype=torch.bool)}, [2, 2])
    with pytest.raises(ValueError, match="Negative trajectory ids"):
        ArrivalOrderTrajIds()(batch)


def test_refuses_done_flags_that_do_not_match_the_ids():
    batch = TensorDict(
        {TRAJ: torch.zeros(2, 3, dtype=torch.long), DONE: torch.zeros(2, 3, 2, dtype=torch.bool)}, [2, 3]
    )
    with pytest.raises(ValueError, match="12 entries for 6 trajectory ids"):
        ArrivalOrderTrajIds()(batch)
