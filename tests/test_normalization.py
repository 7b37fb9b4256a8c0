"""Running observation statistics: exact mean/std over every row seen, clipping, shared by every copy."""

import torch
from tensordict import TensorDict
from torch import nn

from torchrl_lb.trainer.networks import ConcatInputs
from torchrl_lb.trainer.normalization import RunningNorm


def test_statistics_match_torch_over_all_batches_and_clip():
    torch.manual_seed(0)
    norm = RunningNorm({"observation": 3, "desired_goal": 2}, clip=5.0)
    batches = [
        TensorDict({"observation": torch.randn(4, 7, 3) * 10 + 3, "desired_goal": torch.randn(4, 7, 2)}, [4, 7])
        for _ in range(3)
    ]
    for batch in batches:
        norm.update(batch)
    everything = torch.cat([b["observation"].reshape(-1, 3) for b in batches])
    assert torch.allclose(norm.mean["observation"], everything.mean(0), atol=1e-5)
    assert torch.allclose(norm.std["observation"], everything.std(0, unbiased=False), atol=1e-4)
    far = norm.normalize("observation", torch.full((1, 3), 1e6))
    assert torch.equal(far, torch.full((1, 3), 5.0))


def test_state_round_trip_and_the_normaliser_is_not_a_parameter():
    norm = RunningNorm({"observation": 2})
    norm.update(TensorDict({"observation": torch.tensor([[1.0, 2.0], [3.0, 6.0]])}, [2]))
    restored = RunningNorm({"observation": 2})
    restored.load_state_dict(norm.state_dict())
    assert torch.equal(restored.mean["observation"], torch.tensor([2.0, 4.0]))
    net = ConcatInputs(nn.Linear(3, 1), ["observation"], norm)
    assert set(dict(net.named_parameters())) == {"net.weight", "net.bias"}  # statistics stay out of params
    assert not list(net.buffers())
    x = torch.tensor([[2.0, 4.0]])
    assert torch.allclose(net(x, torch.ones(1, 1)), net.net(torch.tensor([[0.0, 0.0, 1.0]])))


def test_worker_processes_see_every_statistics_update():
    """MultiSyncCollector workers act with the current statistics, not those of when they were started."""
    from torchrl.collectors import MultiSyncCollector
    from torchrl.envs import ExplorationType, set_exploration_type
    from trainer_configs import config

    from torchrl_lb.trainer.algorithms import build_algorithm
    from torchrl_lb.trainer.envs import env_factory

    torch.manual_seed(0)
    cfg = config("env=fetch_reach", "algo=ddpg", "method=her", "algo.obs_norm=true")
    make = env_factory(cfg.env)
    algo = build_algorithm(cfg.algo, make())
    collector = MultiSyncCollector([make, make], algo.policy, frames_per_batch=20, total_frames=80, device="cpu")
    try:
        for i, data in enumerate(collector):
            with set_exploration_type(ExplorationType.DETERMINISTIC):
                local = algo.policy(data.select("observation", "desired_goal").clone())["action"]
            assert torch.allclose(local, data["action"], atol=1e-5), f"batch {i}"
            shifted = {key: torch.randn(100, size) * 3 + 7 for key, size in (("observation", 10), ("desired_goal", 3))}
            algo.normalizer.update(TensorDict(shifted, [100]))  # large shifts: the actions change a lot
            collector.update_policy_weights_()
    finally:
        collector.shutdown()
