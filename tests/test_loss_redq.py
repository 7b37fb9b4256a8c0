"""Lower bounding installed into TorchRL's REDQLoss: target, loss value and gradients. REDQ keeps only "next", the
actor's inputs and the action of its batch before the target, so the bound is read under "next"
(test_lower_bound.py checks the copy)."""

from loss_checks import LossContract


class TestREDQLoss(LossContract):
    LOSS = "redq"
