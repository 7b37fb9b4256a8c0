"""The Fetch pipeline end to end on FetchReach for a few hundred frames, with every method."""
import pytest
from trainer_configs import SMOKE, config, train



@pytest.mark.parametrize("method", ["none", "her", "lb_dr", "lb_gd", "lb_dr_gd"])
def test_fetch_reach_smoke_run(method, tmp_path):
    cfg = config("experiment=fetch_ddpg_cpu", "env=fetch_reach", f"method={method}", "collector=single", *SMOKE,
                 "algo.updates_per_batch=3", "algo.target_update_every=2")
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
    cfg = config("experiment=pioneer_td3_cpu", "env=pioneer_push", f"env.make_kwargs.backend={backend}",
                 f"method={method}", "collector=single", *SMOKE, "algo.updates_per_batch=3")
    assert (cfg.algo.name, cfg.method.her_ratio, cfg.algo.policy_noise) == ("td3", 0.5, 0.0)
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] == 400 and 0.0 <= metrics["eval/success_rate"] <= 1.0
    assert ("lower_bound/frac_goal_bound_higher" in metrics) == (method != "her")
