"""Lower bounding installed into TorchRL's dqn loss: target, loss value and gradients."""
import pytest
from loss_checks import (
    check_keys_and_gamma_kept,
    check_loss_regresses_to_bound,
    check_no_bound_is_stock,
    check_target_is_bounded,
)

LOSS = "dqn"


def test_keeps_gamma_keys_and_value_network():
    check_keys_and_gamma_kept(LOSS)


def test_without_bound_equals_stock_loss_exactly():
    check_no_bound_is_stock(LOSS)


@pytest.mark.parametrize("alpha", [1.0, 0.5])
def test_target_is_alpha_mix_of_y_and_max_f_y(alpha):
    check_target_is_bounded(LOSS, alpha)


@pytest.mark.parametrize("alpha", [1.0, 0.5])
def test_loss_regresses_to_bounded_target(alpha):
    check_loss_regresses_to_bound(LOSS, alpha)


def test_double_dqn_target_is_bounded():
    import math

    import torch
    from loss_factories import GAMMA, make_batch, make_dqn
    from loss_checks import capture_targets, run
    from torchrl.objectives import DQNLoss

    from torchrl_lb import LOWER_BOUND_KEY, lower_bound

    torch.manual_seed(0)
    loss = DQNLoss(make_dqn().value_network, action_space="one-hot", delay_value=True, double_dqn=True)
    loss.make_value_estimator(gamma=GAMMA)
    lower_bound(loss)
    batch = make_batch(LOSS, 8, terminated=False)
    seen = capture_targets(loss)
    run(loss, batch)
    y = seen[-1]
    batch.set(LOWER_BOUND_KEY, y.view(8, 1) + 1.0)
    run(loss, batch)
    torch.testing.assert_close(seen[-1], y + 1.0)
    batch.set(LOWER_BOUND_KEY, torch.full((8, 1), -math.inf))
    run(loss, batch)
    assert torch.equal(seen[-1], y)
