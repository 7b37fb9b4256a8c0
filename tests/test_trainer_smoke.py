"""Every algorithm x method runs end to end on a classic task for a few hundred frames, and logs; every method
installs what it is (its estimator, its buffer, its loss terms)."""

import math

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs.utils import RandomPolicy
from torchrl.objectives.value import TD0Estimator, TDLambdaEstimator
from trainer_configs import SMOKE, config, install_method, replay_buffer, run_logs, train

from torchrl_lb import DiscountedReturnToGo, LowerBoundedTDEstimator
from torchrl_lb.data import HindsightReplayBuffer
from torchrl_lb.objectives.retrace import RetraceEstimator
from torchrl_lb.objectives.tightening import OptimalityTighteningEstimator
from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.envs import env_factory
from torchrl_lb.trainer.methods import make_method
from torchrl_lb.transforms import N_STEP_TERMINATED_KEY


ENV_OF = {
    "dqn": "mountaincar",
    "discrete_sac": "cartpole",
    "ddpg": "mountaincar_continuous",
    "td3": "mountaincar_continuous",
    "sac": "mountaincar_continuous",
    "redq": "mountaincar_continuous",
    "crossq": "mountaincar_continuous",
}
# refused (see test_related_methods): with redq and crossq, methods that read the critics and td_lambda; with
# redq, n-step rows (REDQLoss drops steps_to_next_obs)
REFUSED = {
    "redq": ("retrace", "opt_tight", "q_lb", "td_lambda", "nstep", "nstep_lb_dr"),
    "crossq": ("retrace", "opt_tight", "q_lb", "td_lambda"),
}


@pytest.mark.parametrize("method", ["none", "lb_dr"])
@pytest.mark.parametrize("algo", sorted(ENV_OF))
def test_smoke_run(algo, method, tmp_path):
    cfg = config(f"algo={algo}", f"env={ENV_OF[algo]}", f"method={method}", *SMOKE)
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] == 400
    assert "eval/return" in metrics
    assert any(key.startswith("train/loss") for key in metrics)
    assert "train/q_value" in metrics and "perf/frames_per_s" in metrics and "perf/updates_per_s" in metrics
    assert ("lower_bound/frac_bound_higher" in metrics) == (method == "lb_dr")
    assert run_logs(tmp_path)["eval/return"][-1] == (400, metrics["eval/return"])
    assert (tmp_path / "config.yaml").exists()


RELATED = ["nstep", "nstep_lb_dr", "td_lambda", "retrace", "opt_tight", "q_lb"]
DIAGNOSTICS = {
    "nstep_lb_dr": "lower_bound/frac_bound_higher",
    "retrace": "retrace/mean_trace",
    "opt_tight": "tightening/mean_lower",
}
EXTRA_LOSS = {"opt_tight": "train/loss_tightening", "q_lb": "train/loss_value_lower_bound"}


@pytest.mark.parametrize(
    "algo,method",
    [  # retrace is refused for ddpg/td3 (see test_related_methods)
        (algo, method)
        for algo in sorted(ENV_OF)
        for method in RELATED
        if not (method == "retrace" and algo in ("ddpg", "td3")) and method not in REFUSED.get(algo, ())
    ],
)
def test_related_method_smoke_run(algo, method, tmp_path):
    env = "pendulum" if ENV_OF[algo] == "mountaincar_continuous" else ENV_OF[algo]
    metrics = train(config(f"algo={algo}", f"env={env}", f"method={method}", *SMOKE), run_dir=tmp_path)
    assert metrics["frames"] == 400 and "eval/return" in metrics
    losses = {key: value for key, value in metrics.items() if key.startswith("train/loss")}
    assert losses and all(math.isfinite(value) for value in losses.values()), losses  # it trained
    # what the method logs of its own (nstep and td_lambda log nothing more: they change the target only)
    own = [key for key in (DIAGNOSTICS.get(method), EXTRA_LOSS.get(method)) if key is not None]
    assert all(key in metrics and math.isfinite(metrics[key]) for key in own), own


def test_multi_process_collector_feeds_the_lower_bounded_buffer(tmp_path):
    cfg = config("algo=dqn", "env=mountaincar", "method=lb_dr", "collector=multi_sync", *SMOKE)
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] == 400 and "lower_bound/frac_bounded" in metrics


@pytest.mark.parametrize("algo,env", [("dqn", "cartpole"), ("sac", ENV_OF["sac"])])  # (not MountainCar's -50s)
def test_the_trainer_evaluates_with_the_epsilon_policy(algo, env, tmp_path):
    """``eval.policy=epsilon`` reaches the trainer's evaluation: with epsilon 0 it logs the deterministic policy's
    return, with epsilon 1 (every action random) another. (SMOKE evaluates once, after the last update.)"""
    returns = {}
    for name, overrides in {
        "deterministic": [],
        "eps0": ["eval.policy=epsilon", "eval.epsilon=0"],
        "eps1": ["eval.policy=epsilon", "eval.epsilon=1"],
    }.items():
        cfg = config(f"algo={algo}", f"env={env}", *SMOKE, "eval.episodes=2", *overrides)
        returns[name] = train(cfg, run_dir=tmp_path / name)["eval/return"]
    assert returns["eps0"] == returns["deterministic"] != returns["eps1"], returns


@pytest.mark.parametrize("algo", ["dqn", "discrete_sac", "sac"])
def test_epsilon_policy_acts_randomly_in_evaluation_only_that_often(algo):
    """Under evaluation's deterministic mode the actor's action is kept with probability 1 - epsilon."""
    import torch
    from torchrl.envs import ExplorationType, set_exploration_type

    from torchrl_lb.trainer.algorithms import build_algorithm
    from torchrl_lb.trainer.envs import env_factory
    from torchrl_lb.trainer.evaluation import eval_policy

    cfg = config(f"algo={algo}", f"env={ENV_OF[algo]}", "eval.policy=epsilon", "eval.epsilon=0.3")
    env = env_factory(cfg.env)()
    algo_ = build_algorithm(cfg.algo, env)
    torch.manual_seed(0)
    states = env.reset().expand(2000).clone()
    states["observation"] = states["observation"] + 0.1 * torch.randn_like(states["observation"])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        greedy = algo_.policy(states.clone())["action"]
        taken = eval_policy(cfg.eval, algo_, env)(states.clone())["action"]
        again = algo_.policy(states.clone())["action"]
    assert torch.equal(greedy, again)  # the actor itself is deterministic here
    changed = (taken != greedy).flatten(1).any(-1).float().mean()
    random_share = 0.3 * (1 - 1 / env.action_spec.shape[-1]) if algo != "sac" else 0.3  # a random pick may agree
    assert abs(float(changed) - random_share) < 0.05


def test_tensorboard_logger_by_config(tmp_path):
    cfg = config("algo=dqn", "env=mountaincar", "method=lb_dr", "logger=tensorboard", *SMOKE)
    train(cfg, run_dir=tmp_path)
    assert list(tmp_path.rglob("events.out.tfevents.*"))


def test_wandb_logger_by_config_runs_offline(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_SILENT", "true")
    cfg = config("algo=dqn", "env=mountaincar", "method=lb_dr", "logger=wandb", *SMOKE)
    train(cfg, run_dir=tmp_path)
    (run,) = list((tmp_path / "wandb").glob("offline-run-*"))
    assert list(run.glob("*.wandb"))  # the run's records, to be synced later


def test_mlflow_logger_by_config_tracks_into_the_run_dir(tmp_path):
    cfg = config("algo=dqn", "env=mountaincar", "method=lb_dr", "logger=mlflow", *SMOKE)
    train(cfg, run_dir=tmp_path)
    import mlflow

    client = mlflow.tracking.MlflowClient(tracking_uri=tmp_path.as_uri())
    (experiment,) = [e for e in client.search_experiments() if e.name == "torchrl-lb"]
    (run,) = client.search_runs([experiment.experiment_id])
    history = client.get_metric_history(run.info.run_id, "eval/return")
    assert [m.step for m in history] == [400]
    assert "lower_bound/frac_bound_higher" in run.data.metrics


def test_pendulum_lb_dr_bounds_truncated_episodes_with_the_env_reward_floor(tmp_path):
    """Pendulum never terminates: without its declared reward floor lb-DR would have no bound at all."""
    cfg = config("algo=ddpg", "env=pendulum", "method=lb_dr", *SMOKE)
    assert cfg.method.reward_floor == cfg.env.reward_floor < 0
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["lower_bound/frac_bounded"] > 0  # the first 200-step episode was truncated and bounded


def test_multi_async_collector_feeds_the_lower_bounded_buffer(tmp_path):
    cfg = config("algo=dqn", "env=mountaincar", "method=lb_dr", "collector=multi_async", *SMOKE)
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] >= 400 and "lower_bound/frac_bounded" in metrics


def _no_torch_distributed_store(*args, **kwargs):
    raise AssertionError(
        "a torch.distributed store was made: TorchRL's Ray weight-sync rendezvous, which it bounds "
        "by a fixed 60 s that a loaded machine overruns (DistStoreError)"
    )


def test_ray_collector_feeds_the_lower_bounded_buffer(tmp_path, monkeypatch):
    """...and its weight updates join no torch.distributed group (they go through Ray's object store)."""
    monkeypatch.setattr(torch.distributed, "TCPStore", _no_torch_distributed_store)
    cfg = config("algo=dqn", "env=cartpole", "method=lb_dr", "collector=ray", "+collector.ray_init.num_cpus=2", *SMOKE)
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] >= 400 and "lower_bound/frac_bounded" in metrics


def test_ray_workers_collect_with_the_weights_the_run_syncs(monkeypatch):
    """sync_policy_weights hands the policy's current weights to every Ray worker, which applies them before its
    next batch (its collector's state holds them), with no torch.distributed rendezvous."""
    from torchrl_lb.trainer.builders import make_collector, sync_policy_weights

    monkeypatch.setattr(torch.distributed, "TCPStore", _no_torch_distributed_store)
    cfg = config("algo=dqn", "env=cartpole", "collector=ray", "+collector.ray_init.num_cpus=2", *SMOKE)
    env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, env)
    env.close()
    collector = make_collector(
        cfg.collector,
        cfg.env,
        algo,
        frames_per_batch=cfg.algo.frames_per_batch,
        total_frames=cfg.total_frames,
        init_random_frames=0,
        seed=cfg.seed,
    )
    try:
        batches = iter(collector)
        next(batches)  # the workers are collecting
        with torch.no_grad():
            for index, parameter in enumerate(algo.exploration_policy.parameters()):
                parameter.fill_(0.25 + index)
        expected = {name: value.clone() for name, value in algo.exploration_policy.state_dict().items()}
        sync_policy_weights(collector, algo.exploration_policy)
        states = collector.state_dict()
        assert len(states) == cfg.collector.num_workers
        for state in states:
            received = state["policy_state_dict"]
            assert received.keys() == expected.keys()
            assert all(torch.equal(received[name], value) for name, value in expected.items())
        next(batches)
    finally:
        collector.shutdown()


#: method -> (the loss's estimator, the buffer's class, whether rows get the return bound, its extra loss terms)
INSTALLED = {
    "none": (TD0Estimator, TensorDictReplayBuffer, False, set()),
    "lb_dr": (LowerBoundedTDEstimator, TensorDictReplayBuffer, True, set()),
    "nstep": (TD0Estimator, TensorDictReplayBuffer, False, set()),
    "nstep_lb_dr": (LowerBoundedTDEstimator, TensorDictReplayBuffer, True, set()),
    "td_lambda": (TDLambdaEstimator, TensorDictReplayBuffer, False, set()),
    "retrace": (RetraceEstimator, TensorDictReplayBuffer, False, set()),
    "opt_tight": (OptimalityTighteningEstimator, TensorDictReplayBuffer, False, {"loss_tightening"}),
    "q_lb": (TD0Estimator, TensorDictReplayBuffer, True, {"loss_value_lower_bound"}),
    "her": (TD0Estimator, HindsightReplayBuffer, False, set()),
    "lb_gd": (LowerBoundedTDEstimator, HindsightReplayBuffer, False, set()),
    "lb_dr_gd": (LowerBoundedTDEstimator, HindsightReplayBuffer, True, set()),
}


@pytest.mark.parametrize("method", sorted(INSTALLED))
def test_each_method_installs_what_it_is(method):
    """The loss's estimator is the method's (exactly that class), its buffer is the method's, the return bound is
    made where the method needs it, and its extra loss terms are there; n-step methods' targets bootstrap from
    n steps ahead with the n-step termination."""
    goal = method in ("her", "lb_gd", "lb_dr_gd")
    cfg = config(
        "algo=ddpg" if goal else "algo=dqn",
        "env=fetch_reach" if goal else "env=cartpole",
        f"method={method}",
        "algo.batch_size=32",
    )
    make = env_factory(cfg.env)
    algo = build_algorithm(cfg.algo, make())
    rb = replay_buffer(cfg)
    installed = make_method(cfg)
    extra = install_method(cfg, algo, rb)
    estimator, buffer, return_bound, extra_losses = INSTALLED[method]
    assert type(algo.loss.value_estimator) is estimator
    assert type(rb) is buffer
    assert any(isinstance(t, DiscountedReturnToGo) for t in rb.transform) == return_bound
    assert set(extra) == extra_losses
    if goal:
        assert rb.goal_bound == (method != "her")
    if method.startswith("nstep"):
        assert algo.loss.tensor_keys.terminated == N_STEP_TERMINATED_KEY
        collector = Collector(make, RandomPolicy(make().action_spec), frames_per_batch=100, total_frames=300)
        collector.set_seed(0)
        for data in collector:
            installed.write(rb, data)
        collector.shutdown()
        steps = rb[:]["steps_to_next_obs"]  # every stored row: some end within n steps of a termination
        assert int(steps.max()) == cfg.method.n_steps and bool((steps < cfg.method.n_steps).any())


@pytest.mark.parametrize(
    "algo,default",
    [
        ("dqn", "l2"),
        ("ddpg", "l2"),
        ("td3", "smooth_l1"),
        ("sac", "smooth_l1"),
        ("redq", "smooth_l1"),
        ("crossq", "smooth_l1"),
        ("discrete_sac", "smooth_l1"),
    ],
)
def test_critic_loss_function_reaches_the_torchrl_loss(algo, default):
    """algo.loss_function defaults to each TorchRL loss's own, and an override reaches the loss (the paper's is l2)."""
    env = env_factory(config(f"env={ENV_OF[algo]}").env)()
    assert build_algorithm(config(f"algo={algo}").algo, env).loss.loss_function == default
    other = "l1" if default != "l1" else "l2"
    assert build_algorithm(config(f"algo={algo}", f"algo.loss_function={other}").algo, env).loss.loss_function == other


def test_q_readout_leaves_crossq_batch_statistics_alone():
    """The learned-Q readout runs CrossQ's batch-renormalised critics in eval mode: no statistics move."""
    cfg = config("algo=crossq", "env=pendulum")
    env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, env)
    batch = env.rollout(16, RandomPolicy(env.action_spec))
    before = algo.loss.qvalue_network_params.clone()
    stats = [key for key in before.keys(True, True) if "running" in "".join(key) or "num_batches" in "".join(key)]
    assert stats, "CrossQ's critics should carry batch-renormalisation statistics"
    algo.q_value(batch)
    for key in stats:
        assert torch.equal(algo.loss.qvalue_network_params.get(key), before.get(key)), key
    assert algo.loss.qvalue_network.training  # and the critic is back in train mode for the loss
