"""Multi-process collectors write into the lower-bounded buffer and every stored bound is still exact:
checked against a reference computed from the stored rows themselves (episodes by trajectory id and step)."""
import math

import pytest
import torch
from omegaconf import OmegaConf
from torchrl.collectors import MultiAsyncCollector, MultiSyncCollector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import RandomPolicy

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo
from torchrl_lb.trainer.envs import env_factory

GAMMA = 0.9
CARTPOLE = OmegaConf.create({"name": "CartPole-v1", "max_episode_steps": 30})  # terminations and truncations


def reference_bounds(stored) -> dict[tuple[int, int], float]:
    """(traj id, step) -> expected bound: the discounted return of a terminated episode, else -inf."""
    episodes: dict[int, list] = {}
    for traj, step, reward, terminated in zip(stored["collector", "traj_ids"].tolist(),
                                              stored["step_count"].reshape(-1).tolist(),
                                              stored["next", "reward"].reshape(-1).tolist(),
                                              stored["next", "terminated"].reshape(-1).tolist()):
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


@pytest.mark.parametrize("kind", [MultiSyncCollector, MultiAsyncCollector])
def test_bounds_stay_exact_with_worker_processes(kind):
    make = env_factory(CARTPOLE)
    spec_env = make()
    collector = kind([make, make], RandomPolicy(spec_env.action_spec), frames_per_batch=50, total_frames=1000)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(5000))
    rb.append_transform(DiscountedReturnToGo(GAMMA))
    try:
        for data in collector:
            rb.extend(data.reshape(-1))
    finally:
        collector.shutdown()
    stored = rb[:]
    expected = reference_bounds(stored)
    got = stored[LOWER_BOUND_KEY].reshape(-1).tolist()
    keys = list(zip(stored["collector", "traj_ids"].tolist(), stored["step_count"].reshape(-1).tolist()))
    assert sum(math.isfinite(expected[k]) for k in keys) > 100  # many terminated episodes, bounded
    assert sum(not math.isfinite(expected[k]) for k in keys) > 0  # and unfinished / truncated ones
    for key, value in zip(keys, got):
        assert value == pytest.approx(expected[key], abs=1e-4) or (value == expected[key] == -math.inf), key
