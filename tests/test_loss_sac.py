"""Lower bounding installed into TorchRL's SACLoss: target, loss value and gradients."""

from loss_checks import LossContract


class TestSACLoss(LossContract):
    LOSS = "sac"
