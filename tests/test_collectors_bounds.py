"""Multi-process collectors write into the lower-bounded buffer and every stored bound is still exact:
checked against a reference computed from the stored rows themselves (episodes by trajectory id and step)."""

import math

import pytest
import torch
from torchrl.collectors import MultiAsyncCollector, MultiSyncCollector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import RandomPolicy

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo
from torchrl_lb.trainer.config import EnvConfig
from torchrl_lb.trainer.envs import env_factory

GAMMA = 0.9
CARTPOLE = EnvConfig(name="CartPole-v1", max_episode_steps=30)  # terminations and truncations


def reference_bounds(stored) -> dict[tuple[int, int], float]:
    """(traj id, step) -> expected bound: the discounted return of a terminated episode, else -inf."""
    episodes: dict[int, list] = {}
    for traj, step, reward, terminated in zip(
        stored["collector", "traj_ids"].tolist(),
        stored["step_count"].reshape(-1).tolist(),
        stored["next", "reward"].reshape(-1).tolist(),
        stored["next", "terminated"].reshape(-1).tolist(),
    ):
        episodes.setdefault(traj, []).append((step, reward, terminated))
    expected = {}
    for traj, rows in episodes.items():
        rows.sort()
        assert [step for step, _, _ in rows] == list(range(len(rows))), f"trajectory {traj} is not one episode"
        ret, ended = 0.0, rows[-1][2]
        for step, reward, _ in reversed(rows):
            ret = reward + GAMMA * ret
            expected[traj, step] = ret if ended else -math.inf
    return expected


def collect_into_bounded_buffer(collector):
    """Every row the collector yields, written through DiscountedReturnToGo; the stored rows."""
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(5000))
    DiscountedReturnToGo(GAMMA).attach(rb)
    try:
        for data in collector:
            rb.extend(data.reshape(-1))
    finally:
        collector.shutdown()
    return rb[:]


def assert_bounds_exact(stored, min_bounded: int) -> None:
    expected = reference_bounds(stored)  # fails if two workers' episodes shared an id
    keys = list(zip(stored["collector", "traj_ids"].tolist(), stored["step_count"].reshape(-1).tolist()))
    assert sum(math.isfinite(expected[k]) for k in keys) > min_bounded  # many terminated episodes, bounded
    assert sum(not math.isfinite(expected[k]) for k in keys) > 0  # and unfinished / truncated ones
    for key, value in zip(keys, stored[LOWER_BOUND_KEY].reshape(-1).tolist()):
        assert value == pytest.approx(expected[key], abs=1e-4) or (value == expected[key] == -math.inf), key


@pytest.mark.parametrize("kind", [MultiSyncCollector, MultiAsyncCollector])
@pytest.mark.parametrize("renumbered", [False, True])
def test_bounds_stay_exact_with_worker_processes(kind, renumbered):
    """With TorchRL's ids, and with them renumbered in arrival order as the trainer does (ArrivalOrderTrajIds):
    every id is still one episode, and the numbers run 0, 1, 2, ... without a gap."""
    from torchrl_lb.collectors import ArrivalOrderTrajIds

    make = env_factory(CARTPOLE)
    postproc = ArrivalOrderTrajIds() if renumbered else None
    collector = kind(
        [make, make], RandomPolicy(make().action_spec), frames_per_batch=50, total_frames=1000, postproc=postproc
    )
    stored = collect_into_bounded_buffer(collector)
    assert_bounds_exact(stored, min_bounded=100)
    if renumbered:
        ids = stored["collector", "traj_ids"].unique()
        assert ids.tolist() == list(range(ids.numel())) and postproc.next_id == ids.numel()


def test_bounds_stay_exact_with_two_local_ray_workers():
    from torchrl_lb.collectors import ray_collector

    make = env_factory(CARTPOLE)
    collector = ray_collector(
        make,
        RandomPolicy(make().action_spec),
        num_collectors=2,
        frames_per_batch=50,
        total_frames=600,
        sync=False,
        ray_init_config={"num_cpus": 2, "include_dashboard": False, "log_to_driver": False},
    )
    stored = collect_into_bounded_buffer(collector)
    assert set((stored["collector", "traj_ids"] % 2).tolist()) == {0, 1}  # both workers delivered
    assert_bounds_exact(stored, min_bounded=50)


def test_unique_traj_ids_interleave_worker_id_spaces():
    from tensordict import TensorDict

    from torchrl_lb.collectors import UniqueTrajIds

    data = TensorDict({"collector": {"traj_ids": torch.tensor([0, 0, 1, 2])}}, [4])
    assert UniqueTrajIds(1, 3)(data.clone())["collector", "traj_ids"].tolist() == [1, 1, 4, 7]
    with pytest.raises(ValueError):
        UniqueTrajIds(3, 3)
