"""``multi_step_transforms`` against TorchRL's own option, ``MultiStepTransform(n, gamma, done_keys=[...])``.

Leaving ``"terminated"`` out of MultiStep's ``done_keys`` makes it gather the flag from the row whose next
observation it uses, as ``KeepNextTermination`` does; the difference is where the one-step flag goes. The data:
several envs, episodes ending terminated or truncated (inside the n-step window too) and split across writes.
"""

from __future__ import annotations

import math
import random

import pytest
import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import MultiStepTransform
from transitions import transitions

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo
from torchrl_lb.transforms import N_STEP_TERMINATED_KEY, FlattenBatch, multi_step_transforms

N, GAMMA = 3, 0.9


def streams(num_envs: int, steps: int, writes: int, seed: int, terminated_key: str = "terminated"):
    """``writes`` collector-like ``[num_envs, steps]`` batches with a row id, a trajectory id per episode and
    ``is_init``; ``terminated_key`` is the termination flag (e.g. an end of life that is not ``done``)."""
    rng = random.Random(seed)
    traj = list(range(num_envs))
    next_traj, first, row_id = num_envs, [True] * num_envs, 0
    batches = []
    for _ in range(writes):
        cols = {
            k: [[None] * steps for _ in range(num_envs)]
            for k in ("row", "traj", "init", "reward", "terminated", "truncated")
        }
        for e in range(num_envs):
            for t in range(steps):
                terminated = rng.random() < 0.15
                truncated = not terminated and rng.random() < 0.1
                values = dict(
                    row=row_id,
                    traj=traj[e],
                    init=first[e],
                    reward=rng.uniform(-1, 1),
                    terminated=terminated,
                    truncated=truncated,
                )
                for k, v in values.items():
                    cols[k][e][t] = v
                row_id += 1
                first[e] = terminated or truncated
                if first[e]:
                    traj[e], next_traj = next_traj, next_traj + 1
        obs = torch.randn(num_envs, steps, 2)
        batches.append(
            transitions(
                cols["terminated"],
                cols["reward"],
                truncated=cols["truncated"],
                traj_ids=cols["traj"],
                is_init=cols["init"],
                observation=obs,
                next_observation=obs + 1,
                terminated_key=terminated_key,
                entries={"row_id": torch.tensor(cols["row"])},
            )
        )
    return batches


def fill(transforms, batches, attach_return: bool = False) -> TensorDictReplayBuffer:
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10_000))
    for transform in transforms:
        rb.append_transform(transform)
    if attach_return:
        DiscountedReturnToGo(GAMMA).attach(rb)
    for batch in batches:
        rb.extend(batch.clone())
    return rb


def torchrl_option():
    """TorchRL's own way: MultiStep gathers ``("next", "terminated")`` like the observation."""
    return [FlattenBatch(), MultiStepTransform(N, GAMMA, done_keys=["done", "truncated"])]


def reference_returns(batches) -> dict[int, float]:
    """Row id -> discounted one-step return to its episode's termination (absent: never terminates)."""
    rows = {}
    for batch in batches:
        for row in batch.reshape(-1).unbind(0):
            rows.setdefault(int(row["collector", "traj_ids"]), []).append(
                (int(row["row_id"]), float(row["next", "reward"]), bool(row["next", "terminated"]))
            )
    out = {}
    for episode in rows.values():
        if not episode[-1][2]:
            continue
        ret = 0.0
        for row_id, reward, _ in reversed(episode):
            ret = reward + GAMMA * ret
            out[row_id] = ret
    return out


@pytest.mark.parametrize("num_envs,steps", [(3, 7), (2, 4), (1, 5)])
def test_the_n_step_flag_is_torchrl_done_keys_option(num_envs, steps):
    """Same rows, same n-step rewards and next observations; our ``n_step_terminated`` is what TorchRL's
    option writes under ``("next", "terminated")``, and ours keeps the row's own flag there."""
    batches = streams(num_envs, steps, writes=8, seed=num_envs * 10 + steps)
    ours, theirs = fill(multi_step_transforms(N, GAMMA), batches)[:], fill(torchrl_option(), batches)[:]
    assert torch.equal(ours["row_id"], theirs["row_id"])
    assert torch.equal(ours["next", N_STEP_TERMINATED_KEY], theirs["next", "terminated"])
    for key in theirs.keys(True, True):
        if key not in (("next", "terminated"), "index"):
            assert torch.equal(ours[key], theirs[key]), key
    own = {int(r["row_id"]): bool(r["next", "terminated"]) for b in batches for r in b.reshape(-1).unbind(0)}
    assert ours["next", "terminated"].reshape(-1).tolist() == [own[i] for i in ours["row_id"].tolist()]
    # the rows where the two differ: those up to n - 1 steps before a termination
    before_termination = ours["next", N_STEP_TERMINATED_KEY] & ~ours["next", "terminated"]
    assert before_termination.any()
    assert not (theirs["next", "terminated"] == ours["next", "terminated"]).all()


def test_torchrl_option_loses_the_flag_the_return_bound_reads():
    """``nstep_lb_dr``: the stored return-to-go is computed on the rows as stored, from the one-step rewards and
    the one-step ``terminated``. With TorchRL's option the rows before a termination would be stored terminated,
    so their returns would stop early ("bounds" that are not the return, some above it): it is refused."""
    batches = streams(3, 7, writes=10, seed=1)
    reference = reference_returns(batches)
    stored = fill(multi_step_transforms(N, GAMMA), batches, attach_return=True)[:]
    expected = torch.tensor([reference.get(i, -math.inf) for i in stored["row_id"].tolist()], dtype=torch.float64)
    bound = stored[LOWER_BOUND_KEY].reshape(-1).double()
    assert bool((torch.isclose(bound, expected, atol=1e-5) | ((bound == expected) & torch.isinf(expected))).all())
    with pytest.raises(ValueError, match="done_keys"):
        fill(torchrl_option(), batches, attach_return=True)


def test_a_termination_key_other_than_terminated_keeps_its_one_step_value():
    """A termination flag MultiStep does not know (e.g. an end of life) is not gathered: the row keeps its own,
    and ``n_step_terminated`` is the flag of the n-step next observation."""
    batches = streams(2, 6, writes=6, seed=2, terminated_key="end_of_life")
    ours = fill(multi_step_transforms(N, GAMMA, terminated_key="end_of_life"), batches)[:]
    reference = fill(
        multi_step_transforms(N, GAMMA),
        [b.rename_key_(("next", "end_of_life"), ("next", "terminated")) for b in (b.clone() for b in batches)],
    )[:]
    assert torch.equal(ours["next", "end_of_life"], reference["next", "terminated"])
    assert torch.equal(ours["next", N_STEP_TERMINATED_KEY], reference["next", N_STEP_TERMINATED_KEY])
