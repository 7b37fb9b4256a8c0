"""Lower bounding installed into TorchRL's TD3BCLoss: target, loss value and gradients."""

from loss_checks import LossContract


class TestTD3BCLoss(LossContract):
    LOSS = "td3_bc"
