"""Lower bounding installed into TorchRL's CrossQLoss: target, loss value and gradients."""

from loss_checks import LossContract


class TestCrossQLoss(LossContract):
    LOSS = "crossq"
