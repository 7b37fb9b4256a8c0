"""Config composition and the clear errors for impossible combinations, before any training."""
import pytest
from hydra.errors import ConfigCompositionException
from omegaconf.errors import ConfigAttributeError
from trainer_configs import SMOKE, config

from torchrl_lb.trainer import train
from torchrl_lb.trainer.loop import check_config


def test_defaults_compose():
    cfg = config()
    assert (cfg.env.name, cfg.algo.name, cfg.method.name, cfg.logger.kind, cfg.collector.kind) == (
        "CartPole-v1", "dqn", "none", "csv", "single"
    )
    assert config("method=lb_dr", "method.alpha=0.5").method.alpha == 0.5


def test_experiment_bundles_compose():
    cfg = config("experiment=mountaincar_dqn", "method=lb_dr")
    assert (cfg.env.name, cfg.algo.name, cfg.algo.lr, cfg.total_frames) == ("MountainCar-v0", "dqn", 4e-3, 120000)
    assert cfg.method.name == "lb_dr"
    cfg = config("experiment=mountaincar_continuous_td3")
    assert (cfg.env.name, cfg.algo.name, cfg.algo.sigma_init) == ("MountainCarContinuous-v0", "td3", 1.0)


def test_typos_fail_with_hydra_errors():
    with pytest.raises(ConfigCompositionException):
        config("algo=dqnn")
    with pytest.raises(ConfigCompositionException):
        config("algo.learning_rate=1e-3")  # not a key of the algo group


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["algo=dqn", "env=mountaincar_continuous"], "needs discrete actions"),
        (["algo=sac", "env=cartpole"], "needs continuous actions"),
        (["method=lb_dr", "method.alpha=1.5"], "alpha"),
        (["eval.policy=greedyish"], "eval.policy"),
    ],
)
def test_impossible_combinations_fail_before_training(overrides, message, tmp_path):
    cfg = config(*overrides, *SMOKE)
    with pytest.raises(ValueError, match=message):
        train(cfg, run_dir=tmp_path)
    assert not (tmp_path / "logs").exists()


def test_goal_methods_need_goal_envs(monkeypatch):
    from torchrl_lb.trainer import loop

    monkeypatch.setitem(loop.METHODS, "lb_gd", True)
    cfg = config(*SMOKE)
    cfg.method.name = "lb_gd"
    with pytest.raises(ValueError, match="goal-conditioned"):
        check_config(cfg)


def test_unknown_config_attribute_is_an_error():
    with pytest.raises(ConfigAttributeError):
        _ = config().algo.not_a_key
