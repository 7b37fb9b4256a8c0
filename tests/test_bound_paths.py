"""Regression tests: every public way into a bounded buffer and out to the loss keeps the bound at or below the
exact discounted return, or is refused with a message that names the fix.

Each test is one path a sweep of the public API found open; the exact returns are computed here with
``fractions.Fraction`` (the discount taken as the Python float the user gave), never by the library.
"""

from __future__ import annotations

import random
import warnings
from fractions import Fraction

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.collectors.utils import split_trajectories
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer
from torchrl.data.replay_buffers.writers import RoundRobinWriter
from torchrl.envs import RewardScaling
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo, LowerBoundedTDEstimator, lower_bound
from torchrl_lb.data import HindsightReplayBuffer, goal_distance_bound
from torchrl_lb.transforms import N_STEP_TERMINATED_KEY, multi_step_transforms

NEG_INF = float("-inf")


def steps(rewards, terminated, truncated=None, traj=None, dtype=torch.float32) -> TensorDict:
    """A flat batch of transitions (one env unless ``traj`` says otherwise)."""
    n = len(rewards)
    terminated = torch.tensor(terminated, dtype=torch.bool).view(n, 1)
    truncated = torch.zeros_like(terminated) if truncated is None else torch.tensor(truncated).view(n, 1)
    data = {
        "observation": torch.arange(n, dtype=torch.float32).view(n, 1).expand(n, 3).clone(),
        "action": torch.nn.functional.one_hot(torch.zeros(n, dtype=torch.long), 2),
        "next": {
            "observation": torch.zeros(n, 3),
            "reward": torch.tensor(rewards, dtype=dtype).view(n, 1),
            "done": terminated | truncated,
            "terminated": terminated,
            "truncated": truncated,
        },
    }
    if traj is not None:
        data["collector"] = {"traj_ids": torch.tensor(traj)}
    return TensorDict(data, [n])


def bounds(rb) -> list[float]:
    return rb[:][LOWER_BOUND_KEY].reshape(-1).tolist()


def exact_returns(rewards, gamma) -> list[Fraction]:
    """Exact discounted return-to-go of each step of one terminated episode."""
    out, ret = [], Fraction(0)
    for r in reversed(rewards):
        ret = Fraction(float(r)) + Fraction(gamma) * ret
        out.append(ret)
    return out[::-1]


def dqn_loss(gamma: float) -> DQNLoss:
    loss = DQNLoss(
        QValueActor(nn.Linear(3, 2), in_keys=["observation"], action_space="one-hot"),
        action_space="one-hot",
        delay_value=True,
    )
    loss.make_value_estimator(gamma=gamma)
    return loss


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        yield


# ------------------------------------------------------------------------------------------- the six paths


def test_sample_time_reward_transform_added_after_writing_is_refused():
    """The offline flow: write once, then add a sample-time reward transform. Refused at sample and at
    lower_bound, since the stored bounds are in the units of the stored rewards."""
    rb = DiscountedReturnToGo(0.5).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.extend(steps([1.0, 1.0], [False, True]))
    assert bounds(rb) == [1.5, 1.0]
    rb.append_transform(RewardScaling(0.0, 0.1, in_keys=[("next", "reward")]))
    with pytest.raises(ValueError, match="invert=True"):
        rb.sample(2)
    with pytest.raises(ValueError, match="invert=True"):
        lower_bound(dqn_loss(0.5), rb)


@pytest.mark.parametrize("cls", ["rb", "tdrb", "hindsight"])
def test_empty_batches_store_nothing(cls):
    def make():
        if cls == "hindsight":
            return HindsightReplayBuffer(lambda a, g: -torch.ones(a.shape[:-1]), 0.5, storage=LazyTensorStorage(10))
        return DiscountedReturnToGo(0.5).attach(
            (ReplayBuffer if cls == "rb" else TensorDictReplayBuffer)(storage=LazyTensorStorage(10))
        )

    data = steps([1.0, 1.0], [False, False], traj=[0, 0])
    if cls == "hindsight":
        data["achieved_goal"] = data["desired_goal"] = torch.zeros(2, 2)
        data["next", "achieved_goal"] = data["next", "desired_goal"] = torch.zeros(2, 2)
    nothing = torch.zeros(2, dtype=torch.bool)
    fresh = make()
    assert fresh.extend(data[nothing]).numel() == 0 and len(fresh) == 0  # before anything was stored
    rb = make()
    rb.extend(data)
    pending = rb.num_pending if cls == "hindsight" else rb.writer.num_pending
    assert rb.extend(data[nothing]).numel() == 0
    assert len(rb) == (0 if cls == "hindsight" else 2)
    assert (rb.num_pending if cls == "hindsight" else rb.writer.num_pending) == pending


@pytest.mark.parametrize("how", ["state_dict", "dumps"])
def test_state_made_with_another_gamma_is_refused(how, tmp_path):
    saved = DiscountedReturnToGo(0.9).attach(TensorDictReplayBuffer(storage=LazyTensorStorage(10)))
    saved.extend(steps([1.0, 2.0], [False, True]))
    saved.extend(steps([1.0], [False]))  # pending across the save
    rb = DiscountedReturnToGo(0.5).attach(TensorDictReplayBuffer(storage=LazyTensorStorage(10)))
    with pytest.raises(ValueError, match="gamma=0.9"):
        if how == "state_dict":
            rb.load_state_dict(saved.state_dict())
        else:
            saved.dumps(tmp_path / "rb")
            rb.loads(tmp_path / "rb")
    # Nothing of the refused state's bounds is left to bound the gamma=0.5 loss.
    assert all(b == NEG_INF for b in bounds(rb)) and rb.writer.num_pending == 0
    same = DiscountedReturnToGo(0.9).attach(TensorDictReplayBuffer(storage=LazyTensorStorage(10)))
    same.load_state_dict(saved.state_dict())  # the same settings load, pending episode included
    same.extend(steps([4.0], [True]))
    assert bounds(same) == pytest.approx([1.0 + 0.9 * 2.0, 2.0, 1.0 + 0.9 * 4.0, 4.0])


def test_state_of_an_older_version_without_its_settings_is_refused():
    saved = DiscountedReturnToGo(0.9).attach(TensorDictReplayBuffer(storage=LazyTensorStorage(10)))
    saved.extend(steps([1.0, 2.0], [False, True]))
    state = saved.state_dict()
    del state["_writer"]["return_to_go"]["made_with"]
    rb = DiscountedReturnToGo(0.9).attach(TensorDictReplayBuffer(storage=LazyTensorStorage(10)))
    with pytest.raises(ValueError, match="older torchrl-lb"):
        rb.load_state_dict(state)
    assert all(b == NEG_INF for b in bounds(rb))


def test_setitem_rows_carry_no_bound_and_are_never_back_filled():
    rb = DiscountedReturnToGo(0.5).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.extend(steps([1.0, 1.0], [False, True]))  # slots 0, 1: bounds 1.5, 1.0
    rb.extend(steps([1.0, 1.0], [False, False]))  # slots 2, 3: pending
    replacement = steps([8.0, 8.0], [False, False])
    replacement[LOWER_BOUND_KEY] = torch.full((2, 1), 100.0)  # rows copied with a bound of their own
    rb[torch.tensor([1, 2])] = replacement
    assert bounds(rb) == [1.5, NEG_INF, NEG_INF, NEG_INF]
    rb.extend(steps([2.0], [True]))  # the pending episode ends: slot 3 is back-filled, slot 2 is not
    assert bounds(rb) == [1.5, NEG_INF, NEG_INF, 1.0 + 0.5 * 2.0, 2.0]


def test_a_writer_set_after_attach_is_refused():
    rb = DiscountedReturnToGo(0.5).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.extend(steps([1.0], [False]))
    rb.set_writer(RoundRobinWriter())
    with pytest.raises(RuntimeError, match="writer was replaced"):
        rb.extend(steps([1.0], [True]))
    with pytest.raises(RuntimeError, match="writer was replaced"):
        rb.sample(1)
    with pytest.raises(RuntimeError, match="writer was replaced"):
        lower_bound(dqn_loss(0.5), rb)


def test_n_step_recipe_on_env_batches_without_trajectory_ids():
    """``[num_envs, T]`` batches without ids (``env.rollout`` output): FlattenBatch keeps each row's env, so
    the return-to-go does not stitch the envs' episodes together."""
    gamma, n_envs, T, n = 0.5, 3, 6, 2
    rb = ReplayBuffer(storage=LazyTensorStorage(100))
    for transform in multi_step_transforms(n, gamma):
        rb.append_transform(transform)
    DiscountedReturnToGo(gamma).attach(rb)
    rng = random.Random(0)
    rewards = [[float(rng.randint(-3, 3)) for _ in range(3 * T)] for _ in range(n_envs)]
    ends = [None, 2 * T + 2, T - 1]  # env 0 never terminates; envs 1 and 2 do, then start episodes that don't
    terminal = [[t == end for t in range(3 * T)] for end in ends]
    for k in range(3):
        rows = [steps(rewards[e][k * T : (k + 1) * T], terminal[e][k * T : (k + 1) * T]) for e in range(n_envs)]
        rb.extend(torch.stack(rows))
    stored = rb[:]
    seen = [0] * n_envs
    for e, r, b in zip(
        stored["_flatten_batch", "env"].tolist(),
        stored["next", "original_reward"].reshape(-1).tolist(),
        stored[LOWER_BOUND_KEY].reshape(-1).tolist(),
    ):
        t = seen[e]
        seen[e] += 1
        assert r == rewards[e][t], "rows out of order"
        if ends[e] is None or t > ends[e]:
            assert b == NEG_INF, f"env {e}'s episode at step {t} never terminates, but got bound {b}"
        else:
            exact = exact_returns(rewards[e][t : ends[e] + 1], gamma)[0]
            assert Fraction(b) <= exact and b == pytest.approx(float(exact))
    assert seen == [3 * T - n] * n_envs


def test_lower_bound_refuses_a_loss_reading_other_keys():
    """TorchRL's Atari recipe ends the loss's episodes at a life loss (``terminated="end-of-life"``)."""
    rb = DiscountedReturnToGo(0.99).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    loss = dqn_loss(0.99)
    loss.set_keys(terminated="end-of-life")
    with pytest.raises(ValueError, match="end-of-life"):
        lower_bound(loss, rb)
    scaled = dqn_loss(0.99)
    scaled.set_keys(reward="scaled_reward")
    with pytest.raises(ValueError, match="scaled_reward"):
        lower_bound(scaled, rb)
    # The fix the message names: the bound ends its returns where the loss does.
    atari = DiscountedReturnToGo(0.99, terminated_key=("next", "end-of-life")).attach(
        ReplayBuffer(storage=LazyTensorStorage(10))
    )
    assert lower_bound(loss, atari) is loss


def test_keys_changed_after_lower_bound_are_refused_at_the_next_target():
    rb = DiscountedReturnToGo(0.5).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.extend(steps([1.0, 1.0], [False, True]))
    loss = lower_bound(dqn_loss(0.5), rb)
    batch = rb[:]
    loss(batch)
    loss.set_keys(terminated="end-of-life")
    batch["next", "end-of-life"] = batch["next", "terminated"].clone()
    with pytest.raises(ValueError, match="end-of-life"):
        loss(batch)


def test_n_step_loss_key_is_accepted():
    rb = ReplayBuffer(storage=LazyTensorStorage(10))
    for transform in multi_step_transforms(2, 0.5):
        rb.append_transform(transform)
    DiscountedReturnToGo(0.5).attach(rb)
    loss = dqn_loss(0.5)
    loss.set_keys(terminated=N_STEP_TERMINATED_KEY)
    lower_bound(loss, rb)


def test_average_rewards_is_refused():
    loss = DQNLoss(
        QValueActor(nn.Linear(3, 2), in_keys=["observation"], action_space="one-hot"),
        action_space="one-hot",
        delay_value=True,
    )
    loss.make_value_estimator(gamma=0.5, average_rewards=True)
    with pytest.raises(ValueError, match="average_rewards"):
        lower_bound(loss, DiscountedReturnToGo(0.5).attach(ReplayBuffer(storage=LazyTensorStorage(10))))


# ------------------------------------------------------------------------------------------- precision


def test_float64_sums_never_round_above_the_exact_return():
    rng = random.Random(1)
    above = 0
    for trial in range(20):
        gamma = rng.choice([0.9, 0.99, 0.999, rng.random()])
        rewards = [rng.uniform(-10, 10) * 10 ** rng.randint(-3, 3) for _ in range(10)]
        rb = DiscountedReturnToGo(gamma).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
        rb.extend(steps(rewards, [False] * 9 + [True], dtype=torch.float64))
        stored = rb[:][LOWER_BOUND_KEY]
        assert stored.dtype == torch.float64
        for b, exact in zip(stored.reshape(-1).tolist(), exact_returns(rewards, gamma)):
            above += Fraction(b) > exact
            assert abs(b - float(exact)) <= 4e-16 * sum(abs(r) for r in rewards) + 1e-300
    assert above == 0


def test_float32_bounds_never_round_above_the_exact_return():
    rng = random.Random(2)
    for trial in range(20):
        gamma = rng.choice([0.9, 0.99, 0.999, rng.random()])
        rewards = [float(torch.tensor(rng.uniform(-10, 10)).float()) for _ in range(12)]
        rb = DiscountedReturnToGo(gamma).attach(ReplayBuffer(storage=LazyTensorStorage(12)))
        rb.extend(steps(rewards, [False] * 11 + [True]))
        for b, exact in zip(bounds(rb), exact_returns(rewards, gamma)):
            assert Fraction(b) <= exact


@pytest.mark.parametrize(
    "source,target",
    [
        (torch.float32, torch.bfloat16),
        (torch.float16, torch.bfloat16),
        (torch.bfloat16, torch.float16),
        (torch.float64, torch.float32),
        (torch.float32, torch.float16),
    ],
)
def test_a_bound_meeting_a_narrower_target_is_rounded_down(source, target):
    """The estimator converts the bound to the target's dtype: never upward (float16 and bfloat16 have the
    same width, and neither holds the other's values)."""
    n = 5003
    bound = (torch.randn(n, 1, generator=torch.Generator().manual_seed(0)) * 30).to(source)
    batch = TensorDict(
        {
            LOWER_BOUND_KEY: bound,
            "next": {
                "reward": torch.full((n, 1), -1e4, dtype=target),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        [n],
    )
    estimator = LowerBoundedTDEstimator(gamma=0.5, value_network=None).to(target)  # as loss.to(target) does
    target_value = estimator.value_estimate(batch, next_value=torch.full((n, 1), -1e4, dtype=target))
    assert target_value.dtype == target
    assert not bool((target_value.double() > bound.double()).any())


def test_a_loss_cast_to_bfloat16_is_refused():
    """``loss.to(torch.bfloat16)`` rounds the estimator's discount too (0.99 becomes 0.98828125)."""
    rb = DiscountedReturnToGo(0.99).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.extend(steps([-1.0, -1.0], [False, True]))
    loss = lower_bound(dqn_loss(0.99), rb).to(torch.bfloat16)
    batch = rb[:].apply(lambda x: x.to(torch.bfloat16) if x.is_floating_point() else x)
    with pytest.raises(ValueError, match="bfloat16"):
        loss(batch)


def test_goal_distance_bound_is_never_above_the_exact_value():
    steps_ = torch.arange(1, 200)
    for gamma in (0.5, 0.9, 0.98, 0.99, 0.999, 0.123456789):
        for rewards in ("-1/0", "0/1"):
            values = goal_distance_bound(steps_, gamma, rewards).tolist()
            g = Fraction(gamma)
            for d, v in zip(steps_.tolist(), values):
                exact = -(1 - g**d) / (1 - g) if rewards == "-1/0" else g**d
                assert Fraction(v) <= exact, (gamma, rewards, d)
                assert abs(v - float(exact)) <= 1e-5 * abs(float(exact)) + 1e-30


# ------------------------------------------------------------------------------------------- smaller paths


def test_a_refused_batch_closes_its_episodes():
    rb = DiscountedReturnToGo(0.9).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.extend(steps([1.0, 1.0], [False, False]))
    with pytest.raises(ValueError, match="infinite"):
        rb.extend(steps([float("inf")], [False]))
    rb.extend(steps([1.0], [True]))  # the episode "goes on" after the gap
    assert bounds(rb) == [NEG_INF, NEG_INF, 1.0]


def test_a_positive_floor_contradicted_by_a_termination_drops_its_bounds():
    rb = DiscountedReturnToGo(0.5, reward_floor=1.0).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.extend(steps([2.0, 2.0], [False, False], truncated=[False, True]))
    assert bounds(rb) == [2.0 + 0.5 * 2.0 + 0.25 * 2.0, 2.0 + 0.5 * 2.0]  # closed with the floor 1 / (1 - .5)
    with pytest.raises(ValueError, match="reward_floor=1.0 > 0"):
        rb.extend(steps([2.0], [True]))
    assert bounds(rb) == [NEG_INF, NEG_INF]
    with pytest.raises(ValueError, match="refuses every later batch"):
        rb.extend(steps([2.0], [False]))


def test_a_reward_below_the_floor_is_refused():
    rb = DiscountedReturnToGo(0.5, reward_floor=-1.0).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.extend(steps([-1.0, 0.0], [False, False], truncated=[False, True]))
    assert bounds(rb) == [-1.0 + 0.5 * 0.0 + 0.25 * -2.0, 0.0 + 0.5 * -2.0]
    with pytest.raises(ValueError, match="below reward_floor=-1.0"):
        rb.extend(steps([-5.0], [False]))
    assert bounds(rb) == [NEG_INF, NEG_INF]


def _split_batch():
    """Two envs' ``[2, 4]`` collector batch, split into trajectories: trajectory 0 is cut (not done), so the
    padding after the short trajectory 5 has trajectory id 0 too."""
    data = TensorDict(
        {
            "collector": {"traj_ids": torch.tensor([[0, 0, 0, 0], [5, 5, 6, 6]])},
            "observation": torch.zeros(2, 4, 3),
            "next": {
                "reward": torch.tensor([[-1.0, -1.0, -1.0, -1.0], [-2.0, -2.0, -3.0, -3.0]]).unsqueeze(-1),
                "done": torch.tensor([[0, 0, 0, 0], [0, 1, 0, 1]], dtype=torch.bool).unsqueeze(-1),
                "terminated": torch.tensor([[0, 0, 0, 0], [0, 1, 0, 1]], dtype=torch.bool).unsqueeze(-1),
                "truncated": torch.zeros(2, 4, 1, dtype=torch.bool),
            },
        },
        [2, 4],
    )
    return split_trajectories(data)


def test_split_trajs_padding_with_its_mask_gets_no_bound():
    split = _split_batch()
    assert split["collector", "traj_ids"].tolist() == [[0, 0, 0, 0], [5, 5, 0, 0], [6, 6, 0, 0]]
    # As split_trajs returns it ([trajectories, time] items) ...
    rb = DiscountedReturnToGo(0.9).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.extend(split)
    f = rb[:][LOWER_BOUND_KEY].reshape(3, 4).tolist()
    assert f[0] == [NEG_INF] * 4  # trajectory 0 goes on
    assert f[1] == pytest.approx([-2.0 - 0.9 * 2.0, -2.0, NEG_INF, NEG_INF])
    assert f[2] == pytest.approx([-3.0 - 0.9 * 3.0, -3.0, NEG_INF, NEG_INF])
    # ... or flat, with trajectory 0 ending in the next batch.
    rb = DiscountedReturnToGo(0.9).attach(ReplayBuffer(storage=LazyTensorStorage(20)))
    rb.extend(split.reshape(-1))
    rb.extend(steps([-1.0], [True], traj=[0]))
    f = bounds(rb)
    assert f[0:4] == pytest.approx([float(x) for x in exact_returns([-1.0] * 5, 0.9)][:4])  # no padding inside
    assert f[4:8] == pytest.approx([-2.0 - 0.9 * 2.0, -2.0, NEG_INF, NEG_INF])
    assert f[8:12] == pytest.approx([-3.0 - 0.9 * 3.0, -3.0, NEG_INF, NEG_INF]) and f[12] == -1.0


def test_split_trajs_padding_without_its_mask_is_refused():
    rb = DiscountedReturnToGo(0.9).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    with pytest.raises(ValueError, match="mask"):
        rb.extend(_split_batch().exclude(("collector", "mask")))
    assert len(rb) == 0


def test_hindsight_rewards_of_the_other_convention_are_refused():
    def minus_one_zero(achieved, goal):
        return -(achieved - goal).norm(dim=-1).gt(0.05).float()

    rb = HindsightReplayBuffer(
        minus_one_zero, 0.9, rewards="0/1", goal_bound=True, her_ratio=1.0, storage=LazyTensorStorage(20), batch_size=4
    )
    data = steps([-1.0] * 4, [False, False, False, True], traj=[0] * 4)
    goals = torch.arange(8.0).view(4, 2)
    data["achieved_goal"], data["desired_goal"] = goals, torch.full((4, 2), 100.0)
    data["next", "achieved_goal"], data["next", "desired_goal"] = goals + 1, torch.full((4, 2), 100.0)
    rb.extend(data)
    with pytest.raises(ValueError, match="rewards="):
        rb.sample()


def test_storage_slots_never_written_carry_no_bound():
    """TorchRL's lazy storages are allocated uninitialised at the first write, and a storage shared with another
    buffer counts both writers' rows in its length: slots this writer never wrote must carry no bound."""
    storage = LazyTensorStorage(8)
    bounded = DiscountedReturnToGo(0.5).attach(ReplayBuffer(storage=storage))
    other = ReplayBuffer(storage=storage)
    bounded.extend(steps([1.0, 1.0], [False, True]))  # slots 0, 1
    rows = steps([3.0, 3.0], [False, False])
    rows[LOWER_BOUND_KEY], rows["_return_to_go", "sequence"] = torch.full((2, 1), NEG_INF), torch.full((2,), -1)
    other.extend(rows)  # slots 0, 1 again, from the other buffer's own cursor
    assert len(bounded) == 4  # slots 2 and 3 were never written
    assert bounds(bounded) == [NEG_INF] * 4


@pytest.mark.parametrize("kind", ["lazy", "memmap"])
def test_rows_stored_before_attach_keep_no_bound(kind, tmp_path):
    storage = LazyTensorStorage(10) if kind == "lazy" else LazyMemmapStorage(10, scratch_dir=tmp_path)
    rb = ReplayBuffer(storage=storage)
    data = steps([1.0, 1.0], [False, True])
    data[LOWER_BOUND_KEY] = torch.full((2, 1), 50.0)  # rows copied from elsewhere, with their own bound
    rb.extend(data)
    DiscountedReturnToGo(0.5).attach(rb)
    assert bounds(rb) == [NEG_INF, NEG_INF]
    if kind == "memmap":  # its files are fixed once written: no room for the writer's sequence numbers
        with pytest.raises(RuntimeError, match="Start from an empty buffer"):
            rb.extend(steps([2.0], [True]))
        return
    rb.extend(steps([2.0], [True]))
    assert bounds(rb) == [NEG_INF, NEG_INF, 2.0]


# ------------------------------------------------------------------------------------------- the n-step recipe


def _n_step_buffer(gamma: float = 0.5, n: int = 1) -> ReplayBuffer:
    rb = ReplayBuffer(storage=LazyTensorStorage(16))
    for transform in multi_step_transforms(n, gamma):
        rb.append_transform(transform)
    DiscountedReturnToGo(gamma).attach(rb)
    return rb


def _env_rows(rewards, terminated, traj=None) -> TensorDict:
    """One env's ``[1, T]`` rows."""
    return steps(rewards, terminated, traj=traj).unsqueeze(0)


def test_n_step_recipe_stores_nothing_for_an_empty_batch():
    rb = _n_step_buffer()
    batch = torch.cat([_env_rows([1.0, 1.0], [False, False]), _env_rows([2.0, 2.0], [False, False])])
    nothing = torch.zeros(2, dtype=torch.bool)
    assert rb.extend(batch[nothing]).numel() == 0 and len(rb) == 0  # before anything (MultiStep has no window)
    rb.extend(batch)
    assert rb.extend(batch[nothing]).numel() == 0 and len(rb) == 2
    rb.extend(batch)  # MultiStep's window is intact: its held-back rows and the new ones but the last
    assert len(rb) == 6


def test_n_step_state_round_trip_closes_the_episodes_multistep_held_back():
    """MultiStep's held-back rows are not part of a saved state: the restored writer must not join its pending
    episodes to the rows after them."""
    rb = _n_step_buffer()
    rb.extend(_env_rows([1.0, 1.0], [False, False], traj=[0, 0]))  # the second row is held back by MultiStep
    restored = _n_step_buffer()
    restored.load_state_dict(rb.state_dict())
    restored.extend(_env_rows([3.0, 0.0], [True, False], traj=[0, 1]))
    stored = restored[:][LOWER_BOUND_KEY].reshape(-1).tolist()
    assert stored[0] == NEG_INF  # 2.5 would be stitched across the lost row (its true return is 2.25)


def test_n_step_a_batch_refused_inside_multistep_closes_the_episodes():
    rb = _n_step_buffer()
    rb.extend(_env_rows([1.0, 1.0], [False, False]))
    with pytest.raises(KeyError):  # TorchRL's MultiStep refuses a batch with other keys (trajectory ids now)
        rb.extend(_env_rows([-4.0], [False], traj=[0]))
    rb.extend(_env_rows([1.0, 1.0], [False, True]))
    first = rb[:][LOWER_BOUND_KEY].reshape(-1).tolist()[0]
    assert first == NEG_INF  # 1.875 would be stitched across the refused -4 (true return 0.6875)


@pytest.mark.parametrize(
    "gamma,rewards,dtype",
    [
        (0.75, [5e-324] * 3, torch.float64),  # subnormal rewards
        (1e-200, [0.0, 0.0, -1.0], torch.float64),  # a product below float64's range
        (1e-5, [0.0] * 70 + [-1.0], torch.float64),
        (0.5, [1.0] + [0.0] * 1100 + [-1.0], torch.float64),  # the -1 underflows on its way back
        (3.6e-240, [0.0, 0.0, -1.0], torch.float32),
    ],
)
def test_returns_near_underflow_are_rounded_down(gamma, rewards, dtype):
    rb = DiscountedReturnToGo(gamma).attach(ReplayBuffer(storage=LazyTensorStorage(len(rewards))))
    rb.extend(steps(rewards, [False] * (len(rewards) - 1) + [True], dtype=dtype))
    first = rb[:][LOWER_BOUND_KEY].reshape(-1)[0].item()
    assert Fraction(first) <= exact_returns(rewards, gamma)[0]


# ------------------------------------------------------------------------------------------- found in review


def test_a_copy_of_the_buffer_keeps_its_checks():
    import copy

    rb = DiscountedReturnToGo(0.5).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.extend(steps([1.0, 1.0], [False, True]))
    twin = copy.deepcopy(rb)
    twin.append_transform(RewardScaling(0.0, 0.1, in_keys=[("next", "reward")]))
    with pytest.raises(ValueError, match="invert=True"):
        twin.sample(2)


def test_a_state_loaded_beside_n_step_transforms_added_after_attach():
    def build():
        rb = DiscountedReturnToGo(0.5).attach(ReplayBuffer(storage=LazyTensorStorage(16)))
        for transform in multi_step_transforms(1, 0.5):  # appended after attach: the return runs after them
            rb.append_transform(transform)
        return rb

    rb = build()
    rb.extend(_env_rows([1.0, 1.0], [False, False], traj=[0, 0]))
    restored = build()
    restored.load_state_dict(rb.state_dict())
    restored.extend(_env_rows([-100.0, 0.0], [True, False], traj=[0, 1]))
    assert restored[:][LOWER_BOUND_KEY].reshape(-1).tolist()[0] == NEG_INF


def test_a_batch_failing_before_multistep_empties_its_window():
    """KeepNextTermination runs before MultiStep on writes: when it fails, MultiStep's window still holds rows from
    before the lost batch, which must not be joined to the rows after it."""
    rb = _n_step_buffer(0.5, n=2)
    rewards = [1.0] * 5 + [-100.0] * 5 + [1.0] * 5
    rb.extend(_env_rows(rewards[0:5], [False] * 5))
    bad = _env_rows(rewards[5:10], [False] * 5)
    del bad["next", "terminated"]
    with pytest.raises(KeyError):
        rb.extend(bad)
    rb.extend(_env_rows(rewards[10:15], [False, False, True, False, False]))
    got = rb[:][("next", "original_reward")].reshape(-1).tolist(), rb[:][LOWER_BOUND_KEY].reshape(-1).tolist()
    for reward, bound in zip(*got):
        assert bound == NEG_INF or bound <= 1.75, (reward, bound)  # 1.75: the best return after the gap


def test_torchrl_multistep_that_gathers_the_termination_is_refused():
    from torchrl.envs import MultiStepTransform

    rb = ReplayBuffer(storage=LazyTensorStorage(10))
    rb.append_transform(MultiStepTransform(2, 0.5, done_keys=["done", "truncated"]))
    with pytest.raises(ValueError, match="done_keys"):
        DiscountedReturnToGo(0.5).attach(rb)


def test_a_storage_set_after_attach_is_refused():
    rb = DiscountedReturnToGo(0.5).attach(ReplayBuffer(storage=LazyTensorStorage(10)))
    rb.set_storage(LazyTensorStorage(10))
    with pytest.raises(RuntimeError, match="storage was replaced"):
        rb.extend(steps([1.0], [True]))


def test_an_inexact_step_stays_inexact_where_its_error_underflows():
    gamma, rewards = 2.0**-600, [0.0, 1.0, -1.0]
    rb = DiscountedReturnToGo(gamma).attach(ReplayBuffer(storage=LazyTensorStorage(3)))
    rb.extend(steps(rewards, [False, False, True], dtype=torch.float64))
    for bound, exact in zip(rb[:][LOWER_BOUND_KEY].reshape(-1).tolist(), exact_returns(rewards, gamma)):
        assert Fraction(bound) <= exact


def test_a_refuted_floor_survives_a_state_round_trip():
    def build():
        return DiscountedReturnToGo(0.5, reward_floor=-1.0).attach(ReplayBuffer(storage=LazyTensorStorage(10)))

    rb = build()
    rb.extend(steps([0.0], [False]))
    with pytest.raises(ValueError, match="below reward_floor"):
        rb.extend(steps([-5.0], [False]))
    restored = build()
    restored.load_state_dict(rb.state_dict())
    with pytest.raises(ValueError, match="refuses every later batch"):
        restored.extend(steps([0.0], [True]))


def test_goal_distance_bound_in_float64_near_gamma_one():
    steps_ = torch.arange(1, 61)
    for gamma in (1 - 1e-9, 1 - 3e-10, 1 - 1e-12, 1 - 1e-15):
        for rewards in ("-1/0", "0/1"):
            values = goal_distance_bound(steps_, gamma, rewards, dtype=torch.float64).tolist()
            g = Fraction(gamma)
            for d, v in zip(steps_.tolist(), values):
                exact = -(1 - g**d) / (1 - g) if rewards == "-1/0" else g**d
                assert Fraction(v) <= exact, (gamma, rewards, d)


def test_a_batch_failing_in_a_later_write_time_transform_closes_the_episodes():
    """A write-time transform that runs after the return-to-go (appended before attach) raises: the batch never
    reaches the writer, and the next write finds it missing."""
    from torchrl.envs.transforms import RenameTransform

    rb = ReplayBuffer(storage=LazyTensorStorage(10))
    rb.append_transform(RenameTransform(in_keys=["obs"], out_keys=["observation"]), invert=True)
    DiscountedReturnToGo(0.5).attach(rb)

    def rows(rewards, terminated):
        data = steps(rewards, terminated)
        data["obs"] = data.pop("observation")
        return data

    rb.extend(rows([1.0, 1.0], [False, False]))
    lost = rows([-100.0, -100.0], [False, False])
    del lost["obs"]
    with pytest.raises(KeyError):
        rb.extend(lost)
    rb.extend(rows([1.0, 1.0], [False, True]))
    assert bounds(rb) == [NEG_INF, NEG_INF, 1.5, 1.0]  # 1.875, 1.75 would be stitched across the lost -100s
