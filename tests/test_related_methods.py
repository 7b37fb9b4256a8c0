"""The related methods (issue 8) in the trainer's buffers and losses, against hand and reference computations.

Real CartPole data from two envs per batch, with terminations and truncations (30-step limit) and episodes
split across batches, goes through the buffers exactly as the training loop writes it.
"""

import math

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import RandomPolicy
from torchrl.modules import ProbabilisticActor
from trainer_configs import config, install_method, replay_buffer
from transitions import transitions

from torchrl_lb import LOWER_BOUND_KEY
from torchrl_lb.objectives.retrace import BEHAVIOUR_LOG_PROB_KEY, RetraceEstimator
from torchrl_lb.objectives.tightening import OptimalityTighteningEstimator, value_bound_penalty
from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.envs import env_factory
from torchrl_lb.trainer.methods.related import recording_actor, target_log_prob
from torchrl_lb.trainer.validation import check_config
from torchrl_lb.transforms import N_STEP_TERMINATED_KEY

GAMMA = 0.9
CARTPOLE = ("env=cartpole", "env.max_episode_steps=30", f"algo.gamma={GAMMA}")


def collect(cfg, batches: int = 12, num_envs: int = 2, frames_per_batch: int = 40):
    """Writes ``batches`` collector batches into the method's buffer as the loop does; returns the buffer and
    the raw rows per (trajectory id, step)."""
    make = env_factory(cfg.env, num_envs)
    collector = Collector(
        make,
        RandomPolicy(make().action_spec),
        frames_per_batch=frames_per_batch,
        total_frames=batches * frames_per_batch,
    )
    collector.set_seed(0)
    rb, raw = replay_buffer(cfg), {}
    for data in collector:
        for row in data.reshape(-1).unbind(0):
            raw[int(row["collector", "traj_ids"]), int(row["step_count"])] = row
        rb.extend(data if cfg.method.name.startswith("nstep") else data.reshape(-1))
    collector.shutdown()
    return rb, raw


def expected_n_step(raw, traj: int, step: int, n: int):
    """Reference: (discounted n-step reward, steps k, next observation, is it terminal) of a row."""
    reward, k = 0.0, 0
    while True:
        row = raw[traj, step + k]
        reward += GAMMA**k * float(row["next", "reward"])
        k += 1
        if k == n or bool(row["next", "done"]):
            return reward, k, row["next", "observation"], bool(row["next", "terminated"])


@pytest.mark.parametrize("method", ["nstep", "nstep_lb_dr"])
def test_n_step_rows_and_target(method):
    n = 3
    cfg = config(*CARTPOLE, f"method={method}", f"method.n_steps={n}")
    rb, raw = collect(cfg)
    stored = rb[:]
    assert len(stored) == len(raw) - 2 * n  # MultiStep holds back the last n rows of each env
    terminal_before = 0
    for row in stored.unbind(0):
        traj, step = int(row["collector", "traj_ids"]), int(row["step_count"])
        reward, k, next_obs, terminal = expected_n_step(raw, traj, step, n)
        assert float(row["next", "reward"]) == pytest.approx(reward, abs=1e-5)
        assert int(row["steps_to_next_obs"]) == k
        assert torch.equal(row["next", "observation"], next_obs)
        assert bool(row["next", N_STEP_TERMINATED_KEY]) == terminal
        assert bool(row["next", "terminated"]) == bool(raw[traj, step]["next", "terminated"])  # own flag kept
        terminal_before += terminal and not bool(row["next", "terminated"])
    assert terminal_before > 10  # rows before a termination: TorchRL's own flag would bootstrap them

    # The loss's target: r^(k) + gamma^k (1 - terminal) V'(s_{t+k}), with V' = 1 here
    env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, env)
    install_method(cfg, algo, rb)
    target = algo.loss.value_estimator.value_estimate(stored.clone(), next_value=torch.ones(len(stored), 1))
    k = stored["steps_to_next_obs"].view(-1, 1).float()
    td = stored["next", "reward"] + GAMMA**k * (~stored["next", N_STEP_TERMINATED_KEY]).float()
    if method == "nstep_lb_dr":  # the one-step return-to-go bounds the n-step target
        bound = stored[LOWER_BOUND_KEY]
        assert torch.isfinite(bound).sum() > 50
        td = torch.maximum(td, bound)
    torch.testing.assert_close(target, td)


@pytest.mark.parametrize(
    "method,slice_len,frames_per_batch",
    [
        ("td_lambda", 3, 40),
        ("retrace", 3, 40),
        ("opt_tight", 11, 40),
        # 2 envs in 4-step batches: every slice spans the chunks a trajectory is written in (atari_sac_paper: 8 steps)
        ("td_lambda", 6, 8),
        ("retrace", 6, 8),
        ("opt_tight", 11, 8),
    ],
)
def test_sub_trajectories_are_consecutive_steps_of_one_episode(method, slice_len, frames_per_batch):
    cfg = config(*CARTPOLE, f"method={method}", "algo.batch_size=60", f"method.slice_len={slice_len}")
    rb, raw = collect(cfg, batches=480 // frames_per_batch, frames_per_batch=frames_per_batch)
    for _ in range(20):
        batch = rb.sample()
        assert batch.numel() == (60 // slice_len) * slice_len
        slices = batch.view(-1, slice_len)
        traj, step = slices["collector", "traj_ids"], slices["step_count"].squeeze(-1)
        assert (traj == traj[:, :1]).all()
        assert (step == step[:, :1] + torch.arange(slice_len)).all()
        done = slices["next", "done"].squeeze(-1)
        assert done[:, -1].all() and slices["next", "truncated"].squeeze(-1)[:, -1].all()
        assert not done[:, :-1].any()  # strict slices never run past an episode end
        for b in range(slices.shape[0]):  # the rows are the stored ones
            for t in range(slice_len):
                ref = raw[int(traj[b, t]), int(step[b, t])]
                assert torch.equal(slices[b, t]["observation"], ref["observation"])
                assert bool(slices[b, t]["next", "terminated"]) == bool(ref["next", "terminated"])
                assert bool(slices[b, t]["next", "truncated"]) == (t == slice_len - 1)


def behaviour_policy(algo):
    """The collecting policy that Retrace installs: a stochastic actor also records log mu of its actions."""
    policy = algo.exploration_policy
    return recording_actor(policy) if isinstance(policy, ProbabilisticActor) else policy


def lambda_return(reward, next_value, terminated, gamma, lmbda):
    """Reference TD(lambda) of one slice, step by step; the last row is its one-step target."""
    out = [0.0] * len(reward)
    for t in reversed(range(len(reward))):
        boot = 0.0 if terminated[t] else next_value[t]
        if t == len(reward) - 1 or terminated[t]:
            out[t] = reward[t] + gamma * boot
        else:
            out[t] = reward[t] + gamma * ((1 - lmbda) * boot + lmbda * out[t + 1])
    return out


def test_td_lambda_target_on_sampled_slices():
    cfg = config(*CARTPOLE, "method=td_lambda", "algo.batch_size=60", "method.lmbda=0.8")
    rb, _ = collect(cfg)
    env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, env)
    install_method(cfg, algo, rb)
    batch = rb.sample()
    next_value = torch.randn(batch.numel(), 1)
    target = algo.loss.value_estimator.value_estimate(batch.clone(), next_value=next_value).view(-1, 3)
    reward = batch["next", "reward"].view(-1, 3)
    terminated = batch["next", "terminated"].view(-1, 3)
    for b in range(reward.shape[0]):
        ref = lambda_return(reward[b].tolist(), next_value.view(-1, 3)[b].tolist(), terminated[b].tolist(), GAMMA, 0.8)
        torch.testing.assert_close(target[b], torch.tensor(ref))


def test_torchrl_td_lambda_runs_on_past_a_termination_without_done():
    """Why td_lambda refuses env.terminated_key: TorchRL's TD(lambda) lets row 1's return continue past its
    termination when done is not set (expected r = 1 there)."""
    from torchrl.objectives.value.functional import vec_td_lambda_return_estimate

    reward, next_value = torch.ones(4, 1), torch.full((4, 1), 10.0)
    done = torch.tensor([False, False, False, True]).view(4, 1)
    terminated = torch.tensor([False, True, False, False]).view(4, 1)
    out = vec_td_lambda_return_estimate(0.9, 0.5, next_value, reward, done, terminated, time_dim=0)
    assert float(out[1]) != 1.0  # if TorchRL changes this, the refusal in check_method can go


def crafted_slices():
    """Two slices of three rows: rewards, flags, Q'(s, a), log pi and log mu by hand."""
    return transitions(
        [False, False, False, False, False, True],
        [1.0, 2.0, 3.0, 1.0, 1.0, 1.0],
        done=[False, False, True, False, False, True],
        entries={
            "q_taken": torch.tensor([0.5, 1.0, 1.5, 2.0, 2.0, 2.0]),
            "log_pi": torch.tensor([0.0, math.log(0.25), math.log(0.8), 0.0, -math.inf, 0.0]),
            BEHAVIOUR_LOG_PROB_KEY: torch.tensor([0.0, math.log(0.5), math.log(0.4), 0.0, 0.0, 0.0]),
        },
    )


def test_retrace_estimator_by_hand():
    est = RetraceEstimator(
        gamma=0.5,
        value_network=None,
        lmbda=0.9,
        slice_len=3,
        taken_value=lambda td: td["q_taken"],
        log_prob=lambda td: td["log_pi"],
    )
    data = crafted_slices()
    out = est.value_estimate(data, next_value=torch.full((6, 1), 2.0)).squeeze(-1)
    y = [2.0, 3.0, 4.0, 2.0, 2.0, 1.0]  # r + 0.5 * 2, the last row terminal
    c = [0.9, 0.9 * 0.5, 0.9 * 1.0, 0.9, 0.0, 0.9]  # lambda min(1, pi / mu): 0.25/0.5, min(1, 0.8/0.4), pi = 0
    q2 = y[2]
    q1 = y[1] + 0.5 * c[2] * (q2 - 1.5)
    q0 = y[0] + 0.5 * c[1] * (q1 - 1.0)
    q5 = y[5]
    q4 = y[4] + 0.5 * c[5] * (q5 - 2.0)
    q3 = y[3] + 0.5 * c[4] * (q4 - 2.0)  # c = 0: the trace is cut
    torch.testing.assert_close(out, torch.tensor([q0, q1, q2, q3, q4, q5]))
    assert q3 == y[3]
    # no stored mu: tree-backup traces lambda * pi
    del data[BEHAVIOUR_LOG_PROB_KEY]
    assert est.traces(data).tolist() == pytest.approx([0.9, 0.9 * 0.25, 0.9 * 0.8, 0.9, 0.0, 0.9])


def test_optimality_tightening_estimator_and_penalty_by_hand():
    est = OptimalityTighteningEstimator(
        gamma=0.5, value_network=None, n_steps=2, slice_len=3, taken_value=lambda td: td["q_taken"]
    )
    data = crafted_slices()
    next_value = torch.tensor([4.0, 6.0, 8.0, 1.0, 1.0, 1.0]).view(6, 1)
    target = est.value_estimate(data, next_value=next_value).squeeze(-1)
    torch.testing.assert_close(target, torch.tensor([3.0, 5.0, 7.0, 1.5, 1.5, 1.0]))  # the TD(0) target, unchanged
    lower, upper = (x.squeeze(-1) for x in est.bounds)
    # K = 2 (2- and 3-step returns). Slice 1 as in test_traces (rewards 1, 2, 3; V' 4, 6, 8), Q' = [0.5, 1, 1.5]:
    # upper row 2 = (0.5 - 1 - 0.5 * 2) / 0.25 = -6. Slice 2 (rewards 1, V' 1, row 5 terminal): lower row 3 =
    # max(1 + .5 + .25, 1 + .5 + .25 + 0) = 1.75, row 4 = 1 + .5 + 0 = 1.5; upper row 5 = (2 - 1 - .5) / .25 = 2
    inf = math.inf
    torch.testing.assert_close(lower, torch.tensor([3.75, 5.5, -inf, 1.75, 1.5, -inf]))
    torch.testing.assert_close(upper, torch.tensor([inf, inf, -6.0, inf, inf, 2.0]))
    # the diagnostics average the rows that have the bound (a row without one is -inf or +inf)
    diagnostics = {key: float(value) for key, value in est.diagnostics.items()}
    assert diagnostics["frac_lower_bounded"] == pytest.approx(4 / 6)
    assert diagnostics["frac_upper_bounded"] == pytest.approx(2 / 6)
    assert diagnostics["mean_lower"] == pytest.approx((3.75 + 5.5 + 1.75 + 1.5) / 4)
    assert diagnostics["mean_upper"] == pytest.approx((-6.0 + 2.0) / 2)
    q = torch.tensor([[3.0, 5.5, 0.0, 2.0, 2.5, 1.0]], requires_grad=True)
    penalty = value_bound_penalty(q, lower, upper, coef=4.0)
    # below: 0.75 on row 0; above: 6 on row 2
    expected = 4.0 * (0.75**2 + 6.0**2) / 6
    assert float(penalty.detach()) == pytest.approx(expected)


def test_value_lower_bound_penalty_is_blind_to_over_estimates():
    bound = torch.tensor([1.0, 1.0, -math.inf])
    q = torch.tensor([[0.0, 3.0, 5.0]], requires_grad=True)
    penalty = value_bound_penalty(q, lower=bound, coef=2.0)
    assert float(penalty.detach()) == pytest.approx(2.0 * 1.0 / 3)
    penalty.backward()
    torch.testing.assert_close(q.grad, torch.tensor([[-4.0 / 3, 0.0, 0.0]]))  # no push down on Q = 3 > f = 1


@pytest.mark.parametrize("algo", ["dqn", "sac", "discrete_sac"])
def test_retrace_without_traces_is_the_one_step_loss(algo):
    """lmbda = 0: the Retrace estimator, installed in the loss, gives the loss's own TD(0) target."""
    env_name = "pendulum" if algo == "sac" else "cartpole"
    cfg = config(f"env={env_name}", f"algo={algo}", "method=retrace", "method.lmbda=0", "algo.batch_size=30")
    make = env_factory(cfg.env)
    torch.manual_seed(0)
    algo_ = build_algorithm(cfg.algo, make())
    data = make().rollout(60, behaviour_policy(algo_), break_when_any_done=False)
    torch.manual_seed(1)
    plain = algo_.loss(data[:30].clone())
    install_method(cfg, algo_, replay_buffer(cfg))
    torch.manual_seed(1)
    retrace = algo_.loss(data[:30].clone())
    for key, value in plain.items():
        if key.startswith("loss"):
            torch.testing.assert_close(retrace[key], value)


@pytest.mark.parametrize("double_dqn", [True, False])
def test_dqn_retrace_traces_follow_the_stored_actions(double_dqn):
    """DQNLoss overwrites "action" with the greedy one before its estimator runs: the traces must still be
    lambda on the stored actions that are greedy for the target's policy and 0 on the others."""
    cfg = config(*CARTPOLE, "algo=dqn", "method=retrace", "algo.batch_size=60", f"algo.double_dqn={double_dqn}")
    rb, _ = collect(cfg)  # random actions: about half are greedy
    env = env_factory(cfg.env)()
    torch.manual_seed(0)
    algo = build_algorithm(cfg.algo, env)
    install_method(cfg, algo, rb)
    with torch.no_grad():  # make the target network differ from the online one
        for p in algo.loss.target_value_network_params.values(True, True):
            p.add_(torch.randn_like(p))
    batch = rb.sample()
    params = algo.loss.value_network_params if double_dqn else algo.loss.target_value_network_params
    with params.to_module(algo.policy), torch.no_grad():
        greedy = algo.policy(batch.select("observation").clone())["action"]
    share = float(((greedy * batch["action"]).sum(-1) > 0.5).float().mean())
    assert 0.2 < share < 0.8
    algo.loss(batch)
    trace = float(algo.loss.value_estimator.diagnostics["mean_trace"])
    assert trace == pytest.approx(cfg.method.lmbda * share)
    taken = algo.taken_values(batch, target=True)[0]
    with algo.loss.target_value_network_params.to_module(algo.policy), torch.no_grad():
        values = algo.policy(batch.select("observation").clone())["action_value"]
    torch.testing.assert_close(taken, (values * batch["action"]).sum(-1))


@pytest.mark.parametrize("algo,env_name", [("sac", "pendulum"), ("discrete_sac", "cartpole")])
def test_behaviour_log_prob_is_the_collecting_actors(algo, env_name):
    cfg = config(f"env={env_name}", f"algo={algo}")
    make = env_factory(cfg.env)
    algo_ = build_algorithm(cfg.algo, make())
    data = make().rollout(20, behaviour_policy(algo_))
    with torch.no_grad():
        torch.testing.assert_close(data[BEHAVIOUR_LOG_PROB_KEY].view(-1), target_log_prob(algo_)(data).view(-1))
    assert BEHAVIOUR_LOG_PROB_KEY not in build_algorithm(cfg.algo, make()).exploration_policy(make().reset()).keys()


@pytest.mark.parametrize(
    "overrides,match",
    [
        (("env=pendulum", "algo=td3", "method=retrace"), "log-probability"),
        (("env=pendulum", "algo=redq", "method=retrace"), "random pair"),
        (("env=pendulum", "algo=crossq", "method=opt_tight"), "no target networks"),
        (("env=pendulum", "algo=crossq", "method=q_lb"), "reads the loss's critics"),
        (("env=pendulum", "algo=redq", "method=nstep_lb_dr"), "steps_to_next_obs"),
        (("env=pendulum", "algo=redq", "method=nstep"), "gamma \\*\\* n"),
        (("env=pendulum", "algo=crossq", "method=td_lambda"), "next values its own way"),
        (("method=nstep", "collector=multi_async"), "multi_sync"),
        (("method=td_lambda", "method.slice_len=500"), "slice_len"),
        (("method=opt_tight", "method.n_steps=0"), "n_steps"),
        (("env=mountaincar", "method=q_lb", "env.stochastic=true"), "deterministic"),
        (("env=mountaincar", "method=nstep_lb_dr", "env.stochastic=true"), "deterministic"),
        (("env=mountaincar", "method=td_lambda", "env.terminated_key=end-of-life"), "terminated but not done"),
    ],
)
def test_impossible_settings_are_refused(overrides, match):
    with pytest.raises(ValueError, match=match):
        check_config(config(*overrides))
