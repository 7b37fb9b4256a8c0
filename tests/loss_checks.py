"""Checks that every supported loss must pass once ``lower_bound`` is installed (used by test_loss_*.py)."""

from __future__ import annotations

import math

import pytest

import torch
from loss_factories import BOUND_UNDER_NEXT, CRITIC_TERM, GAMMA, LOSS_FACTORIES, make_batch

from torchrl_lb import LOWER_BOUND_KEY, LowerBoundedTDEstimator, lower_bound
from torchrl_lb._keys import BOUND_KIND_KEY

BATCH = 16


def build_pair(name: str, alpha: float = 1.0, drop_bound: bool = False):
    """Two identical losses: the stock one and the lower-bounded one. ``drop_bound`` points the bounded one's
    estimator at a key no batch has, as if the loss dropped the bound: the checks must then fail."""
    torch.manual_seed(0)
    stock = LOSS_FACTORIES[name]()
    stock.make_value_estimator(gamma=GAMMA)
    torch.manual_seed(0)
    bounded = LOSS_FACTORIES[name]()
    bounded.make_value_estimator(gamma=GAMMA)
    lower_bound(bounded, alpha=alpha)
    if drop_bound:
        bounded.value_estimator.set_keys(lower_bound="no_such_bound")
    return stock, bounded


def read_key(name: str, key: str) -> tuple | str:
    """Where the estimator of lower-bounded loss ``name`` reads ``key``: under "next" for the losses that keep
    only "next" (and the actor's inputs and the action) of their batch before the target."""
    return ("next", key) if name in BOUND_UNDER_NEXT else key


def run(loss, batch, seed: int = 1):
    """Loss terms and parameter gradients of one forward/backward under a fixed RNG state."""
    loss.zero_grad(set_to_none=True)
    torch.manual_seed(seed)
    out = loss(batch.clone())
    terms = {k: v.detach() for k, v in out.items() if k.startswith("loss")}
    sum(v for k, v in out.items() if k.startswith("loss")).backward()
    grads = {n: p.grad.clone() for n, p in loss.named_parameters() if p.grad is not None}
    return terms, grads


def capture_targets(loss):
    """Records every target the loss's estimator returns."""
    seen = []
    estimator = loss.value_estimator
    original = estimator.value_estimate

    def spy(*args, **kwargs):
        out = original(*args, **kwargs)
        seen.append(out.detach().clone())
        return out

    estimator.value_estimate = spy
    return seen


def check_keys_and_gamma_kept(name: str) -> None:
    stock, bounded = build_pair(name)
    torch.manual_seed(0)
    loss = LOSS_FACTORIES[name]()
    loss.make_value_estimator(gamma=GAMMA)
    value_network = loss.value_estimator.value_network
    lower_bound(loss)
    assert isinstance(loss.value_estimator, LowerBoundedTDEstimator)
    assert loss.value_estimator.value_network is value_network
    assert torch.equal(loss.value_estimator.gamma, stock.value_estimator.gamma)
    assert math.isclose(float(loss.value_estimator.gamma), GAMMA, rel_tol=1e-6)
    kept = dict(vars(loss.value_estimator.tensor_keys))
    assert kept.pop("lower_bound") == read_key(name, LOWER_BOUND_KEY)
    assert kept.pop("lower_bound_kind") == read_key(name, BOUND_KIND_KEY)
    assert kept == dict(vars(stock.value_estimator.tensor_keys))


def check_no_bound_is_stock(name: str) -> None:
    """With no bound key, or f = -inf everywhere, loss values and gradients equal the stock loss exactly."""
    stock, bounded = build_pair(name)
    batch = make_batch(name, BATCH, terminated=torch.arange(BATCH) % 4 == 0)
    ref_terms, ref_grads = run(stock, batch)
    without_key_terms, without_key_grads = run(bounded, batch)
    minus_inf = batch.clone()
    minus_inf.set(LOWER_BOUND_KEY, torch.full((BATCH, 1), -math.inf))
    inf_terms, inf_grads = run(bounded, minus_inf)
    for terms, grads in ((without_key_terms, without_key_grads), (inf_terms, inf_grads)):
        assert terms.keys() == ref_terms.keys()
        for key in ref_terms:
            assert torch.equal(terms[key], ref_terms[key]), key
        assert grads.keys() == ref_grads.keys()
        for key in ref_grads:
            assert torch.equal(grads[key], ref_grads[key]), key


def check_target_is_bounded(name: str, alpha: float, drop_bound: bool = False) -> None:
    """On transitions where f > y the estimator's target is the alpha mix of y and max(f, y)."""
    stock, bounded = build_pair(name, alpha=alpha, drop_bound=drop_bound)
    batch = make_batch(name, BATCH, terminated=torch.arange(BATCH) % 4 == 0)
    stock_targets = capture_targets(stock)
    run(stock, batch)
    y = stock_targets[-1]
    above = (torch.arange(BATCH) % 2 == 0).view_as(y)
    bound = torch.where(above, y + 1.5, y - 1.5)
    bound[1] = -math.inf
    with_bound = batch.clone()
    with_bound.set(LOWER_BOUND_KEY, bound.view(BATCH, 1))
    bounded_targets = capture_targets(bounded)
    run(bounded, with_bound)
    expected = (1 - alpha) * y + alpha * torch.maximum(bound, y)
    torch.testing.assert_close(bounded_targets[-1], expected)
    diag = bounded.value_estimator.diagnostics
    assert float(diag["frac_bound_higher"]) == 0.5
    assert float(diag["frac_bounded"]) == (BATCH - 1) / BATCH


def check_loss_regresses_to_bound(name: str, alpha: float, drop_bound: bool = False) -> None:
    """On terminal transitions y = r: the bounded loss equals the stock loss whose reward is the bounded
    target, in value and in gradients (so the bound really is what the critic regresses to)."""
    stock, bounded = build_pair(name, alpha=alpha, drop_bound=drop_bound)
    batch = make_batch(name, BATCH, terminated=True)
    reward = batch["next", "reward"]
    bound = torch.where(torch.arange(BATCH).view(BATCH, 1) % 2 == 0, reward + 2.0, -math.inf)
    with_bound = batch.clone()
    with_bound.set(LOWER_BOUND_KEY, bound)
    target = torch.lerp(reward, torch.maximum(bound, reward), alpha)
    shifted = batch.clone()
    shifted.set(("next", "reward"), target)
    ref_terms, ref_grads = run(stock, shifted)
    terms, grads = run(bounded, with_bound)
    for key in ref_terms:
        torch.testing.assert_close(terms[key], ref_terms[key])
    for key in ref_grads:
        torch.testing.assert_close(grads[key], ref_grads[key])
    plain_terms, _ = run(stock, batch)
    critic_key = CRITIC_TERM.get(name, "loss_qvalue")
    assert not torch.equal(terms[critic_key], plain_terms[critic_key]), "the bound did not reach the loss"
    assert any(g.abs().sum() > 0 for g in grads.values())


class LossContract:
    """What lower bounding must guarantee in every supported loss: a ``Test*`` subclass per loss sets LOSS."""

    LOSS: str

    def test_keeps_gamma_keys_and_value_network(self):
        check_keys_and_gamma_kept(self.LOSS)

    def test_without_bound_equals_stock_loss_exactly(self):
        check_no_bound_is_stock(self.LOSS)

    @pytest.mark.parametrize("alpha", [1.0, 0.5])
    def test_target_is_alpha_mix_of_y_and_max_f_y(self, alpha):
        check_target_is_bounded(self.LOSS, alpha)

    @pytest.mark.parametrize("alpha", [1.0, 0.5])
    def test_loss_regresses_to_bounded_target(self, alpha):
        check_loss_regresses_to_bound(self.LOSS, alpha)

    @pytest.mark.parametrize("check", [check_target_is_bounded, check_loss_regresses_to_bound])
    def test_checks_fail_when_the_bound_is_dropped(self, check):
        """The two checks above can fail: with the bound out of the estimator's reach they do."""
        with pytest.warns(UserWarning, match="not bounded"), pytest.raises(AssertionError):
            check(self.LOSS, 1.0, drop_bound=True)
