"""Environment factory: gymnasium tasks through TorchRL's GymEnv, with the transforms the trainer relies on."""
from __future__ import annotations

from functools import partial
from typing import Callable

from omegaconf import DictConfig
from torchrl.data import Bounded, Categorical, OneHot
from torchrl.envs import (
    Compose,
    DoubleToFloat,
    EnvBase,
    GymEnv,
    InitTracker,
    RewardSum,
    SerialEnv,
    StepCounter,
    TransformedEnv,
)
from torchrl.envs.libs.gym import default_info_dict_reader

__all__ = ["env_factory", "is_discrete"]


def _make_one(name: str, max_episode_steps: int | None, info_keys: tuple[str, ...] = ()) -> EnvBase:
    kwargs = {} if max_episode_steps is None else {"max_episode_steps": int(max_episode_steps)}
    env = GymEnv(name, device="cpu", **kwargs)
    if info_keys:  # e.g. ("is_success",): written to the "next" entries, where evaluation reads success
        env.set_info_dict_reader(default_info_dict_reader(list(info_keys)))
    return TransformedEnv(
        env,
        # InitTracker marks episode starts (DiscountedReturnToGo never stitches across them); RewardSum gives
        # the training return; StepCounter the episode length.
        Compose(DoubleToFloat(), InitTracker(), StepCounter(), RewardSum()),
    )


def env_factory(env_cfg: DictConfig, num_envs: int = 1) -> Callable[[], EnvBase]:
    """A picklable callable building the task, batched over ``num_envs`` in one process if more than one.

    ``env_cfg.info_keys`` names entries of the gym ``info`` dict to expose (``is_success`` for goal tasks).
    """
    make = partial(_make_one, env_cfg.name, env_cfg.get("max_episode_steps"), tuple(env_cfg.get("info_keys") or ()))
    return make if num_envs == 1 else partial(SerialEnv, num_envs, make)


def is_discrete(env: EnvBase) -> bool:
    spec = env.action_spec
    if isinstance(spec, (OneHot, Categorical)):
        return True
    if isinstance(spec, Bounded):
        return False
    raise TypeError(f"Unsupported action spec {type(spec).__name__}.")
