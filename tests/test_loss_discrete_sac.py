"""Lower bounding installed into TorchRL's DiscreteSACLoss: target, loss value and gradients."""

from loss_checks import LossContract


class TestDiscreteSACLoss(LossContract):
    LOSS = "discrete_sac"
