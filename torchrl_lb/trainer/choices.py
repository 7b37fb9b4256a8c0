"""The closed sets of values the trainer's config takes, as enums: Hydra refuses any other value when the config is
composed, naming the ones it accepts (``algo.optimizer=sgd``: "Invalid value 'sgd', expected one of [adam,
rmsprop]"). They are ``StrEnum`` s, so a value still compares equal to its string (``cfg.env.kind == "atari"``) and
is written as that string in YAML, JSON and logs.
"""

from __future__ import annotations

from enum import StrEnum

__all__ = [
    "EnvKind",
    "CollectorKind",
    "LoggerKind",
    "StorageKind",
    "EvalPolicy",
    "LossFunction",
    "Optimizer",
    "Network",
    "ActionNoise",
    "Exploration",
]


class EnvKind(StrEnum):
    """How a task is built: gymnasium through TorchRL's GymWrapper, MinAtar with channel-first frames, or
    TorchRL's Atari pipeline."""

    gym = "gym"
    minatar = "minatar"
    atari = "atari"


class CollectorKind(StrEnum):
    """TorchRL's collectors: this process, worker processes (in step or as they finish), or Ray actors."""

    single = "single"
    multi_sync = "multi_sync"
    multi_async = "multi_async"
    ray = "ray"


class LoggerKind(StrEnum):
    """TorchRL's loggers."""

    csv = "csv"
    tensorboard = "tensorboard"
    wandb = "wandb"
    mlflow = "mlflow"


class StorageKind(StrEnum):
    """TorchRL's replay storages: in memory, or memory-mapped files."""

    tensor = "tensor"
    memmap = "memmap"


class EvalPolicy(StrEnum):
    """The evaluation policy: the actor's deterministic action, or that with a share ``eval.epsilon`` random."""

    deterministic = "deterministic"
    epsilon = "epsilon"


class LossFunction(StrEnum):
    """The critic's TD-error loss (TorchRL's ``loss_function``)."""

    l2 = "l2"
    smooth_l1 = "smooth_l1"
    l1 = "l1"


class Optimizer(StrEnum):
    """Adam, or PyTorch's RMSprop (MinAtar's reference DQN: centred)."""

    adam = "adam"
    rmsprop = "rmsprop"


class Network(StrEnum):
    """The torso on observations: an MLP, the Nature DQN's CNN on stacked Atari frames, or MinAtar's reference
    network on channel-first frames."""

    mlp = "mlp"
    nature_cnn = "nature_cnn"
    minatar_cnn = "minatar_cnn"


class ActionNoise(StrEnum):
    """DDPG's and TD3's collection noise: independent Gaussian, or TorchRL's Ornstein-Uhlenbeck process."""

    gaussian = "gaussian"
    ou = "ou"


class Exploration(StrEnum):
    """The SAC family's collection noise: an independent draw from the actor each step, or gSDE."""

    independent = "independent"
    gsde = "gsde"
