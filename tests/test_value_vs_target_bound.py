"""Bounding the target vs bounding the value (paper, Section 4.2 and Appendix A.6), with the real losses.

A table-sized DQN (one-hot states, one action) learns the two-state task of Appendix A.6 from replayed
episodes: ``S0 -> S1`` with reward 0, then ``S1`` ends with reward +2 or -2, each half the time. The true
values are ``v(S0) = v(S1) = 0``; training starts from an over-estimate, ``Q = 5`` everywhere.

* ``lb_dr`` bounds the target with the episode's return: ``S1``'s target is ``max(r, r) = r``, so its
  over-estimate is corrected to exactly 0 (``S0`` keeps the A.6 bias: ``gamma``, from the lucky episodes).
* ``q_lb`` bounds the value (a self-imitation loss ``relu(f - Q)^2`` next to the TD loss): the lucky return
  pulls ``Q(S1)`` up and nothing pulls it down as hard, so it stays over-estimated.
* The value penalty alone has zero gradient on an over-estimate: it keeps the initial 5 untouched.
"""

import pytest
import torch
from torch import nn
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss
from transitions import transitions

from torchrl_lb.trainer.algorithms import Algorithm
from torchrl_lb.trainer.config import EnvConfig
from torchrl_lb import lower_bound
from torchrl_lb.trainer.methods import METHODS

GAMMA = 0.9
S0, S1 = [1.0, 0.0], [0.0, 1.0]


def replay(rewards):
    """One two-step episode per final reward, with the return-to-go of each transition as its bound."""
    obs, nxt, reward, term, bound = [], [], [], [], []
    for r in rewards:
        obs += [S0, S1]
        nxt += [S1, S1]
        reward += [0.0, r]
        term += [False, True]
        bound += [GAMMA * r, r]
    return transitions(term, reward, observation=obs, next_observation=nxt, action=torch.ones(len(obs), 1), bound=bound)


def train(method: str, rewards, steps: int = 400, td_loss: bool = True):
    """Full-batch gradient descent from Q = 5; returns (Q(S0), Q(S1))."""
    table = nn.Linear(2, 1, bias=False)
    nn.init.constant_(table.weight, 5.0)
    actor = QValueActor(table, in_keys=["observation"], action_space="one-hot")
    loss = DQNLoss(actor, action_space="one-hot", delay_value=False)
    loss.make_value_estimator(gamma=GAMMA)
    algo = Algorithm(loss=loss, policy=actor, exploration_policy=actor, target_updater=None, anneal=None)
    settings = {"coef": 1.0} if method == "q_lb" else {}
    chosen = METHODS[method](**settings)
    extra = chosen.prepare_loss(algo, None, GAMMA, EnvConfig(name="chain"))
    if chosen.bounds_target:  # the training script's second line (the bound is in the batch: no buffer)
        lower_bound(loss, None, alpha=chosen.alpha)
    optim = torch.optim.SGD(table.parameters(), lr=0.1)
    batch = replay(rewards)
    for _ in range(steps):
        total = loss(batch.clone())["loss"] if td_loss else 0.0
        for term in extra.values():
            total = total + term(batch.clone())
        optim.zero_grad()
        if torch.is_tensor(total) and total.requires_grad:
            total.backward()
            optim.step()
    return tuple(table.weight.detach().view(-1).tolist())


STOCHASTIC = [2.0, -2.0]


def test_plain_td_corrects_the_over_estimate():
    q0, q1 = train("none", STOCHASTIC)
    assert q0 == pytest.approx(0.0, abs=1e-3) and q1 == pytest.approx(0.0, abs=1e-3)


def test_bounding_the_target_corrects_the_over_estimate():
    q0, q1 = train("lb_dr", STOCHASTIC)
    assert q1 == pytest.approx(0.0, abs=1e-3)  # from 5 to the true value
    assert q0 == pytest.approx(GAMMA, abs=1e-3)  # A.6: the lucky episode's bound lifts S0's target to 2 gamma


def test_bounding_the_value_keeps_an_over_estimate():
    q0, q1 = train("q_lb", STOCHASTIC)
    # Fixed point of mean (Q - y)^2 + mean relu(f - Q)^2 over the four rows. S1: (q1 - 2) + (q1 + 2) = (2 - q1),
    # only the lucky return pushing (up): q1 = 2/3. S0: 2 (q0 - gamma q1) = (1.8 - q0): q0 = 1.
    assert q1 == pytest.approx(2 / 3, abs=1e-3)
    assert q0 == pytest.approx(1.0, abs=1e-3)


def test_the_value_bound_alone_never_lowers_an_over_estimate():
    assert train("q_lb", STOCHASTIC, steps=200, td_loss=False) == pytest.approx((5.0, 5.0))


def test_deterministic_task_both_reach_the_true_values():
    """With one outcome (+2) the return is the true value: both learn v(S1) = 2, v(S0) = 1.8."""
    for method in ("lb_dr", "q_lb"):
        q0, q1 = train(method, [2.0])
        assert q0 == pytest.approx(1.8, abs=1e-3) and q1 == pytest.approx(2.0, abs=1e-3), method
