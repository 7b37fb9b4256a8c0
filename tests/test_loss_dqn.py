"""Lower bounding installed into TorchRL's DQNLoss: target, loss value and gradients."""

import math

import torch
from loss_checks import LossContract, capture_targets, run
from loss_factories import GAMMA, make_batch, make_dqn
from torchrl.objectives import DQNLoss

from torchrl_lb import LOWER_BOUND_KEY, lower_bound


class TestDQNLoss(LossContract):
    LOSS = "dqn"


def test_double_dqn_target_is_bounded():
    torch.manual_seed(0)
    loss = DQNLoss(make_dqn().value_network, action_space="one-hot", delay_value=True, double_dqn=True)
    loss.make_value_estimator(gamma=GAMMA)
    lower_bound(loss)
    batch = make_batch("dqn", 8, terminated=False)
    seen = capture_targets(loss)
    run(loss, batch)
    y = seen[-1]
    batch.set(LOWER_BOUND_KEY, y.view(8, 1) + 1.0)
    run(loss, batch)
    torch.testing.assert_close(seen[-1], y + 1.0)
    batch.set(LOWER_BOUND_KEY, torch.full((8, 1), -math.inf))
    run(loss, batch)
    assert torch.equal(seen[-1], y)
