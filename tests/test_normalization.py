"""Running observation statistics: exact mean/std over every row seen, clipping, shared by every copy."""
import torch
from tensordict import TensorDict
from torch import nn

from torchrl_lb.trainer.normalization import ConcatInputs, RunningNorm


def test_statistics_match_torch_over_all_batches_and_clip():
    torch.manual_seed(0)
    norm = RunningNorm({"observation": 3, "desired_goal": 2}, clip=5.0)
    batches = [TensorDict({"observation": torch.randn(4, 7, 3) * 10 + 3, "desired_goal": torch.randn(4, 7, 2)},
                          [4, 7]) for _ in range(3)]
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
