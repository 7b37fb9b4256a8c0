"""Lower bounding installed into TorchRL's IQLLoss and DiscreteIQLLoss: the Q target r + gamma * V_target(s') is
bounded; the expectile value loss, which regresses V onto Q(s, a) and has no TD target, is not."""

import math

import pytest
import torch
from loss_checks import BATCH, LossContract, build_pair, run
from loss_factories import make_batch

from torchrl_lb import LOWER_BOUND_KEY


class TestIQLLoss(LossContract):
    LOSS = "iql"


class TestDiscreteIQLLoss(LossContract):
    LOSS = "discrete_iql"


@pytest.mark.parametrize("name", ["iql", "discrete_iql"])
def test_only_the_q_loss_sees_the_bound(name):
    stock, bounded = build_pair(name)
    batch = make_batch(name, BATCH, terminated=False)
    with_bound = batch.clone()
    with_bound.set(LOWER_BOUND_KEY, torch.full((BATCH, 1), 100.0))
    ref, _ = run(stock, batch)
    terms, _ = run(bounded, with_bound)
    assert torch.equal(terms["loss_value"], ref["loss_value"])
    assert torch.equal(terms["loss_actor"], ref["loss_actor"])
    assert not torch.equal(terms["loss_qvalue"], ref["loss_qvalue"])
    minus_inf = batch.clone()
    minus_inf.set(LOWER_BOUND_KEY, torch.full((BATCH, 1), -math.inf))
    assert torch.equal(run(bounded, minus_inf)[0]["loss_qvalue"], ref["loss_qvalue"])
