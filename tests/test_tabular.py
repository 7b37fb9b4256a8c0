"""Tests for torchrl_lb.tabular: Theorem 1 on finite MDPs, the chain speed-up, and Appendix A.6."""

from __future__ import annotations

import functools
from typing import Callable

import pytest
import torch

from torchrl_lb.tabular import (
    FiniteMDP,
    IterationResult,
    chain_mdp,
    discounted_return_bound,
    main,
    optimal_q_values,
    optimal_values,
    q_iteration,
    random_mdp,
    value_iteration,
)

TOL = 1e-6
SEEDS = range(30)
F64 = torch.float64


@functools.lru_cache(maxsize=None)
def _case(seed: int) -> tuple[FiniteMDP, torch.Tensor, torch.Tensor]:
    """A seeded random MDP (5-30 states, 2-4 actions, gamma 0.9-0.99) with its v* and Q*.

    Odd seeds have sparse, non-negative rewards, so there v* >= 0 and the default start 0 is
    below v*.
    """
    g = torch.Generator().manual_seed(seed)
    num_states = int(torch.randint(5, 31, (), generator=g))
    num_actions = int(torch.randint(2, 5, (), generator=g))
    gamma = 0.9 + 0.09 * torch.rand((), generator=g).item()
    mdp = random_mdp(num_states, num_actions, gamma, generator=g, sparse_reward=seed % 2 == 1)
    return mdp, optimal_values(mdp), optimal_q_values(mdp)


def _deterministic_case(seed: int) -> tuple[FiniteMDP, torch.Tensor, torch.Tensor]:
    """`_case(seed)` with each (s, a) sent to one random successor instead."""
    mdp, _, _ = _case(seed)
    g = torch.Generator().manual_seed(1000 + seed)
    successors = torch.randint(mdp.num_states, (mdp.num_states, mdp.num_actions), generator=g)
    transitions = torch.nn.functional.one_hot(successors, mdp.num_states).to(F64)
    deterministic = FiniteMDP(transitions, mdp.rewards, mdp.gamma)
    return deterministic, optimal_values(deterministic), optimal_q_values(deterministic)


def _q_of(mdp: FiniteMDP, values: torch.Tensor) -> torch.Tensor:
    """``r + gamma * P v``: action values of acting once, then following ``values``."""
    return mdp.rewards + mdp.gamma * mdp.transitions @ values


def _bounds(mdp: FiniteMDP, star: torch.Tensor, g: torch.Generator) -> dict[str, torch.Tensor]:
    """Valid lower bounds shaped like ``star`` (v* [S] or Q* [S, A])."""
    policy = torch.randint(mdp.num_actions, (mdp.num_states,), generator=g)
    v_pi = discounted_return_bound(mdp, policy)
    return {
        "random policy's value": v_pi if star.dim() == 1 else _q_of(mdp, v_pi),
        "optimum minus slack": star - 2 * torch.rand(star.shape, generator=g, dtype=F64),
        "very low": torch.full_like(star, -1e9),
    }


def _iterations(
    v_star: torch.Tensor, q_star: torch.Tensor
) -> list[tuple[Callable[..., IterationResult], torch.Tensor]]:
    """(iterate function, its optimum) for state values and for action values."""
    return [(value_iteration, v_star), (q_iteration, q_star)]


@pytest.mark.parametrize("seed", SEEDS)
def test_theorem1_bounded_iteration_converges_to_the_optimum(seed: int) -> None:
    """From any start, max(f, B v) reaches v*, and each sweep shrinks the error by gamma."""
    mdp, v_star, q_star = _case(seed)
    g = torch.Generator().manual_seed(seed)
    for iterate, star in _iterations(v_star, q_star):
        noise = 3 * torch.randn(star.shape, generator=g, dtype=F64)
        starts = [None, star + noise]  # starts below and above v*: the next test
        for name, bound in _bounds(mdp, star, g).items():
            for init in starts:
                # converged: within TOL of v*, the optimum of the plain Bellman operator.
                assert iterate(mdp, bound, tol=TOL, init=init, reference=star).converged, name
            # Appendix A.1: ||M_f B(x) - v*|| <= gamma ||x - v*|| for any x.
            x = star + noise
            one_sweep = iterate(mdp, bound, tol=0.0, max_sweeps=1, init=x, reference=star)
            error_after = (one_sweep.values - star).abs().max()
            assert error_after <= mdp.gamma * (x - star).abs().max() + 1e-12


@pytest.mark.parametrize("seed", SEEDS)
def test_theorem1_bound_never_costs_sweeps_from_below_or_above(seed: int) -> None:
    """Starting below v*, the bounded run is never slower; starting above, it is the same run."""
    mdp, v_star, q_star = _case(seed)
    g = torch.Generator().manual_seed(seed)
    for iterate, star in _iterations(v_star, q_star):
        gap = 3 * torch.rand(star.shape, generator=g, dtype=F64)
        below = [star - gap]
        if (star >= 0).all():  # sparse non-negative rewards: the default start 0 is below v*
            below.append(None)
        bounds = _bounds(mdp, star, g)
        for init in below:
            plain = iterate(mdp, tol=TOL, init=init, reference=star)
            for name, bound in bounds.items():
                bounded = iterate(mdp, bound, tol=TOL, init=init, reference=star)
                assert bounded.converged, (iterate.__name__, name)
                assert bounded.sweeps <= plain.sweeps, (iterate.__name__, name)
        above = star + gap
        plain = iterate(mdp, tol=TOL, init=above, reference=star)
        for name, bound in bounds.items():
            bounded = iterate(mdp, bound, tol=TOL, init=above, reference=star)
            assert bounded.converged and bounded.sweeps == plain.sweeps, (iterate.__name__, name)


@pytest.mark.parametrize("seed", range(0, 30, 3))
def test_theorem1_bound_never_costs_sweeps_in_deterministic_mdps(seed: int) -> None:
    """In a deterministic MDP B(max(x, y)) = max(B x, B y), so the bounded run is never
    slower from any start, including the default 0 and starts on both sides of v*."""
    mdp, v_star, q_star = _deterministic_case(seed)
    g = torch.Generator().manual_seed(seed)
    for iterate, star in _iterations(v_star, q_star):
        starts = [None, star + 3 * torch.randn(star.shape, generator=g, dtype=F64)]
        bounds = _bounds(mdp, star, g)
        for init in starts:
            plain = iterate(mdp, tol=TOL, init=init, reference=star)
            for name, bound in bounds.items():
                bounded = iterate(mdp, bound, tol=TOL, init=init, reference=star)
                assert bounded.converged, (iterate.__name__, name)
                assert bounded.sweeps <= plain.sweeps, (iterate.__name__, name)


def test_bound_can_cost_a_sweep_from_a_start_on_both_sides_of_the_optimum() -> None:
    """Stochastic MDP, start with errors of both signs: even f = v* can cost a sweep.

    One action. State 0 goes to 1 or 2 (1/2 each), 1 -> 3, 2 -> 4, 3 and 4 -> terminal 5; all
    rewards are 0, so v* = 0. Start with v(3) = +1, v(4) = -1. Plain sweeps: v(1) = gamma and
    v(2) = -gamma cancel in v(0), so 2 sweeps reach v*. With f = v* = 0, v(2) is lifted to 0,
    v(0) becomes gamma**2 / 2, and it takes a third sweep. The error still shrinks by gamma
    per sweep, as Appendix A.1 proves; only the comparison with the plain run fails.
    """
    successors = {0: [1, 2], 1: [3], 2: [4], 3: [5], 4: [5], 5: [5]}
    transitions = torch.zeros(6, 1, 6, dtype=F64)
    for s, nexts in successors.items():
        transitions[s, 0, nexts] = 1.0 / len(nexts)
    terminal = torch.tensor([False] * 5 + [True])
    mdp = FiniteMDP(transitions, torch.zeros(6, 1, dtype=F64), 0.9, terminal)
    init = torch.tensor([0.0, 0.0, 0.0, 1.0, -1.0, 0.0], dtype=F64)
    v_star = optimal_values(mdp)
    assert torch.equal(v_star, torch.zeros(6, dtype=F64))

    assert value_iteration(mdp, init=init).sweeps == 2
    assert value_iteration(mdp, v_star, init=init).sweeps == 3


def test_chain_optimal_values_match_closed_form() -> None:
    length, gamma = 50, 0.99
    mdp = chain_mdp(length, gamma)
    expected = gamma ** torch.arange(length - 2, -2, -1, dtype=F64)
    expected[-1] = 0.0
    torch.testing.assert_close(optimal_values(mdp), expected, rtol=0, atol=1e-12)
    always_right = torch.ones(length, dtype=torch.long)
    v_right = discounted_return_bound(mdp, always_right)  # the optimal policy
    torch.testing.assert_close(v_right, expected, rtol=0, atol=1e-12)


def test_chain_good_bound_needs_far_fewer_sweeps() -> None:
    """Long horizon, sparse reward: a policy optimal on the right 3/4 of the chain
    gives a bound that cuts the sweeps to v* from 49 to about a quarter."""
    length = 50
    mdp = chain_mdp(length, 0.99)
    partial = (torch.arange(length) >= length // 4).long()
    v_bound = discounted_return_bound(mdp, partial)
    q_bound = _q_of(mdp, v_bound).masked_fill(mdp.terminal[:, None], 0.0)

    plain_v = value_iteration(mdp, tol=TOL)
    bounded_v = value_iteration(mdp, v_bound, tol=TOL)
    assert plain_v.sweeps == length - 1  # one state per sweep, from the goal back to state 0
    assert bounded_v.converged and 3 * bounded_v.sweeps <= plain_v.sweeps

    plain_q = q_iteration(mdp, tol=TOL)
    bounded_q = q_iteration(mdp, q_bound, tol=TOL)
    assert bounded_q.converged and 3 * bounded_q.sweeps <= plain_q.sweeps


def test_policy_value_is_a_lower_bound_and_solves_the_bellman_equation() -> None:
    mdp, v_star, _ = _case(3)
    g = torch.Generator().manual_seed(3)
    policy = torch.randint(mdp.num_actions, (mdp.num_states,), generator=g)
    v_pi = discounted_return_bound(mdp, policy)
    states = torch.arange(mdp.num_states)
    torch.testing.assert_close(v_pi, _q_of(mdp, v_pi)[states, policy])
    assert (v_pi <= v_star + 1e-9).all()


def test_bound_above_the_optimum_is_rejected() -> None:
    mdp, v_star, q_star = _case(0)
    too_high = v_star.clone()
    too_high[2] += 0.5
    with pytest.raises(ValueError, match=r"not a lower bound.*0\.5 at index \(2,\)"):
        value_iteration(mdp, too_high, reference=v_star)
    too_high_q = q_star.clone()
    too_high_q[1, 1] += 0.1
    with pytest.raises(ValueError, match=r"not a lower bound.*at index \(1, 1\)"):
        q_iteration(mdp, too_high_q, reference=q_star)
    # The tightest valid bounds pass.
    assert value_iteration(mdp, v_star, reference=v_star).converged
    assert q_iteration(mdp, q_star, reference=q_star).converged


@pytest.mark.parametrize("gamma", [1.0, 1.5, -0.1])
def test_gamma_outside_unit_interval_is_rejected(gamma: float) -> None:
    with pytest.raises(ValueError, match="gamma must be in"):
        chain_mdp(5, gamma)


def test_bad_shapes_and_probabilities_are_rejected() -> None:
    transitions = torch.full((3, 2, 3), 1 / 3, dtype=F64)
    rewards = torch.zeros(3, 2, dtype=F64)
    with pytest.raises(ValueError, match="transitions must be shaped"):
        FiniteMDP(transitions[:, 0], rewards, 0.9)
    with pytest.raises(ValueError, match="transitions must be shaped"):
        FiniteMDP(transitions[:, :, :2], rewards, 0.9)
    with pytest.raises(ValueError, match="rewards must be shaped"):
        FiniteMDP(transitions, rewards.T, 0.9)
    with pytest.raises(ValueError, match="sum to 1"):
        FiniteMDP(transitions * 0.9, rewards, 0.9)
    negative = transitions.clone()
    negative[0, 0] = torch.tensor([1.5, -0.5, 0.0])  # sums to 1
    with pytest.raises(ValueError, match="non-negative"):
        FiniteMDP(negative, rewards, 0.9)
    with pytest.raises(ValueError, match="terminal must be"):
        FiniteMDP(transitions, rewards, 0.9, terminal=torch.zeros(3))

    mdp = FiniteMDP(transitions, rewards, 0.9)
    with pytest.raises(ValueError, match="lower_bound must be shaped"):
        value_iteration(mdp, torch.zeros(4, dtype=F64))
    with pytest.raises(ValueError, match="lower_bound must be shaped"):
        q_iteration(mdp, torch.zeros(3, dtype=F64))
    with pytest.raises(ValueError, match="init must be shaped"):
        value_iteration(mdp, init=torch.zeros(3, 2, dtype=F64))
    with pytest.raises(ValueError, match="policy must be"):
        discounted_return_bound(mdp, torch.zeros(3))


def _td0_on_appendix_a6(lower_bounded: bool, gamma: float, episodes: int = 4000) -> tuple[float, float]:
    """Tabular TD(0) on the MDP of Appendix A.6, optionally with lb-DR's bounded target.

    S0 -> S1 with reward 0, then S1 -> terminal with reward +2 or -2 (1/2 each). The target
    for each visited state is ``y = r + gamma * v(next)``, or ``max(G, y)`` with ``G`` the
    sampled episode's discounted return from that state. Step size 1/(visits), i.e. each
    value is the running mean of its targets. Returns (v(S0), v(S1)).
    """
    g = torch.Generator().manual_seed(0)
    final_rewards = torch.where(torch.rand(episodes, generator=g, dtype=F64) < 0.5, 2.0, -2.0)
    v0 = v1 = 0.0
    for n, r1 in enumerate(final_rewards.tolist(), start=1):
        y0, g0 = gamma * v1, gamma * r1
        y1, g1 = r1, r1  # S1's successor is terminal, with value 0
        if lower_bounded:
            y0, y1 = max(g0, y0), max(g1, y1)
        v0 += (y0 - v0) / n
        v1 += (y1 - v1) / n
    return v0, v1


def test_appendix_a6_empirical_return_overestimates_in_a_stochastic_mdp() -> None:
    gamma = 0.9
    transitions = torch.zeros(3, 1, 3, dtype=F64)
    transitions[0, 0, 1] = transitions[1, 0, 2] = transitions[2, 0, 2] = 1.0
    rewards = torch.zeros(3, 1, dtype=F64)  # r(S1) = (+2 - 2) / 2 = 0 in expectation
    mdp = FiniteMDP(transitions, rewards, gamma, terminal=torch.tensor([False, False, True]))
    torch.testing.assert_close(optimal_values(mdp), torch.zeros(3, dtype=F64))
    # A lucky episode's return from S0, 2 * gamma, is not a lower bound of v*(S0) = 0.
    with pytest.raises(ValueError, match="not a lower bound"):
        value_iteration(mdp, torch.tensor([2 * gamma, -2.0, 0.0], dtype=F64))

    v0, v1 = _td0_on_appendix_a6(lower_bounded=True, gamma=gamma)
    assert v0 == pytest.approx(gamma, abs=0.1)  # over-estimated by gamma
    assert v1 == pytest.approx(0.0, abs=0.1)  # target and bound come from the same reward
    v0, v1 = _td0_on_appendix_a6(lower_bounded=False, gamma=gamma)
    assert v0 == pytest.approx(0.0, abs=0.1)
    assert v1 == pytest.approx(0.0, abs=0.1)


def test_demo_prints_a_table_with_the_chain_speedup(capsys: pytest.CaptureFixture[str]) -> None:
    main(["--length", "20", "--gamma", "0.9", "--tol", "1e-4"])
    out = capsys.readouterr().out
    assert "V sweeps" in out and "Q sweeps" in out
    chain_rows = [line.split() for line in out.splitlines() if line.startswith("chain(20)")]
    (*_, plain_v, plain_q), (*_, bounded_v, bounded_q) = chain_rows
    assert int(plain_v) == 19 and int(bounded_v) < int(plain_v) and int(bounded_q) < int(plain_q)
    assert out.count("random(") == 6
