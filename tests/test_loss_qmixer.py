"""Lower bounding installed into TorchRL's multi-agent QMixerLoss: the target is the team's mixed value, so the
bound is one per transition, shaped like the global reward; a per-agent bound is refused, not broadcast."""

import pytest
import torch
from loss_checks import BATCH, LossContract, build_pair, run
from loss_factories import N_AGENTS, make_batch

from torchrl_lb import LOWER_BOUND_KEY


class TestQMixerLoss(LossContract):
    LOSS = "qmixer"


@pytest.mark.parametrize("shape", [(BATCH, N_AGENTS, 1), (BATCH, N_AGENTS)])
def test_a_bound_per_agent_is_refused(shape):
    _, bounded = build_pair("qmixer")
    batch = make_batch("qmixer", BATCH, terminated=False)
    batch.set(LOWER_BOUND_KEY, torch.zeros(shape))
    with pytest.raises(ValueError, match="not one per agent"):
        run(bounded, batch)


def test_a_team_bound_without_trailing_dim_is_read():
    _, bounded = build_pair("qmixer")
    batch = make_batch("qmixer", BATCH, terminated=True)
    column = batch.clone()
    distinct = 50.0 + torch.arange(BATCH, dtype=torch.float32)  # a [B] vs [B, 1] broadcast would mix rows
    column.set(LOWER_BOUND_KEY, distinct.view(BATCH, 1))
    flat = batch.clone()
    flat.set(LOWER_BOUND_KEY, distinct)
    assert torch.equal(run(bounded, column)[0]["loss"], run(bounded, flat)[0]["loss"])
