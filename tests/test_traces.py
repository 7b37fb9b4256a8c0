"""Retrace targets and optimality-tightening bounds: hand computations, and step-by-step loops as references."""

import math

import pytest
import torch

from torchrl_lb.objectives.traces import as_slices, continues, retrace_targets, tightening_bounds

INF = math.inf


def t(*rows, dtype=torch.float32):
    return torch.tensor(rows, dtype=dtype)


def test_retrace_by_hand():
    # y = [1, 2, 3], Q'(s, a) = [0.5, 1, 1.5], c = [., 0.5, 0.8], gamma 0.9, one slice of 3
    y, q, c = t([1.0, 2.0, 3.0]), t([0.5, 1.0, 1.5]), t([0.3, 0.5, 0.8])
    done = t([False, False, True], dtype=torch.bool)
    out = retrace_targets(y, q, c, torch.tensor(0.9), done)
    q2 = 3.0
    q1 = 2.0 + 0.9 * 0.8 * (q2 - 1.5)  # 3.08
    q0 = 1.0 + 0.9 * 0.5 * (q1 - 1.0)  # 1.936
    torch.testing.assert_close(out, t([q0, q1, q2]))
    # an episode end after row 0 cuts row 0's trace
    out = retrace_targets(y, q, c, torch.tensor(0.9), t([True, False, True], dtype=torch.bool))
    torch.testing.assert_close(out, t([1.0, q1, q2]))
    # zero traces give back the one-step targets
    torch.testing.assert_close(retrace_targets(y, q, torch.zeros_like(c), torch.tensor(0.9), done), y)


def retrace_loop(y, q, c, gamma, done):
    out = y.clone()
    for t_ in reversed(range(y.shape[-1] - 1)):
        cont = (~done[:, t_]).float()
        out[:, t_] = y[:, t_] + gamma[:, t_] * c[:, t_ + 1] * cont * (out[:, t_ + 1] - q[:, t_ + 1])
    return out


@pytest.mark.parametrize("seed", range(5))
def test_retrace_matches_the_recursion(seed):
    g = torch.Generator().manual_seed(seed)
    b, n = 7, 6
    y, q = torch.randn(b, n, generator=g), torch.randn(b, n, generator=g)
    c = torch.rand(b, n, generator=g)
    gamma = 0.9 ** torch.randint(1, 4, (b, n), generator=g).float()  # n-step discounts per row
    done = torch.rand(b, n, generator=g) < 0.2
    done[:, -1] = True
    torch.testing.assert_close(retrace_targets(y, q, c, gamma, done), retrace_loop(y, q, c, gamma, done))


def test_tightening_by_hand():
    # gamma 0.5, n = 2, rewards [1, 2, 3], V'(s_{t+1}) = [4, 6, 8], Q'(s_t, a_t) = [10, 5, 2]
    r, v, q = t([1.0, 2.0, 3.0]), t([4.0, 6.0, 8.0]), t([10.0, 5.0, 2.0])
    no = t([False, False, False], dtype=torch.bool)
    done = t([False, False, True], dtype=torch.bool)
    # K = 2: the 2- and 3-step returns. Row 0: max(1 + .5*2 + .25*6, 1 + .5*2 + .25*3 + .125*8) = max(3.5, 3.75);
    # row 1: 2 + .5*3 + .25*8 = 5.5; row 2: no 2-step return in the slice
    lower, upper = tightening_bounds(r, v, q, no, done, 0.5, 2)
    torch.testing.assert_close(lower, t([3.75, 5.5, -INF]))
    # row 2, two steps back from row 0: (10 - 1 - .5*2) / .25 = 32 (the one-step (5 - 2) / .5 = 6 is not used)
    torch.testing.assert_close(upper, t([INF, INF, 32.0]))
    # K = 1: the 2-step returns only
    lower, upper = tightening_bounds(r, v, q, no, done, 0.5, 1)
    torch.testing.assert_close(lower, t([3.5, 5.5, -INF]))
    torch.testing.assert_close(upper, t([INF, INF, 32.0]))


def test_tightening_stops_at_termination_and_episode_ends():
    r, v, q = t([1.0, 2.0, 3.0]), t([4.0, 6.0, 8.0]), t([10.0, 5.0, 2.0])
    terminated = t([False, True, False], dtype=torch.bool)
    done = t([False, True, True], dtype=torch.bool)  # row 2 starts a new episode
    lower, upper = tightening_bounds(r, v, q, terminated, done, 0.5, 2)
    # row 0: 1 + .5*2 + 0 = 2 (no bootstrap after the termination); rows 1 and 2 have no second step
    torch.testing.assert_close(lower, t([2.0, -INF, -INF]))
    torch.testing.assert_close(upper, t([INF, INF, INF]))  # nothing two steps back within an episode


def tightening_loop(r, v, q, term, done, gamma, n):
    b, steps = r.shape
    lower = torch.full((b, steps), -INF)
    upper = torch.full((b, steps), INF)
    for i in range(b):
        for s in range(steps):
            ret = 0.0
            for m in range(1, n + 2):  # look ahead: rows s .. s+m-1; bounds from m = 2 .. K + 1
                j = s + m - 1
                if j >= steps or (m > 1 and done[i, j - 1]):
                    break
                ret += gamma ** (m - 1) * float(r[i, j])
                boot = 0.0 if term[i, j] else float(v[i, j])
                if m >= 2:
                    lower[i, s] = max(lower[i, s], ret + gamma**m * boot)
            for m in range(2, n + 2):  # look back: row k = s - m bounds row s
                k = s - m
                if k < 0 or bool(done[i, k:s].any()):
                    break
                partial = sum(gamma ** (x - k) * float(r[i, x]) for x in range(k, s))
                upper[i, s] = min(upper[i, s], (float(q[i, k]) - partial) / gamma**m)
    return lower, upper


@pytest.mark.parametrize("seed", range(5))
def test_tightening_matches_loops(seed):
    g = torch.Generator().manual_seed(seed)
    b, steps, n, gamma = 5, 9, 4, 0.8
    r, v, q = (torch.randn(b, steps, generator=g) for _ in range(3))
    done = torch.rand(b, steps, generator=g) < 0.15
    term = done & (torch.rand(b, steps, generator=g) < 0.5)
    done[:, -1] = True
    lower, upper = tightening_bounds(r, v, q, term, done, gamma, n)
    ref_lower, ref_upper = tightening_loop(r, v, q, term, done, gamma, n)
    torch.testing.assert_close(lower, ref_lower)
    torch.testing.assert_close(upper, ref_upper)


def test_continues_and_slices():
    done = torch.tensor([[False, True, False, True]])
    run = continues(done)[0]
    assert run[0].tolist() == [True, True, False, False]  # row 0 runs to row 1, which is done
    assert run[2].tolist() == [False, False, True, True]
    assert as_slices(torch.arange(6.0).view(6, 1), 3).shape == (2, 3)
    with pytest.raises(ValueError, match="whole slices"):
        as_slices(torch.arange(7.0), 3)
