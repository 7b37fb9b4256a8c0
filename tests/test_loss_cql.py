"""Lower bounding installed into TorchRL's CQLLoss and DiscreteCQLLoss: target, loss value and gradients. The
conservative regulariser (random and policy actions, seeded by the checks) is left as it is."""

from loss_checks import LossContract


class TestCQLLoss(LossContract):
    LOSS = "cql"


class TestCQLLossMaxQBackup(LossContract):
    LOSS = "cql_max_q_backup"


class TestDiscreteCQLLoss(LossContract):
    LOSS = "discrete_cql"
