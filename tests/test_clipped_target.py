"""ClippedTDEstimator (the HER reference's target clamp): the clamp against a hand-computed reference, exactness
without a range, its survival through lower_bound and install_estimator, and the trainer's algo.target_range."""

import math

import pytest
import torch
from loss_checks import BATCH, capture_targets, run
from loss_factories import GAMMA, LOSS_FACTORIES, make_batch, make_td3
from omegaconf import open_dict
from torchrl.objectives.value import TD0Estimator
from trainer_configs import config, install_method, replay_buffer
from transitions import transitions

from torchrl_lb import LOWER_BOUND_KEY, LowerBoundedTDEstimator, lower_bound
from torchrl_lb.objectives import ClippedTDEstimator, OptimalityTighteningEstimator, install_estimator
from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.envs import env_factory
from torchrl_lb.trainer.validation import check_config

INF = math.inf


def estimate(estimator, data, next_value):
    return estimator.value_estimate(data, next_value=torch.tensor(next_value).view(-1, 1)).squeeze(-1)


def test_target_is_clamped_to_the_range():
    est = ClippedTDEstimator(gamma=0.5, value_network=None, value_min=-4.0, value_max=0.0)
    data = transitions([False, False, False, True], [-1.0, -1.0, 0.5, -1.0])
    # y = r + 0.5 * (1 - term) * v' = [-1 - 5, -1 - 1, 0.5 + 1, -1]
    torch.testing.assert_close(estimate(est, data, [-10.0, -2.0, 2.0, -50.0]), torch.tensor([-4.0, -2.0, 0.0, -1.0]))


def test_one_sided_ranges():
    data = transitions([False, False], [-1.0, 1.0])
    low = ClippedTDEstimator(gamma=0.5, value_network=None, value_min=-3.0)
    torch.testing.assert_close(estimate(low, data, [-10.0, 10.0]), torch.tensor([-3.0, 6.0]))
    high = ClippedTDEstimator(gamma=0.5, value_network=None, value_max=2.0)
    torch.testing.assert_close(estimate(high, data, [-10.0, 10.0]), torch.tensor([-6.0, 2.0]))


def test_no_range_is_td0_exactly():
    stock, clipped = (cls(gamma=0.37, value_network=None) for cls in (TD0Estimator, ClippedTDEstimator))
    data = transitions([False, True, False], [0.1, -2.3, 7.7])
    assert torch.equal(estimate(clipped, data, [1.234, 5.0, -0.7]), estimate(stock, data, [1.234, 5.0, -0.7]))
    assert not clipped.clips


@pytest.mark.parametrize(
    "value_min, value_max, match",
    [
        (0.0, 0.0, "below"),
        (1.0, -1.0, "below"),
        (-INF, 0.0, "finite"),
        (None, math.nan, "finite"),
    ],
)
def test_bad_ranges_raise(value_min, value_max, match):
    with pytest.raises(ValueError, match=match):
        ClippedTDEstimator(gamma=0.9, value_network=None, value_min=value_min, value_max=value_max)


def test_bound_applies_to_the_clamped_target():
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None, value_min=-4.0, value_max=0.0)
    data = transitions([False, False, False], [-1.0, -1.0, -1.0], bound=[-3.0, -INF, -5.0])
    # y = [-6, -6, -1.5], clamped [-4, -4, -1.5], bounded max(f, .) = [-3, -4, -1.5]
    torch.testing.assert_close(estimate(est, data, [-10.0, -10.0, -1.0]), torch.tensor([-3.0, -4.0, -1.5]))
    assert float(est.diagnostics["mean_target_before"]) == pytest.approx((-4.0 - 4.0 - 1.5) / 3)


@pytest.mark.parametrize("name", ["ddpg", "td3", "sac", "dqn", "redq"])
def test_lower_bound_keeps_the_range_and_the_loss_uses_it(name):
    """On a real loss: lower_bound keeps the clamp, and with f = -inf everywhere the bounded loss and its gradients
    are bit-identical to the clamped stock loss's; the targets it computes are within the range."""
    losses = []
    for bounded in (False, True):
        torch.manual_seed(0)
        loss = LOSS_FACTORIES[name]()
        loss.make_value_estimator(gamma=GAMMA)
        install_estimator(loss, ClippedTDEstimator, value_min=-0.5, value_max=0.25)
        if bounded:
            lower_bound(loss)
            assert type(loss.value_estimator) is LowerBoundedTDEstimator
            assert (loss.value_estimator.value_min, loss.value_estimator.value_max) == (-0.5, 0.25)
        losses.append(loss)
    batch = make_batch(name, BATCH, terminated=False)
    batch.set(LOWER_BOUND_KEY, torch.full((BATCH, 1), -INF))
    seen = capture_targets(losses[1])
    stock_terms, stock_grads = run(losses[0], batch)
    terms, grads = run(losses[1], batch)
    assert seen and all(bool(((t >= -0.5) & (t <= 0.25)).all()) for t in seen)
    assert any(bool(((t == -0.5) | (t == 0.25)).any()) for t in seen)  # the clamp acted on this batch
    assert terms.keys() == stock_terms.keys() and all(torch.equal(terms[k], stock_terms[k]) for k in terms)
    assert grads.keys() == stock_grads.keys() and all(torch.equal(grads[k], stock_grads[k]) for k in grads)


def test_an_estimator_that_cannot_clamp_does_not_replace_one_that_does():
    loss = make_td3()
    loss.make_value_estimator(gamma=GAMMA)
    install_estimator(loss, ClippedTDEstimator, value_min=-1.0, value_max=0.0)
    with pytest.raises(TypeError, match="drop the clamp"):
        install_estimator(loss, OptimalityTighteningEstimator, n_steps=2, slice_len=3, taken_value=lambda batch: None)
    unclamped = make_td3()
    unclamped.make_value_estimator(gamma=GAMMA)
    install_estimator(unclamped, ClippedTDEstimator)  # no range: nothing to drop
    install_estimator(unclamped, OptimalityTighteningEstimator, n_steps=2, slice_len=3, taken_value=lambda batch: None)


def pioneer_like(*overrides):
    return config("env=fetch_reach", "algo=td3", "total_frames=400", "algo.init_random_frames=100", *overrides)


def test_trainer_target_range_installs_the_clamp_and_survives_the_method():
    cfg = pioneer_like("method=lb_dr_gd", "algo.target_range=[-50.0,0.0]")
    check_config(cfg)
    env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, env)
    assert type(algo.loss.value_estimator) is ClippedTDEstimator
    install_method(cfg, algo, replay_buffer(cfg))
    estimator = algo.loss.value_estimator
    assert isinstance(estimator, LowerBoundedTDEstimator)
    assert (estimator.value_min, estimator.value_max) == (-50.0, 0.0)
    env.close()
    cfg = pioneer_like("method=her")
    env = env_factory(cfg.env)()
    assert type(build_algorithm(cfg.algo, env).loss.value_estimator) is TD0Estimator  # default: no clamp
    env.close()


@pytest.mark.parametrize("value", ["[0.0]", "[1.0,0.0]", "[-1.0,0.0,1.0]", "[-inf,0.0]"])
def test_trainer_refuses_a_bad_target_range(value):
    with pytest.raises(ValueError, match="algo.target_range"):
        check_config(pioneer_like(f"algo.target_range={value}"))


@pytest.mark.parametrize("method", ["td_lambda", "retrace", "opt_tight"])
def test_trainer_refuses_a_target_range_with_multi_step_targets(method):
    cfg = config("env=pendulum", "algo=sac", f"method={method}", "algo.target_range=[-100.0,0.0]")
    with pytest.raises(ValueError, match="target_range=null"):
        check_config(cfg)
    with open_dict(cfg):
        cfg.algo.target_range = None
    check_config(cfg)
