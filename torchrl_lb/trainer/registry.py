"""The trainer's schema in Hydra's ConfigStore: the config dataclasses (:mod:`torchrl_lb.trainer.config`) and the
methods' (:mod:`torchrl_lb.trainer.methods`), kept apart so that the schema imports no method."""

from __future__ import annotations

from hydra.core.config_store import ConfigStore

from torchrl_lb.trainer.choices import CollectorKind, LoggerKind
from torchrl_lb.trainer.config import ALGORITHM_CONFIGS, CollectorConfig, EnvConfig, LoggerConfig, TrainConfig
from torchrl_lb.trainer.methods import METHODS

__all__ = ["register_configs"]


def register_configs() -> None:
    """Stores the schema in Hydra's ConfigStore: ``base_config`` (the root), ``env/env_schema`` (which each task
    file extends), one entry per algorithm, method, collector and logger."""
    store = ConfigStore.instance()
    store.store(name="base_config", node=TrainConfig)
    store.store(group="env", name="env_schema", node=EnvConfig)
    for name, node in ALGORITHM_CONFIGS.items():
        store.store(group="algo", name=name, node=node)
    for name, node in METHODS.items():
        store.store(group="method", name=name, node=node)
    for kind in CollectorKind:
        ray_init = {"include_dashboard": False, "log_to_driver": False} if kind == "ray" else {}
        store.store(group="collector", name=kind.value, node=CollectorConfig(kind=kind, ray_init=ray_init))
    for kind in LoggerKind:
        store.store(group="logger", name=kind.value, node=_logger_defaults(kind))


def _logger_defaults(kind: LoggerKind) -> LoggerConfig:
    if kind == "wandb":
        return LoggerConfig(
            kind=kind, experiment="torchrl-lb", kwargs={"wandb_kwargs": {"project": "torchrl-lb", "offline": True}}
        )
    if kind == "mlflow":
        return LoggerConfig(kind=kind, experiment="torchrl-lb")
    return LoggerConfig(kind=kind)
