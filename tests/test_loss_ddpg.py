"""Lower bounding installed into TorchRL's DDPGLoss: target, loss value and gradients."""

from loss_checks import LossContract


class TestDDPGLoss(LossContract):
    LOSS = "ddpg"
