"""Lower bounding installed into TorchRL's sac loss: target, loss value and gradients."""
import pytest
from loss_checks import (
    check_keys_and_gamma_kept,
    check_loss_regresses_to_bound,
    check_no_bound_is_stock,
    check_target_is_bounded,
)

LOSS = "sac"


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
