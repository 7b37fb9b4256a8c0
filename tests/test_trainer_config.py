"""Config composition and the clear errors for impossible combinations, before any training."""

import pytest
from hydra.errors import ConfigCompositionException
from omegaconf.errors import ConfigAttributeError
from trainer_configs import SMOKE, config, train

from torchrl_lb.trainer.validation import check_config


def test_defaults_compose():
    cfg = config()
    assert (cfg.env.name, cfg.algo.name, cfg.method.name, cfg.logger.kind, cfg.collector.kind) == (
        "CartPole-v1",
        "dqn",
        "none",
        "csv",
        "single",
    )
    assert config("method=lb_dr", "method.alpha=0.5").method.alpha == 0.5


def test_experiment_bundles_compose():
    cfg = config("experiment=mountaincar_dqn", "method=lb_dr")
    assert (cfg.env.name, cfg.algo.name, cfg.algo.lr, cfg.algo.lr_end, cfg.total_frames) == (
        "MountainCar-v0",
        "dqn",
        4e-3,
        0.0,
        120000,
    )
    assert cfg.method.name == "lb_dr"
    cfg = config("experiment=mountaincar_continuous_td3")
    assert (cfg.env.name, cfg.algo.name, cfg.algo.noise, cfg.algo.sigma_init) == (
        "MountainCarContinuous-v0",
        "td3",
        "ou",
        0.5,
    )


def test_typos_fail_with_hydra_errors():
    with pytest.raises(ConfigCompositionException):
        config("algo=dqnn")
    with pytest.raises(ConfigCompositionException):
        config("algo.learning_rate=1e-3")  # not a key of the algo group
    with pytest.raises(ConfigCompositionException, match="eval.policy=greedyish"):
        config("eval.policy=greedyish")  # not one of its choices


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["algo=dqn", "env=mountaincar_continuous"], "needs discrete actions"),
        (["algo=sac", "env=cartpole"], "needs continuous actions"),
        (["method=lb_dr", "method.alpha=1.5"], "alpha"),
        (["experiment=fetch_ddpg_cpu", "env=fetch_reach", "env.episodic=false", "method=lb_gd"], "episodic"),
    ],
)
def test_impossible_combinations_fail_before_training(overrides, message, tmp_path):
    cfg = config(*overrides, *SMOKE)
    with pytest.raises(ValueError, match=message):
        train(cfg, run_dir=tmp_path)
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize("method", ["her", "lb_gd", "lb_dr_gd"])
def test_goal_methods_need_goal_envs(method, tmp_path):
    cfg = config("algo=ddpg", "env=pendulum", f"method={method}", *SMOKE)
    with pytest.raises(ValueError, match="needs a goal-conditioned env"):
        train(cfg, run_dir=tmp_path)
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize("collector", [["collector=multi_async"], ["collector=ray"]])
def test_hindsight_methods_need_every_env_in_every_batch(collector, tmp_path):
    """The hindsight buffer closes a trajectory missing from a batch (a collector reset cut it): batches of one
    worker at a time (multi_async, Ray without sync) would cut the other workers' episodes, so they are refused."""
    cfg = config("experiment=fetch_ddpg_cpu", "env=fetch_reach", "method=her", *collector, *SMOKE)
    with pytest.raises(ValueError, match="needs every env in every batch"):
        train(cfg, run_dir=tmp_path)
    assert not (tmp_path / "logs").exists()

    for method in ("her", "lb_gd", "lb_dr_gd"):  # refused by them all; Ray with sync gathers every worker's batch
        with pytest.raises(ValueError, match="needs every env in every batch"):
            check_config(config("experiment=fetch_ddpg_cpu", "env=fetch_reach", f"method={method}", *collector))
        check_config(
            config(
                "experiment=fetch_ddpg_cpu",
                "env=fetch_reach",
                f"method={method}",
                "collector=ray",
                "collector.sync=true",
            )
        )


def test_fetch_bundles_compose():
    cfg = config("experiment=fetch_ddpg_paper", "env=fetch_slide", "method=lb_dr_gd", "method.tight=true")
    assert (cfg.env.name, cfg.algo.batch_size, cfg.algo.updates_per_batch, cfg.algo.target_update_every) == (
        "FetchSlide-v4",
        5000,
        40,
        40,
    )
    assert (cfg.algo.gamma, cfg.algo.random_eps, cfg.algo.action_l2, cfg.algo.obs_norm) == (0.98, 0.3, 0.05, True)
    assert cfg.collector.num_workers * cfg.collector.num_envs * 50 == cfg.algo.frames_per_batch  # 38 envs x 50
    cpu = config("experiment=fetch_ddpg_cpu", "env=fetch_pick_and_place")
    assert (cpu.algo.batch_size, cpu.algo.gamma, cpu.algo.random_eps, cpu.method.name) == (256, 0.98, 0.3, "her")


def test_unknown_config_attribute_is_an_error():
    with pytest.raises(ConfigAttributeError):
        _ = config().algo.not_a_key


def test_method_classes_are_named_as_their_config_names():
    """``method=lb_dr`` is ``LBDR``, ``method=nstep_lb_dr`` is ``NStepLBDR``: a method's class is its config name
    without underscores, in any case; the baseline ``none`` is the base class, ``Method``. Each algorithm's config
    class is its name's too (``algo=discrete_sac`` is ``DiscreteSACConfig``)."""
    from torchrl_lb.trainer.config import ALGORITHM_CONFIGS
    from torchrl_lb.trainer.methods import METHODS, Method

    assert METHODS["none"] is Method
    for name, cls in METHODS.items():
        assert name == "none" or cls.__name__.lower() == name.replace("_", ""), (name, cls.__name__)
    for name, cls in ALGORITHM_CONFIGS.items():
        assert cls.__name__.lower() == name.replace("_", "") + "config", (name, cls.__name__)
