"""Lower bounding installed into TorchRL's TD3Loss: target, loss value and gradients."""

from loss_checks import LossContract
from loss_factories import GAMMA, make_td3

from torchrl_lb import lower_bound


class TestTD3Loss(LossContract):
    LOSS = "td3"


def test_custom_value_key_survives_installation():
    """Pitfall: an estimator instance does not inherit the loss's keys; lower_bound must copy them."""
    loss = make_td3()
    loss.set_keys(state_action_value="q")
    loss.make_value_estimator(gamma=GAMMA)
    assert loss.value_estimator.tensor_keys.value == "q"
    lower_bound(loss)
    assert loss.value_estimator.tensor_keys.value == "q"
