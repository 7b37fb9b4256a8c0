"""Value target lower bounding on finite MDPs (Algorithm 1 and Theorem 1 of the paper).

Value iteration repeats the Bellman backup ``v <- B(v)``, with
``B(v)(s) = max_a r(s, a) + gamma * sum_s' p(s'|s, a) v(s')``. Value target lower bounding
replaces it with ``v <- max(f, B(v))``, where ``f`` is any lower bound of the optimal value
``v*``: for example the value of some policy, which in a deterministic MDP is the discounted
return lb-DR reads from experience. Theorem 1 says the lower-bounded iteration converges to
the same ``v*``. Its proof (Appendix A.1) shows that a bounded sweep leaves every state at
least as close to ``v*`` as a plain sweep from the same values, so the error still shrinks
by ``gamma`` per sweep, and a tight bound can cut the number of sweeps a lot (see
:func:`main`).

Whole runs do not always compare that way, though. A bounded run never needs more sweeps
than a plain one from the same start when the start is below ``v*`` (as the default start 0
is when rewards are non-negative), when it is above ``v*`` (the bound then never binds), or
when the MDP is deterministic. From a start on both sides of ``v*`` in a stochastic MDP,
raising an underestimate can undo its cancellation with an overestimate in an expectation,
and the bounded run can need an extra sweep (``tests/test_tabular.py`` has a six-state
example).

Everything here is vectorised with torch in float64. Each sweep is synchronous (Jacobi): it
backs up every state from the previous sweep's values, which is the operator the theorem is
about. (Algorithm 1 as printed updates states in place, one after another.)
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Callable

import torch

__all__ = [
    "FiniteMDP",
    "IterationResult",
    "chain_mdp",
    "discounted_return_bound",
    "main",
    "optimal_q_values",
    "optimal_values",
    "q_iteration",
    "random_mdp",
    "value_iteration",
]

_DTYPE = torch.float64
#: How far a lower bound may exceed ``v*`` before it is rejected: room for rounding in ``v*``.
_BOUND_SLACK = 1e-9


@dataclass
class FiniteMDP:
    """A finite MDP given by its expected rewards and transition probabilities.

    Attributes:
        transitions: ``p(s'|s, a)``, shaped ``[S, A, S]``; each ``[s, a]`` row sums to 1.
        rewards: expected immediate reward ``r(s, a)``, shaped ``[S, A]``.
        gamma: discount factor in ``[0, 1)``, so that the Bellman backup is a contraction.
        terminal: optional bool mask ``[S]`` of absorbing terminal states. Their value is fixed
            to 0, so their rewards and transitions are ignored. ``None`` becomes all ``False``.

    Tensors are converted to float64 (``terminal`` to bool); bad input raises ``ValueError``.
    """

    transitions: torch.Tensor
    rewards: torch.Tensor
    gamma: float
    terminal: torch.Tensor | None = None

    def __post_init__(self) -> None:
        self.transitions = torch.as_tensor(self.transitions, dtype=_DTYPE)
        self.rewards = torch.as_tensor(self.rewards, dtype=_DTYPE)
        if self.transitions.dim() != 3 or self.transitions.shape[0] != self.transitions.shape[2]:
            raise ValueError(f"transitions must be shaped [S, A, S], got {tuple(self.transitions.shape)}")
        num_states, num_actions, _ = self.transitions.shape
        if num_states == 0 or num_actions == 0:
            raise ValueError("an MDP needs at least one state and one action")
        if self.rewards.shape != (num_states, num_actions):
            raise ValueError(
                f"rewards must be shaped [S, A] = [{num_states}, {num_actions}], got {tuple(self.rewards.shape)}"
            )
        if not torch.isfinite(self.rewards).all():
            raise ValueError("rewards must be finite")
        if not (self.transitions >= 0).all():
            raise ValueError("transition probabilities must be non-negative")
        row_sums = self.transitions.sum(-1)
        if not torch.allclose(row_sums, torch.ones_like(row_sums), rtol=0.0, atol=1e-9):
            worst = (row_sums - 1).abs().argmax()
            s, a = divmod(worst.item(), num_actions)
            raise ValueError(
                f"transition probabilities p(.|s, a) must sum to 1; for s={s}, a={a} "
                f"they sum to {row_sums[s, a].item():.12g}"
            )
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {self.gamma}")
        if self.terminal is None:
            self.terminal = torch.zeros(num_states, dtype=torch.bool)
        self.terminal = torch.as_tensor(self.terminal)
        if self.terminal.dtype != torch.bool or self.terminal.shape != (num_states,):
            raise ValueError(
                f"terminal must be a bool tensor shaped [S] = [{num_states}], "
                f"got {self.terminal.dtype} {tuple(self.terminal.shape)}"
            )

    @property
    def num_states(self) -> int:
        return self.transitions.shape[0]

    @property
    def num_actions(self) -> int:
        return self.transitions.shape[1]


@dataclass
class IterationResult:
    """Outcome of :func:`value_iteration` or :func:`q_iteration`.

    Attributes:
        values: the final values, ``[S]`` (state values) or ``[S, A]`` (action values).
        sweeps: how many sweeps were run: the first sweep after which the values were within
            ``tol`` of the optimum, or ``max_sweeps`` if they never were.
        converged: whether the values got within ``tol`` of the optimum.
    """

    values: torch.Tensor
    sweeps: int
    converged: bool


def random_mdp(
    num_states: int,
    num_actions: int,
    gamma: float,
    *,
    generator: torch.Generator | None = None,
    sparse_reward: bool = False,
) -> FiniteMDP:
    """A random dense MDP, for testing that results hold beyond hand-made examples.

    Each ``p(.|s, a)`` is drawn from a flat Dirichlet distribution and each ``r(s, a)`` from a
    standard normal. With ``sparse_reward`` a single random ``(s, a)`` pays 1 and all others 0.
    """
    if num_states < 1 or num_actions < 1:
        raise ValueError("an MDP needs at least one state and one action")
    shape = (num_states, num_actions)
    weights = torch.empty(*shape, num_states, dtype=_DTYPE).exponential_(generator=generator)
    transitions = weights / weights.sum(-1, keepdim=True)
    if sparse_reward:
        rewards = torch.zeros(shape, dtype=_DTYPE)
        rewards.view(-1)[torch.randint(num_states * num_actions, (1,), generator=generator)] = 1.0
    else:
        rewards = torch.randn(shape, generator=generator, dtype=_DTYPE)
    return FiniteMDP(transitions, rewards, gamma)


def chain_mdp(length: int, gamma: float = 0.99) -> FiniteMDP:
    """A deterministic chain of ``length`` states: long horizon, sparse reward.

    Action 0 moves left (staying put at state 0), action 1 moves right. Stepping into the
    right end, state ``length - 1``, pays 1 and ends the episode; every other step pays 0. So
    ``v*(s) = gamma ** (length - 2 - s)`` and plain value iteration from 0 needs ``length - 1``
    sweeps to carry the reward back to state 0.
    """
    if length < 2:
        raise ValueError(f"a chain needs at least 2 states, got length={length}")
    states = torch.arange(length)
    transitions = torch.zeros(length, 2, length, dtype=_DTYPE)
    transitions[states, 0, (states - 1).clamp(min=0)] = 1.0
    transitions[states, 1, (states + 1).clamp(max=length - 1)] = 1.0
    rewards = torch.zeros(length, 2, dtype=_DTYPE)
    rewards[length - 2, 1] = 1.0
    terminal = states == length - 1
    return FiniteMDP(transitions, rewards, gamma, terminal)


def _lookahead(mdp: FiniteMDP) -> Callable[[torch.Tensor], torch.Tensor]:
    """The map ``v -> r(s, a) + gamma * sum_s' p(s'|s, a) v(s')``, shaped ``[S, A]``.

    It is 0 in terminal states. Precomputed as one matrix-vector product, since sweeps
    call it thousands of times.
    """
    live = (~mdp.terminal).to(_DTYPE)[:, None]
    rewards = (mdp.rewards * live).reshape(-1)
    transitions = (mdp.gamma * mdp.transitions * live[..., None]).reshape(-1, mdp.num_states)
    shape = mdp.rewards.shape
    return lambda values: torch.addmv(rewards, transitions, values).view(shape)


def optimal_values(mdp: FiniteMDP, tol: float = 1e-12) -> torch.Tensor:
    """``v*`` by plain value iteration from 0, to within ``tol`` in the sup norm.

    Stops once ``gamma / (1 - gamma) * ||v_{n+1} - v_n||_inf < tol``, which bounds the distance
    to ``v*`` by contraction, and at the latest after the ``n`` sweeps that contraction from 0
    guarantees are enough (``gamma**n * ||v*||_inf < tol``), so float64 rounding that keeps
    successive sweeps from agreeing to ``tol`` cannot stall it.
    """
    v_star_norm = mdp.rewards.abs().max().item() / (1.0 - mdp.gamma)  # an upper bound
    if v_star_norm < tol:
        sweeps = 0
    elif mdp.gamma == 0.0:
        sweeps = 1
    else:
        sweeps = math.ceil(math.log(tol / v_star_norm) / math.log(mdp.gamma)) + 1
    factor = mdp.gamma / (1.0 - mdp.gamma)
    lookahead = _lookahead(mdp)
    values = torch.zeros(mdp.num_states, dtype=_DTYPE)
    for _ in range(sweeps):
        new = lookahead(values).amax(-1)
        done = factor * (new - values).abs().amax().item() < tol
        values = new
        if done:
            break
    return values


def optimal_q_values(mdp: FiniteMDP, tol: float = 1e-12) -> torch.Tensor:
    """``Q*(s, a) = r(s, a) + gamma * sum_s' p(s'|s, a) v*(s')``, shaped ``[S, A]``."""
    return _lookahead(mdp)(optimal_values(mdp, tol))


def discounted_return_bound(mdp: FiniteMDP, policy: torch.Tensor) -> torch.Tensor:
    """The value ``v_pi`` of a deterministic policy: a valid lower bound of ``v*``.

    ``policy`` holds one action index per state, shaped ``[S]``. No policy beats the optimal
    one, so ``v_pi <= v*``. In a deterministic MDP ``v_pi(s)`` is exactly the discounted
    return lb-DR observes after following ``pi`` from ``s``. Solved exactly as the linear
    system ``(I - gamma P_pi) v = r_pi``, with ``v = 0`` in terminal states.
    """
    policy = torch.as_tensor(policy)
    if policy.shape != (mdp.num_states,) or policy.dtype.is_floating_point:
        raise ValueError(
            f"policy must be an integer tensor shaped [S] = [{mdp.num_states}], "
            f"got {policy.dtype} {tuple(policy.shape)}"
        )
    if ((policy < 0) | (policy >= mdp.num_actions)).any():
        raise ValueError(f"policy actions must be in [0, {mdp.num_actions})")
    states = torch.arange(mdp.num_states)
    live = (~mdp.terminal).to(_DTYPE)
    p_pi = mdp.transitions[states, policy] * live[:, None]
    r_pi = mdp.rewards[states, policy] * live
    system = torch.eye(mdp.num_states, dtype=_DTYPE) - mdp.gamma * p_pi
    return torch.linalg.solve(system, r_pi)


def _check_like(name: str, tensor: torch.Tensor | None, shape: torch.Size) -> torch.Tensor | None:
    """``tensor`` as float64, after checking that it has ``shape`` and no NaN."""
    if tensor is None:
        return None
    tensor = torch.as_tensor(tensor, dtype=_DTYPE)
    if tensor.shape != shape:
        raise ValueError(f"{name} must be shaped {list(shape)}, got {list(tensor.shape)}")
    if tensor.isnan().any():
        raise ValueError(f"{name} must not contain NaN")
    return tensor


def _iterate(
    backup: Callable[[torch.Tensor], torch.Tensor],
    reference: torch.Tensor,
    lower_bound: torch.Tensor | None,
    init: torch.Tensor | None,
    tol: float,
    max_sweeps: int,
) -> IterationResult:
    """Sweep ``x <- max(f, backup(x))`` until ``||x - reference||_inf < tol``."""
    lower_bound = _check_like("lower_bound", lower_bound, reference.shape)
    if lower_bound is not None:
        excess = lower_bound - reference
        worst = excess.argmax()
        if excess.view(-1)[worst] > _BOUND_SLACK:
            where = tuple(i.item() for i in torch.unravel_index(worst, reference.shape))
            raise ValueError(
                f"lower_bound is not a lower bound of the optimal values: it exceeds them by "
                f"{excess.view(-1)[worst].item():.6g} at index {where}. Theorem 1 assumes "
                f"f <= v* everywhere; without that the iteration converges to a wrong value."
            )
    values = _check_like("init", init, reference.shape)
    values = torch.zeros_like(reference) if values is None else values
    sweeps = 0
    while (values - reference).abs().amax().item() >= tol:
        if sweeps == max_sweeps:
            return IterationResult(values, sweeps, converged=False)
        values = backup(values)
        if lower_bound is not None:
            values = torch.maximum(values, lower_bound)
        sweeps += 1
    return IterationResult(values, sweeps, converged=True)


def value_iteration(
    mdp: FiniteMDP,
    lower_bound: torch.Tensor | None = None,
    *,
    tol: float = 1e-6,
    max_sweeps: int = 100_000,
    init: torch.Tensor | None = None,
    reference: torch.Tensor | None = None,
) -> IterationResult:
    """Algorithm 1: value iteration ``v <- max(f, B(v))``, or plain ``v <- B(v)`` without ``f``.

    Sweeps until ``||v - v*||_inf < tol``, with ``v* = reference`` if given, else
    :func:`optimal_values`. We measure the distance to ``v*`` rather than stop when a sweep
    changes little (Algorithm 1's ``Delta < theta``) because, as Section 2.2 notes, that rule
    no longer works with a bound: ``max(f, B(.))`` is not known to be a contraction, so a
    small change does not bound the distance to ``v*``. Counting sweeps to the same distance
    also makes runs with and without a bound comparable. With a valid ``f`` the run converges
    to ``v*`` (Theorem 1); when it needs no more sweeps than plain iteration is said in the
    module docstring.

    Args:
        lower_bound: ``f``, shaped ``[S]``; must not exceed ``v*`` (by more than 1e-9,
            rounding), else ``ValueError``. ``-inf`` entries mean "no bound" for that state.
        tol: distance to ``v*`` to reach.
        max_sweeps: give up after this many sweeps (then ``converged`` is False).
        init: starting values ``[S]``; zeros by default, as in Algorithm 1.
        reference: ``v*`` if already known, to save recomputing it.
    """
    reference = optimal_values(mdp) if reference is None else reference
    reference = _check_like("reference", reference, torch.Size([mdp.num_states]))
    lookahead = _lookahead(mdp)
    return _iterate(lambda v: lookahead(v).amax(-1), reference, lower_bound, init, tol, max_sweeps)


def q_iteration(
    mdp: FiniteMDP,
    lower_bound: torch.Tensor | None = None,
    *,
    tol: float = 1e-6,
    max_sweeps: int = 100_000,
    init: torch.Tensor | None = None,
    reference: torch.Tensor | None = None,
) -> IterationResult:
    """Algorithm 1 on action values: ``q(s, a) <- max(f(s, a), r + gamma * E[max_a' q(s', a')])``.

    This is the form deep RL uses (equation 5): the bound acts on the target, not on ``q``.
    Same arguments and stopping rule as :func:`value_iteration`, with ``f``, ``init`` and
    ``reference`` (``Q*``, default :func:`optimal_q_values`) shaped ``[S, A]``.
    """
    reference = optimal_q_values(mdp) if reference is None else reference
    reference = _check_like("reference", reference, torch.Size([mdp.num_states, mdp.num_actions]))
    lookahead = _lookahead(mdp)
    return _iterate(lambda q: lookahead(q.amax(-1)), reference, lower_bound, init, tol, max_sweeps)


def _demo_rows(length: int, gamma: float, tol: float) -> tuple[list[tuple[str, str, int, int]], str]:
    """(MDP, bound, V sweeps, Q sweeps) rows for the demo table, and a legend for it."""
    cases = []
    chain = chain_mdp(length, gamma)
    start = length // 4
    # Optimal from `start` on (go right); hopeless before it (go left, never reach the goal).
    partial = (torch.arange(length) >= start).long()
    cases.append((f"chain({length})", chain, f"return of 'right from state {start}'", partial))
    for seed, sparse in [(0, False), (1, False), (2, True)]:
        generator = torch.Generator().manual_seed(seed)
        mdp = random_mdp(20, 3, gamma, generator=generator, sparse_reward=sparse)
        policy = torch.randint(3, (20,), generator=generator)
        name = f"random(20x3, seed {seed}{', sparse' if sparse else ''})"
        cases.append((name, mdp, "return of a random policy", policy))

    rows = []
    for name, mdp, bound_name, policy in cases:
        v_star = optimal_values(mdp)
        lookahead = _lookahead(mdp)
        q_star = lookahead(v_star)
        v_bound = discounted_return_bound(mdp, policy)
        for label, v_f, q_f in [("none", None, None), (bound_name, v_bound, lookahead(v_bound))]:
            v = value_iteration(mdp, v_f, tol=tol, reference=v_star)
            q = q_iteration(mdp, q_f, tol=tol, reference=q_star)
            rows.append((name, label, v.sweeps, q.sweeps))
    legend = (
        f"'right from state {start}': go right from state {start} on, left before it (there\n"
        f"it never reaches the goal). Q bounds are r + gamma * P f for the V bound f."
    )
    return rows, legend


def main(argv: list[str] | None = None) -> None:
    """Print sweeps to reach ``tol`` with and without a lower bound on a few MDPs."""
    parser = argparse.ArgumentParser(description="Sweeps to v* with and without a lower bound.")
    parser.add_argument("--length", type=int, default=50, help="chain length (default 50)")
    parser.add_argument("--gamma", type=float, default=0.99, help="discount (default 0.99)")
    parser.add_argument("--tol", type=float, default=1e-6, help="distance to v* (default 1e-6)")
    args = parser.parse_args(argv)

    rows, legend = _demo_rows(args.length, args.gamma, args.tol)
    header = ("MDP", "lower bound f", "V sweeps", "Q sweeps")
    widths = [max(len(str(row[i])) for row in [header, *rows]) for i in range(4)]
    print(f"Sweeps until ||v - v*||_inf < {args.tol:g}, gamma = {args.gamma:g}")
    for row in [header, *rows]:
        print(f"{row[0]:<{widths[0]}}  {row[1]:<{widths[1]}}  {row[2]:>{widths[2]}}  {row[3]:>{widths[3]}}")
    print(legend)


if __name__ == "__main__":
    main()
