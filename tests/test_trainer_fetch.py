"""The Fetch pipeline end to end on FetchReach for a few hundred frames, with every method."""

import pytest
from trainer_configs import SMOKE, config, train


@pytest.mark.parametrize("method", ["none", "her", "lb_dr", "lb_gd", "lb_dr_gd"])
def test_fetch_reach_smoke_run(method, tmp_path):
    cfg = config(
        "experiment=fetch_ddpg_cpu",
        "env=fetch_reach",
        f"method={method}",
        "collector=single",
        *SMOKE,
        "algo.updates_per_batch=3",
        "algo.target_update_every=2",
    )
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] == 400 and 0.0 <= metrics["eval/success_rate"] <= 1.0
    assert metrics["train/loss_action_l2"] > 0
    assert ("lower_bound/frac_goal_bound_higher" in metrics) == (method in ("lb_gd", "lb_dr_gd"))
    if method == "lb_dr":
        assert "lower_bound/frac_bound_higher" in metrics
    if method in ("lb_gd", "lb_dr_gd"):
        assert metrics["lower_bound/frac_bounded"] > 0  # relabelled rows always carry the goal bound


def test_fetch_with_worker_processes_and_tight_bound(tmp_path):
    cfg = config("experiment=fetch_ddpg_cpu", "env=fetch_reach", "method=lb_dr_gd", "method.tight=true", *SMOKE)
    assert cfg.collector.kind == "multi_sync"
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] == 400 and "lower_bound/frac_return_bound_higher" in metrics


def test_action_penalty_reaches_the_losss_actor_parameters():
    import torch

    from torchrl_lb.trainer.algorithms import build_algorithm
    from torchrl_lb.trainer.envs import env_factory

    cfg = config("experiment=fetch_ddpg_cpu", "env=fetch_reach")
    env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, env)
    batch = env.rollout(5)
    penalty = algo.extra_losses["loss_action_l2"](batch)
    actions = algo.policy(batch.select("observation", "desired_goal").clone())["action"]
    assert torch.allclose(penalty, 0.05 * actions.square().mean())
    penalty.backward()
    weights = [v for k, v in algo.loss.actor_network_params.flatten_keys().items() if k.endswith("weight")]
    assert weights and all(w.grad is not None and w.grad.abs().sum() > 0 for w in weights)


@pytest.mark.parametrize("method", ["her", "lb_gd", "lb_dr_gd"])
@pytest.mark.parametrize("backend", ["mujoco", "pybullet"])
def test_pioneer_push_smoke_run(backend, method, tmp_path):
    cfg = config(
        "experiment=pioneer_td3_cpu",
        "env=pioneer_push",
        f"env.make_kwargs.backend={backend}",
        f"method={method}",
        "collector=single",
        *SMOKE,
        "algo.updates_per_batch=3",
    )
    assert (cfg.algo.name, cfg.method.her_ratio, cfg.algo.policy_noise) == ("td3", 0.5, 0.0)
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] == 400 and 0.0 <= metrics["eval/success_rate"] <= 1.0
    assert ("lower_bound/frac_goal_bound_higher" in metrics) == (method != "her")


def _fetch_algorithm_and_batch(algo_name: str):
    """HER's DDPG (or TD3) on FetchPush with the action penalty, a HER buffer of random-policy rows, one batch."""
    import torch
    from torchrl.collectors import Collector
    from torchrl.envs.utils import RandomPolicy

    from torchrl_lb.trainer.algorithms import build_algorithm
    from torchrl_lb.trainer.envs import env_factory
    from trainer_configs import replay_buffer

    torch.manual_seed(0)
    cfg = config(
        "experiment=fetch_ddpg_cpu",
        "env=fetch_push",
        "method=her",
        f"algo={algo_name}",
        "algo.action_l2=0.05",
        "algo.obs_norm=true",
        "algo.random_eps=0.3",
        "algo.batch_size=64",
    )
    make = env_factory(cfg.env)
    algo = build_algorithm(cfg.algo, make())
    rb = replay_buffer(cfg)
    collector = Collector(make, RandomPolicy(make().action_spec), frames_per_batch=150, total_frames=300)
    for data in collector:
        algo.observe(data)
        rb.extend(data)
    collector.shutdown()
    return algo, rb


@pytest.mark.parametrize("algo_name", ["ddpg", "td3"])
def test_action_penalty_reuses_the_actor_losss_actions_with_the_same_value_and_gradients(algo_name):
    """The penalty takes the actions the actor loss computed on this batch (the actor does not run again), with the
    value of running it again and, summed with the loss, the same gradients up to float rounding."""
    import torch

    from torchrl_lb.trainer.algorithms import ActionPenalty

    algo, rb = _fetch_algorithm_and_batch(algo_name)
    reused = algo.extra_losses["loss_action_l2"]
    again = ActionPenalty(reused.actor, reused.weight, reused.scale, reuse=False)
    calls = []
    handle = algo.policy.register_forward_hook(lambda *args: calls.append(1))
    batch = rb.sample()
    params = [p for p in algo.loss.actor_network_params.values(True, True) if p.requires_grad]

    def gradients(penalty):
        losses = algo.loss(batch)
        before = len(calls)
        value = penalty(batch)
        ran_again = len(calls) > before
        grads = torch.autograd.grad(losses["loss_actor"] + value, params)
        return value.detach(), grads, ran_again

    value, grads, ran = gradients(reused)
    value_again, grads_again, ran_again = gradients(again)
    handle.remove()
    assert not ran and ran_again
    assert torch.equal(value, value_again) and value > 0
    for grad, grad_again in zip(grads, grads_again):
        torch.testing.assert_close(grad, grad_again, rtol=1e-5, atol=1e-7)


def test_action_penalty_runs_the_actor_for_a_batch_the_loss_did_not_see():
    import torch

    algo, rb = _fetch_algorithm_and_batch("ddpg")
    penalty = algo.extra_losses["loss_action_l2"]
    seen, other = rb.sample(), rb.sample()
    algo.loss(seen)
    with torch.no_grad():
        expected = (
            penalty.weight
            * (algo.policy(other.select(*algo.policy.in_keys).clone())["action"] / penalty.scale).square().mean()
        )
    torch.testing.assert_close(penalty(other), expected)  # not the actions of `seen`
    assert penalty._seen is None  # what the loss computed is let go either way
    torch.testing.assert_close(penalty(other), expected)  # nothing kept: the actor runs
