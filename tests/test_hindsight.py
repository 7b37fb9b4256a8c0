"""HindsightReplayBuffer against an independent reference: a simulated goal task whose every row is known.

The simulation writes collector-like ``[num_envs, T]`` batches (trajectory ids, is_init, episodes split across
batches, terminations and truncations) and keeps every row in a Python list; the checks recompute each
relabelled row's goal, reward, termination and bound from that list, one row at a time.
"""

from __future__ import annotations

import math
import random

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage, LazyTensorStorage
from transitions import transitions

from torchrl_lb import DiscountedReturnToGo
from torchrl_lb._keys import BOUND_KIND_GOAL, BOUND_KIND_KEY, BOUND_KIND_NONE, BOUND_KIND_RETURN, LOWER_BOUND_KEY
from torchrl_lb.data import HindsightReplayBuffer, goal_distance_bound
from torchrl_lb.data.hindsight import OFFSET_KEY

THRESHOLD = 0.5
GAMMA = 0.9


def reward_fn(achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
    """-1/0 rewards, success within THRESHOLD (as Fetch's compute_reward, vectorised)."""
    return -((achieved - desired).norm(dim=-1) > THRESHOLD).to(torch.float32)


def reference_reward(achieved: list[float], desired: list[float]) -> float:
    return 0.0 if math.dist(achieved, desired) <= THRESHOLD else -1.0


class GoalTaskSimulation:
    """``num_envs`` random walks on a 2-D integer grid with goals; episodes end on success or at ``limit``."""

    def __init__(self, num_envs: int, limit: int, seed: int) -> None:
        self.rng = random.Random(seed)
        self.num_envs, self.limit = num_envs, limit
        self.rows: list[dict] = []  # every row ever written, by row id
        self.next_traj = 0
        self.envs = [self._new_episode() for _ in range(num_envs)]

    def _new_episode(self) -> dict:
        self.next_traj += 1
        goal = [float(self.rng.randint(-2, 2)), float(self.rng.randint(-2, 2))]
        return {"traj": self.next_traj, "pos": [0.0, 0.0], "goal": goal, "step": 0}

    def batch(self, steps: int) -> TensorDict:
        columns = []
        for env_index, env in enumerate(self.envs):
            column = []
            for _ in range(steps):
                move = self.rng.choice([(1, 0), (-1, 0), (0, 1), (0, -1)])
                nxt = [env["pos"][0] + move[0], env["pos"][1] + move[1]]
                reward = reference_reward(nxt, env["goal"])
                terminated = reward == 0.0
                truncated = not terminated and env["step"] + 1 >= self.limit
                row = {
                    "id": len(self.rows),
                    "traj": env["traj"],
                    "step": env["step"],
                    "pos": list(env["pos"]),
                    "next_pos": nxt,
                    "goal": list(env["goal"]),
                    "reward": reward,
                    "terminated": terminated,
                    "truncated": truncated,
                    "is_init": env["step"] == 0,
                }
                self.rows.append(row)
                column.append(row)
                env["pos"], env["step"] = nxt, env["step"] + 1
                if terminated or truncated:
                    self.envs[env_index] = env = self._new_episode()
            columns.append(column)
        return self._tensordict(columns)

    @staticmethod
    def _tensordict(columns: list[list[dict]]) -> TensorDict:
        def field(name, dtype=torch.float32):
            return torch.tensor([[row[name] for row in column] for column in columns], dtype=dtype)

        pos, nxt, goal = field("pos"), field("next_pos"), field("goal")
        return transitions(
            field("terminated", torch.bool),
            field("reward"),
            truncated=field("truncated", torch.bool),
            traj_ids=field("traj", torch.long),
            is_init=field("is_init", torch.bool),
            observation=pos,
            next_observation=nxt,
            entries={"row_id": field("id", torch.long), "achieved_goal": pos, "desired_goal": goal},
            next_entries={"achieved_goal": nxt, "desired_goal": goal},
        )


def episode_rows(sim: GoalTaskSimulation, row: dict) -> list[dict]:
    """The reference: the rows of ``row``'s episode, in time order."""
    return [r for r in sim.rows if r["traj"] == row["traj"]]


def reference_return(rows: list[dict], goal: list[float], gamma: float) -> float:
    """The discounted return of the stored trajectory from rows[0] on under ``goal``, episodic."""
    total = 0.0
    for j, r in enumerate(rows):
        reward = reference_reward(r["next_pos"], goal)
        total += gamma**j * reward
        if reward == 0.0:
            return total
    raise AssertionError("the relabelled goal is never reached: it must come from the trajectory itself")


def make_buffer(
    capacity: int = 10_000, *, storage=LazyTensorStorage, rtg: bool = False, batch_size: int = 256, **kwargs
):
    rb = HindsightReplayBuffer(reward_fn, GAMMA, storage=storage(capacity), batch_size=batch_size, **kwargs)
    if rtg:
        DiscountedReturnToGo(GAMMA).attach(rb)
    return rb


def fill(rb, sim, iterations: int, steps: int) -> None:
    for _ in range(iterations):
        rb.extend(sim.batch(steps))


def stored_ids(rb) -> set[int]:
    return set(rb[:]["row_id"].tolist())


def check_relabelled(sample, sim, rb, *, tight: bool, goal_bound: bool, sampled_earlier: bool = False) -> int:
    """Checks every row of ``sample`` against the reference; returns how many were relabelled. With
    ``sampled_earlier`` (a prefetched batch, drawn before later writes), rows and goals are checked against the
    simulation's record of them but not against what the storage holds now."""
    alive = stored_ids(rb) if not sampled_earlier else {r["id"] for r in sim.rows}
    relabelled = 0
    for i in range(sample.shape[0]):
        row = sim.rows[int(sample["row_id"][i])]
        d = int(sample[OFFSET_KEY][i])
        if d == 0:  # kept its goal
            assert sample["desired_goal"][i].tolist() == row["goal"]
            assert float(sample["next", "reward"][i]) == row["reward"]
            continue
        relabelled += 1
        episode = episode_rows(sim, row)
        stored_episode = [r for r in episode if r["id"] in alive]
        step = row["step"]
        assert 1 <= d <= stored_episode[-1]["step"] - step + 1  # within the episode's stored future
        source = episode[step + d - 1]
        assert source["id"] in alive  # never from an overwritten slot
        goal = source["next_pos"]
        assert sample["desired_goal"][i].tolist() == goal
        assert sample["next", "desired_goal"][i].tolist() == goal
        assert sample["observation"][i].tolist() == row["pos"]  # the state itself is untouched
        reward = reference_reward(row["next_pos"], goal)
        assert float(sample["next", "reward"][i]) == reward
        assert bool(sample["next", "terminated"][i]) == (reward == 0.0)
        assert bool(sample["next", "done"][i]) == (reward == 0.0 or (row["truncated"] and reward != 0.0))
        bound = float(sample[LOWER_BOUND_KEY][i])
        plain = -(1 - GAMMA**d) / (1 - GAMMA)
        if not goal_bound:
            assert bound == -math.inf and int(sample[BOUND_KIND_KEY][i]) == BOUND_KIND_NONE
            continue
        assert int(sample[BOUND_KIND_KEY][i]) == BOUND_KIND_GOAL
        true_return = reference_return(episode[step : step + d], goal, GAMMA)
        if tight:
            first = next(k for k in range(1, d + 1) if reference_reward(episode[step + k - 1]["next_pos"], goal) == 0.0)
            assert bound == pytest.approx(-(1 - GAMMA**first) / (1 - GAMMA), abs=1e-5)
            assert bound >= plain - 1e-5  # never below the plain bound
        else:
            assert bound == pytest.approx(plain, abs=1e-5)
        assert bound <= true_return + 1e-5  # a true lower bound of what the stored actions achieve
    return relabelled


@pytest.mark.parametrize("tight", [False, True])
@pytest.mark.parametrize("num_envs,steps", [(1, 7), (4, 5), (3, 13)])
def test_relabelling_matches_the_reference(num_envs, steps, tight):
    torch.manual_seed(0)
    sim = GoalTaskSimulation(num_envs, limit=12, seed=num_envs * 100 + steps)
    rb = make_buffer(goal_bound=True, tight=tight, her_ratio=0.5)
    fill(rb, sim, iterations=12, steps=steps)
    sample = rb.sample()
    assert check_relabelled(sample, sim, rb, tight=tight, goal_bound=True) == 128  # her_ratio respected exactly


def test_her_without_goal_bound_drops_every_bound_on_relabelled_rows():
    torch.manual_seed(1)
    sim = GoalTaskSimulation(3, limit=10, seed=3)
    rb = make_buffer(her_ratio=0.8, rtg=True)
    fill(rb, sim, iterations=10, steps=6)
    sample = rb.sample()
    assert check_relabelled(sample, sim, rb, tight=False, goal_bound=False) == round(0.8 * 256)


def test_return_bound_survives_only_on_rows_that_keep_their_goal():
    """lb-DR+GD: original rows keep their stored return-to-go, relabelled ones get the goal bound only."""
    torch.manual_seed(2)
    sim = GoalTaskSimulation(4, limit=10, seed=4)
    rb = make_buffer(her_ratio=0.5, goal_bound=True, rtg=True)
    fill(rb, sim, iterations=10, steps=6)
    sample = rb.sample()
    stored = rb[:]
    stored_bound = dict(zip(stored["row_id"].tolist(), stored[LOWER_BOUND_KEY].reshape(-1).tolist()))
    kept = sample[OFFSET_KEY] == 0
    for i in torch.nonzero(kept).squeeze(-1).tolist():
        row = sim.rows[int(sample["row_id"][i])]
        expected = stored_bound[row["id"]]
        assert float(sample[LOWER_BOUND_KEY][i]) == expected
        if row["terminated"] or any(r["terminated"] for r in episode_rows(sim, row)):
            # a terminated episode: the stored bound is its discounted return from this row
            episode = episode_rows(sim, row)
            ret = sum(GAMMA**j * r["reward"] for j, r in enumerate(episode[row["step"] :]))
            assert expected == pytest.approx(ret, abs=1e-5)
            assert int(sample[BOUND_KIND_KEY][i]) == BOUND_KIND_RETURN
        else:
            assert expected == -math.inf and int(sample[BOUND_KIND_KEY][i]) == BOUND_KIND_NONE
    assert check_relabelled(sample, sim, rb, tight=False, goal_bound=True) == 128


def test_wrap_around_never_relabels_from_overwritten_slots():
    torch.manual_seed(3)
    sim = GoalTaskSimulation(3, limit=12, seed=5)
    rb = make_buffer(capacity=97, goal_bound=True, her_ratio=1.0, batch_size=64)  # wraps many times, mid-episode
    for _ in range(30):
        rb.extend(sim.batch(5))
        if len(rb):
            assert check_relabelled(rb.sample(), sim, rb, tight=False, goal_bound=True) == 64
    assert len(rb) == rb.storage.max_size


def test_rows_wait_for_their_episode_and_end_episodes_writes_the_rest():
    sim = GoalTaskSimulation(2, limit=50, seed=6)
    rb = make_buffer(goal_bound=True, her_ratio=1.0)
    data = sim.batch(3)
    done = data["next", "done"].squeeze(-1)  # [2 envs, 3 steps]
    ready = sum(int(row.nonzero()[-1, 0]) + 1 for row in done if row.any())  # up to each env's last end
    rb.extend(data)
    assert len(rb) == ready and rb.num_pending == 6 - ready
    rb.end_episodes()
    assert rb.num_pending == 0 and len(rb) == 6
    torch.manual_seed(4)
    # unfinished episodes relabel up to their latest stored step
    assert check_relabelled(rb.sample(), sim, rb, tight=False, goal_bound=True) == 256


def test_0_1_rewards_bound():
    steps = torch.tensor([1, 2, 5])
    assert torch.allclose(goal_distance_bound(steps, 0.9, "0/1"), torch.tensor([0.9, 0.81, 0.9**5]))
    assert torch.allclose(goal_distance_bound(steps, 0.9, "-1/0"), -(1 - torch.tensor([0.9, 0.81, 0.9**5])) / 0.1)


def test_memmap_storage_and_dumps_loads_keep_pending_rows(tmp_path):
    sim = GoalTaskSimulation(2, limit=8, seed=7)
    rb = make_buffer(storage=LazyMemmapStorage, goal_bound=True)
    fill(rb, sim, iterations=3, steps=9)
    pending = rb.num_pending
    rb.dumps(tmp_path / "rb")
    restored = make_buffer(storage=LazyMemmapStorage, goal_bound=True)
    restored.loads(tmp_path / "rb")
    assert pending and restored.num_pending == pending and len(restored) == len(rb) > 0
    batch = sim.batch(10)
    rb.extend(batch.clone())
    restored.extend(batch.clone())
    assert torch.equal(rb[:]["row_id"], restored[:]["row_id"])


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="her_ratio"):
        HindsightReplayBuffer(reward_fn, GAMMA, her_ratio=1.5, storage=LazyTensorStorage(10))
    with pytest.raises(ValueError, match="tight"):
        HindsightReplayBuffer(reward_fn, GAMMA, tight=True, storage=LazyTensorStorage(10))
    with pytest.raises(ValueError, match="episodic"):
        HindsightReplayBuffer(reward_fn, GAMMA, goal_bound=True, episodic=False, storage=LazyTensorStorage(10))
    with pytest.raises(ValueError, match="rewards"):
        HindsightReplayBuffer(reward_fn, GAMMA, rewards="+1", storage=LazyTensorStorage(10))
    rb = make_buffer()
    with pytest.raises(KeyError, match="traj_ids"):
        rb.extend(GoalTaskSimulation(1, 5, 0).batch(3).exclude("collector"))


def test_non_episodic_relabelling_keeps_stored_termination():
    torch.manual_seed(5)
    sim = GoalTaskSimulation(2, limit=8, seed=8)
    rb = make_buffer(her_ratio=1.0, episodic=False)
    fill(rb, sim, iterations=6, steps=8)
    sample = rb.sample()
    for i in range(sample.shape[0]):
        row = sim.rows[int(sample["row_id"][i])]
        assert bool(sample["next", "terminated"][i]) == row["terminated"]


def test_add_is_held_back_like_extend_and_slots_cannot_be_overwritten():
    torch.manual_seed(6)
    sim = GoalTaskSimulation(1, limit=6, seed=9)
    rb = make_buffer(goal_bound=True, her_ratio=1.0, batch_size=32)
    for _ in range(40):
        rb.add(sim.batch(1)[0, 0])
    assert check_relabelled(rb.sample(), sim, rb, tight=False, goal_bound=True) == 32
    with pytest.raises(RuntimeError, match="cannot be overwritten"):
        rb[0] = rb[1]


def test_sample_time_transforms_see_the_relabelled_goal():
    from torchrl.envs import CatTensors

    torch.manual_seed(7)
    sim = GoalTaskSimulation(2, limit=8, seed=10)
    rb = make_buffer(goal_bound=True, her_ratio=1.0, batch_size=64)
    rb.append_transform(CatTensors(["observation", "desired_goal"], "observation_and_goal", del_keys=False))
    fill(rb, sim, iterations=6, steps=8)
    sample = rb.sample()
    assert torch.equal(sample["observation_and_goal"][:, :2], sample["desired_goal"])  # CatTensors sorts its keys
    assert check_relabelled(sample, sim, rb, tight=False, goal_bound=True) == 64


def test_prefetching_sampler_thread_never_sees_a_half_written_buffer():
    torch.manual_seed(8)
    sim = GoalTaskSimulation(3, limit=6, seed=11)
    rb = HindsightReplayBuffer(
        reward_fn, GAMMA, her_ratio=1.0, goal_bound=True, storage=LazyTensorStorage(60), batch_size=32, prefetch=3
    )
    fill(rb, sim, iterations=3, steps=6)
    for _ in range(20):  # wraps the 60-slot ring several times while batches are being prefetched
        rb.extend(sim.batch(6))
        sample = rb.sample()
        # every row whole: its state, relabelled goal, recomputed reward and termination, and goal bound are those
        # of one recorded transition and a later step of its own episode, never a mix of two writes
        assert check_relabelled(sample, sim, rb, tight=False, goal_bound=True, sampled_earlier=True) == 32


def test_trajectories_cut_by_a_collector_reset_are_written_not_held_forever():
    sim = GoalTaskSimulation(2, limit=50, seed=12)
    rb = make_buffer(goal_bound=True)
    rb.extend(sim.batch(4))
    assert rb.num_pending == 8
    sim.envs = [sim._new_episode() for _ in range(2)]  # what collector.reset() does: new trajectories
    rb.extend(sim.batch(4))
    assert len(rb) == 8 and rb.num_pending == 8  # the cut ones written as they stood
    torch.manual_seed(9)
    assert check_relabelled(rb.sample(), sim, rb, tight=False, goal_bound=True) == round(0.8 * 256)


def test_a_reused_trajectory_id_after_a_reset_starts_a_new_episode():
    sim = GoalTaskSimulation(1, limit=50, seed=13)
    first = sim.batch(5)
    sim.envs = [sim._new_episode()]
    second = sim.batch(5)
    second["collector", "traj_ids"] = first["collector", "traj_ids"].clone()  # a resume that reuses ids
    rb = make_buffer(goal_bound=True, her_ratio=1.0, batch_size=64)
    rb.extend(first)
    rb.extend(second)
    rb.end_episodes()
    stored = rb[:]
    assert stored[("_hindsight", "step")].tolist() == [0, 1, 2, 3, 4, 0, 1, 2, 3, 4]
    torch.manual_seed(10)
    assert check_relabelled(rb.sample(), sim, rb, tight=False, goal_bound=True) == 64


def test_layout_follows_arrival_not_the_values_of_the_trajectory_ids():
    """TorchRL's multi-process collectors hand out trajectory ids in whatever order their workers ask: the same
    rows with the ids renumbered in reverse must be stored in the same slots, so that runs are reproducible."""
    sim = GoalTaskSimulation(3, limit=6, seed=15)
    batches = [sim.batch(4) for _ in range(5)]
    layouts = []
    for renumber in (lambda ids: ids, lambda ids: 1_000 - ids):
        rb = make_buffer(goal_bound=True)
        for batch in batches:
            batch = batch.clone()
            batch["collector", "traj_ids"] = renumber(batch["collector", "traj_ids"])
            rb.extend(batch)
        rb.end_episodes()
        stored = rb[:]
        layouts.append((stored["row_id"], stored[("_hindsight", "step")], stored[("_hindsight", "episode")]))
    assert len(layouts[0][0]) == len(sim.rows)
    for got, expected in zip(layouts[1], layouts[0]):
        assert torch.equal(got, expected)
    # and each trajectory in consecutive slots, in time order
    row_ids = layouts[0][0].tolist()
    for traj_rows in ([row["id"] for row in sim.rows if row["traj"] == traj] for traj in {r["traj"] for r in sim.rows}):
        positions = [row_ids.index(row_id) for row_id in traj_rows]
        assert positions == list(range(positions[0], positions[0] + len(positions)))


def test_state_dict_round_trip_keeps_pending_rows_and_episode_count():
    sim = GoalTaskSimulation(2, limit=8, seed=14)
    rb = make_buffer(goal_bound=True)
    fill(rb, sim, iterations=3, steps=5)
    restored = make_buffer(goal_bound=True)
    restored.load_state_dict(rb.state_dict())
    assert restored.num_pending == rb.num_pending > 0 and restored._next_episode == rb._next_episode
    batch = sim.batch(9)
    rb.extend(batch.clone())
    restored.extend(batch.clone())
    assert torch.equal(rb[:]["row_id"], restored[:]["row_id"])
    assert torch.equal(rb[:][("_hindsight", "episode")], restored[:][("_hindsight", "episode")])


# --------------------------------------------------------------------------------------------------
# TorchRL's sampling features: the relabelling hooks into TensorDictReplayBuffer._sample, which keeps them all
# --------------------------------------------------------------------------------------------------


def filled(iterations: int = 6, **kwargs) -> tuple[HindsightReplayBuffer, GoalTaskSimulation]:
    sim = GoalTaskSimulation(3, limit=8, seed=15)
    kwargs = {"goal_bound": True, "her_ratio": 1.0, "batch_size": 48, **kwargs}
    rb = make_buffer(**kwargs)
    fill(rb, sim, iterations=iterations, steps=6)
    return rb, sim


def test_torchrl_sample_draws_reads_relabels_collates_then_transforms():
    """The order the relabelling relies on in TorchRL's TensorDictReplayBuffer sampling, checked by behaviour so
    that a TorchRL change is caught here: the sampler draws the indices, the storage is read, the rows are
    relabelled before ``collate_fn`` runs, and the buffer's transforms see the collated, relabelled rows. (That no
    write comes between the draw and the read is the prefetching test's.)"""
    from torchrl.data.replay_buffers import RandomSampler
    from torchrl.envs import Transform

    events = []

    class RecordingStorage(LazyTensorStorage):
        def get(self, index):
            events.append("storage.get")
            return super().get(index)

    class RecordingSampler(RandomSampler):
        def sample(self, storage, batch_size):
            events.append("sampler.sample")
            return super().sample(storage, batch_size)

    def collate(data):
        events.append(("collate", data.get(OFFSET_KEY, None) is not None))
        return data.set("collated", torch.ones(data.shape, dtype=torch.bool))

    class RecordingTransform(Transform):
        def forward(self, tensordict):
            events.append(("transform", "collated" in tensordict.keys(), tensordict.get(OFFSET_KEY, None) is not None))
            return tensordict

    torch.manual_seed(16)
    rb, sim = filled(storage=RecordingStorage, sampler=RecordingSampler(), collate_fn=collate)
    rb.append_transform(RecordingTransform())
    events.clear()
    sample = rb.sample()
    assert check_relabelled(sample, sim, rb, tight=False, goal_bound=True) == 48
    first = {event if isinstance(event, str) else event[0]: i for i, event in reversed(list(enumerate(events)))}
    assert first["sampler.sample"] < first["storage.get"] < first["collate"] < first["transform"], events
    assert ("collate", True) in events and ("transform", True, True) in events, events  # relabelled rows, collated


def test_collate_fn_runs_on_the_relabelled_rows_and_on_plain_reads():
    seen = []

    def collate(data):
        seen.append(data.get(OFFSET_KEY, None))
        return data.set("collated", torch.ones(data.shape, dtype=torch.bool))

    torch.manual_seed(11)
    rb, sim = filled(collate_fn=collate)
    sample = rb.sample()
    assert sample["collated"].all() and seen[-1] is not None and (seen[-1] > 0).all()  # relabelled, then collated
    assert check_relabelled(sample, sim, rb, tight=False, goal_bound=True) == 48
    stored = rb[:5]  # a read, not a sample: collated, not relabelled
    assert stored["collated"].all() and seen[-1] is None and OFFSET_KEY not in stored.keys(True)


def test_set_storage_keeps_the_relabelling():
    torch.manual_seed(12)
    rb, sim = filled()
    rb.set_storage(rb.storage)
    assert check_relabelled(rb.sample(), sim, rb, tight=False, goal_bound=True) == 48
    with pytest.raises(ValueError, match="1-D TensorStorage"):
        rb.set_storage(LazyTensorStorage(10, ndim=2))


def test_index_generations_come_with_the_sample():
    from torchrl.data.replay_buffers.writers import TensorDictRoundRobinWriter

    torch.manual_seed(13)
    rb, sim = filled(writer=TensorDictRoundRobinWriter(track_generations=True), capacity=50, iterations=8)
    sample, info = rb.sample(return_info=True)
    assert torch.equal(sample["index_generation"], rb.writer.generations_of(sample["index"]))
    assert torch.equal(info["index_generation"], sample["index_generation"])
    assert int(sample["index_generation"].max()) >= 1  # the 50-slot ring wrapped: slots of a later generation
    assert check_relabelled(sample, sim, rb, tight=False, goal_bound=True) == 48
    # and the return-to-go writer, which tracks generations itself
    torch.manual_seed(14)
    rb, sim = filled(rtg=True)
    assert "index_generation" in rb.sample().keys()


def test_a_sample_unit_expands_the_anchors_and_every_record_is_relabelled():
    from torchrl.data.replay_buffers import Sequence

    torch.manual_seed(15)
    rb, sim = filled(sample_unit=Sequence(length=3), batch_size=16, her_ratio=0.5)
    sample, info = rb.sample(return_info=True)
    assert sample.shape == (48,) and "validity_mask" in info and "anchor_index" in sample.keys()
    assert check_relabelled(sample, sim, rb, tight=False, goal_bound=True) == 24  # of the 48 records
    windows = sample["row_id"].view(16, 3)[info["validity_mask"].view(16, 3).all(-1)].tolist()
    assert windows
    for window in windows:  # whole windows: consecutive steps of one episode
        rows = [sim.rows[i] for i in window]
        assert len({r["traj"] for r in rows}) == 1 and [r["step"] for r in rows] == list(
            range(rows[0]["step"], rows[0]["step"] + 3)
        )


def test_sequence_sample_unit_with_a_prioritized_sampler_is_refused():
    from torchrl.data.replay_buffers import PrioritizedSampler, Sequence

    with pytest.raises(NotImplementedError, match="Sequence"):
        make_buffer(capacity=100, sampler=PrioritizedSampler(100, alpha=0.6, beta=0.4), sample_unit=Sequence(3))
    with pytest.raises(TypeError, match="SampleUnit"):
        make_buffer(sample_unit=lambda index: index)


def test_pin_memory_output_as_in_the_base_buffer():
    """``pin_memory=True`` pins the batch; on a machine without CUDA that raises, in TorchRL's base buffer too."""
    from torchrl.data import TensorDictReplayBuffer

    torch.manual_seed(16)
    rb, sim = filled(pin_memory=True)
    base = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=8, pin_memory=True)
    base.extend(sim.batch(4).reshape(-1))
    if not torch.cuda.is_available():
        with pytest.raises(RuntimeError) as base_error:
            base.sample()
        with pytest.raises(RuntimeError) as error:
            rb.sample()
        assert str(error.value) == str(base_error.value)
        return
    sample = rb.sample()
    assert sample["observation"].is_pinned() and sample["desired_goal"].is_pinned()
    assert check_relabelled(sample, sim, rb, tight=False, goal_bound=True) == 48


def test_pickled_buffer_still_relabels():
    import pickle

    torch.manual_seed(17)
    rb, sim = filled()
    restored = pickle.loads(pickle.dumps(rb))
    assert check_relabelled(restored.sample(), sim, restored, tight=False, goal_bound=True) == 48
