"""LowerBoundedTDEstimator on hand-made batches: the target formula, n-step gammas, diagnostics, bad input."""

import math
import warnings

import pytest
import torch
from torchrl.objectives.value import TD0Estimator
from transitions import transitions

from torchrl_lb import LOWER_BOUND_KEY, LowerBoundedTDEstimator

INF = math.inf


def batch(reward, terminated, bound=None, steps=None):
    return transitions(terminated, reward, bound=bound, steps_to_next_obs=steps)


def estimate(estimator, data, next_value):
    return estimator.value_estimate(data, next_value=torch.tensor(next_value).view(-1, 1)).squeeze(-1)


def test_target_is_max_of_bound_and_td0():
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None)
    data = batch([1.0, 1.0, 1.0, 2.0], [False, False, False, True], bound=[3.0, 0.0, -INF, 5.0])
    # y = r + 0.5 * (1 - term) * v' = [2, 2, 2, 2]
    torch.testing.assert_close(estimate(est, data, [2.0, 2.0, 2.0, 9.0]), torch.tensor([3.0, 2.0, 2.0, 5.0]))


def test_alpha_mixes_linearly():
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None, alpha=0.25)
    data = batch([1.0, 1.0], [False, False], bound=[6.0, -INF])
    torch.testing.assert_close(estimate(est, data, [2.0, 2.0]), torch.tensor([2.0 + 0.25 * 4.0, 2.0]))


def test_missing_key_or_minus_inf_leave_td0_target_exactly():
    stock = TD0Estimator(gamma=0.37, value_network=None)
    est = LowerBoundedTDEstimator(gamma=0.37, value_network=None, alpha=0.3)
    reward, term, nxt = [0.1, -2.3, 7.7], [False, True, False], [1.234, 5.0, -0.7]
    expected = estimate(stock, batch(reward, term), nxt)
    assert torch.equal(estimate(est, batch(reward, term), nxt), expected)
    assert torch.equal(estimate(est, batch(reward, term, bound=[-INF] * 3), nxt), expected)
    assert est.diagnostics["frac_bounded"] == 0.0


def test_multi_step_batches_use_gamma_power_steps_and_stay_bounded():
    """On MultiStepTransform batches the TD part uses gamma ** steps_to_next_obs; the bound composes."""
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None)
    data = batch([1.0, 1.0], [False, False], bound=[-INF, 1.3], steps=[3, 2])
    # y = r + 0.5**n * v' = [1 + 0.125 * 8, 1 + 0.25 * 8] = [2, 3]
    torch.testing.assert_close(estimate(est, data, [8.0, 8.0]), torch.tensor([2.0, 3.0]))
    data = batch([1.0, 1.0], [False, False], bound=[2.5, 1.3], steps=[3, 2])
    torch.testing.assert_close(estimate(est, data, [8.0, 8.0]), torch.tensor([2.5, 3.0]))


def test_diagnostics():
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None)
    data = batch([1.0] * 4, [False] * 4, bound=[3.0, 0.0, -INF, 4.0])
    estimate(est, data, [2.0] * 4)  # y = 2 everywhere
    diag = {k: float(v) for k, v in est.diagnostics.items()}
    assert diag == pytest.approx(
        {
            "frac_bound_higher": 0.5,
            "frac_bounded": 0.75,
            "mean_bound": (3.0 + 0.0 + 4.0) / 3,
            "mean_target_before": 2.0,
            "mean_target_after": (3.0 + 2.0 + 2.0 + 4.0) / 4,
        }
    )


def test_custom_bound_key_through_set_keys():
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None)
    est.set_keys(lower_bound=("bounds", "return"))
    data = batch([1.0], [False])
    data.set(("bounds", "return"), torch.tensor([[9.0]]))
    torch.testing.assert_close(estimate(est, data, [2.0]), torch.tensor([9.0]))


@pytest.mark.parametrize("alpha", [-0.1, 1.5])
def test_alpha_out_of_range(alpha):
    with pytest.raises(ValueError, match="alpha"):
        LowerBoundedTDEstimator(gamma=0.9, value_network=None, alpha=alpha)


@pytest.mark.parametrize("gamma", [-0.1, 1.0, 1.2])
def test_gamma_out_of_range(gamma):
    with pytest.raises(ValueError, match="gamma"):
        LowerBoundedTDEstimator(gamma=gamma, value_network=None)


def test_missing_bound_key_warns_once():
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None)
    with pytest.warns(UserWarning, match="not bounded"):
        estimate(est, batch([1.0], [False]), [2.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        estimate(est, batch([1.0], [False]), [2.0])


def test_per_kind_diagnostics_split_frac_bound_higher():
    from torchrl_lb._keys import BOUND_KIND_GOAL, BOUND_KIND_NONE, BOUND_KIND_RETURN

    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None)
    # targets r + 0.5 * 2 = 1 + 1 = 2 everywhere; bounds 5 (return), 3 (goal), 1 (goal, lower), -inf (none)
    kinds = torch.tensor([BOUND_KIND_RETURN, BOUND_KIND_GOAL, BOUND_KIND_GOAL, BOUND_KIND_NONE], dtype=torch.int8)
    td = transitions([False] * 4, [1.0] * 4, bound=[5.0, 3.0, 1.0, -float("inf")], entries={"lower_bound_kind": kinds})
    out = est.value_estimate(td, next_value=torch.full((4, 1), 2.0)).squeeze(-1)
    assert out.tolist() == [5.0, 3.0, 2.0, 2.0]
    assert float(est.diagnostics["frac_bound_higher"]) == 0.5
    assert float(est.diagnostics["frac_return_bound_higher"]) == 0.25
    assert float(est.diagnostics["frac_goal_bound_higher"]) == 0.25


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("bad", [math.nan, INF])
def test_nan_or_positive_infinite_bounds_are_refused(bad, alpha):
    """NaN or +inf in a batch would make the loss NaN, even with alpha = 0 (0 * inf): a clear error instead."""
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None, alpha=alpha)
    data = batch([1.0, 1.0], [False, False], bound=[-INF, bad])
    with pytest.raises(ValueError, match="NaN or \\+inf"):
        estimate(est, data, [1.0, 1.0])


def test_required_bound_missing_is_an_error():
    """lower_bound(loss, rb) on a buffer that makes bounds sets require_bound: a batch that lost the key (a
    sample-time ExcludeTransform, say) raises instead of training silently without the bound."""
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None, require_bound=True)
    with pytest.raises(KeyError, match="dropped it"):
        estimate(est, batch([1.0], [False]), [1.0])


def test_wider_bound_is_narrowed_toward_minus_infinity():
    """A float64 bound against a float32 target is rounded down, never up."""
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None)
    value = 0.1 + 1e-12  # float32(0.1) is above 0.1 + 1e-12
    data = batch([-10.0], [True], bound=[value])
    data.set(LOWER_BOUND_KEY, torch.tensor([[value]], dtype=torch.float64))
    got = estimate(est, data, [0.0])
    assert got.dtype == torch.float32 and float(got) <= value
    assert float(got) == pytest.approx(value, rel=1e-6)
    assert torch.tensor(value, dtype=torch.float32).item() > value  # round-to-nearest would have risen


def test_bound_without_trailing_dim_is_read_like_the_reward():
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None)
    data = batch([1.0, 1.0], [False, False])
    data.set(LOWER_BOUND_KEY, torch.tensor([5.0, -INF]))  # [N] against a [N, 1] reward
    torch.testing.assert_close(estimate(est, data, [2.0, 2.0]), torch.tensor([5.0, 2.0]))


@pytest.mark.parametrize("shape", [(2, 2), (2, 1, 2), (2, 3, 1)])
def test_bound_of_another_shape_raises_instead_of_broadcasting(shape):
    """A bound must be one per target entry: [N, 2] against a [N, 1] target would broadcast (or, reshaped, mix
    rows); it raises."""
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None)
    data = batch([1.0, 1.0], [False, False])
    data.set(LOWER_BOUND_KEY, torch.zeros(shape))
    with pytest.raises(ValueError, match=r"has shape \(2, 1\) \(the reward's\)"):
        estimate(est, data, [2.0, 2.0])


def test_bound_against_a_vector_target_must_match_it():
    """Targets with feature dims (one per atom, one per agent) take a bound of the same shape, never a column."""
    est = LowerBoundedTDEstimator(gamma=0.5, value_network=None)
    data = transitions([False, False], entries={LOWER_BOUND_KEY: torch.zeros(2, 1)})
    data.set(("next", "reward"), torch.ones(2, 3))
    data.set(("next", "terminated"), torch.zeros(2, 3, dtype=torch.bool))
    data.set(("next", "done"), torch.zeros(2, 3, dtype=torch.bool))
    with pytest.raises(ValueError, match="one bound per target entry"):
        est.value_estimate(data, next_value=torch.ones(2, 3))
    data.set(LOWER_BOUND_KEY, torch.full((2, 3), 4.0))
    assert est.value_estimate(data, next_value=torch.ones(2, 3)).eq(4.0).all()


def test_the_bounded_target_compiles_without_a_graph_break():
    """``torch.compile(fullgraph=True)`` of the bounded target: equal to eager, with no host sync in the graph
    (a NaN or +inf bound is dropped there and counted, not raised)."""
    from tensordict import TensorDict

    from torchrl_lb import LowerBoundedTDEstimator

    estimator = LowerBoundedTDEstimator(gamma=0.9, value_network=None, alpha=0.5)
    compiled = torch.compile(estimator.value_estimate, fullgraph=True, backend="eager")
    n = 32
    generator = torch.Generator().manual_seed(0)
    bound = torch.randn(n, 1, generator=generator) * 3
    bound[::4] = -torch.inf
    batch = TensorDict(
        {
            "lower_bound": bound,
            "next": {
                "reward": torch.randn(n, 1, generator=generator),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.rand(n, 1, generator=generator) < 0.2,
            },
        },
        [n],
    )
    next_value = torch.randn(n, 1, generator=generator)
    expected = estimator.value_estimate(batch.clone(), next_value=next_value)
    assert torch.equal(compiled(batch.clone(), next_value=next_value), expected)
    assert estimator.diagnostics["frac_invalid_bound"].item() == 0.0  # (compiled only: eagerly it raises)
    bad = batch.clone()
    bad["lower_bound"][1] = torch.nan
    unbounded = estimator.value_estimate(
        batch.clone().set("lower_bound", torch.full_like(bound, -torch.inf)), next_value=next_value
    )
    out = compiled(bad.clone(), next_value=next_value)
    assert torch.equal(out[1], unbounded[1])  # the NaN bound is dropped: row 1 keeps its plain target
    assert torch.equal(out[2:], expected[2:]) and torch.equal(out[0], expected[0])
    assert estimator.diagnostics["frac_invalid_bound"].item() == pytest.approx(1 / n)
    with pytest.raises(ValueError, match="NaN"):  # eager still refuses it
        estimator.value_estimate(bad, next_value=next_value)
