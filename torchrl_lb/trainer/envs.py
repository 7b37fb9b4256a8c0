"""Environment factory: gymnasium tasks through TorchRL's GymWrapper, with the transforms the trainer relies on."""

from __future__ import annotations

import importlib
from functools import partial
from typing import Callable

import gymnasium as gym
import numpy as np
import torch

from torchrl.data import Bounded, Categorical, OneHot
from torchrl.envs import (
    Compose,
    DoubleToFloat,
    EnvBase,
    GymWrapper,
    InitTracker,
    RewardSum,
    SerialEnv,
    StepCounter,
    TransformedEnv,
)
from torchrl.envs.libs.gym import default_info_dict_reader

from torchrl_lb.envs import EpisodicGoalWrapper
from torchrl_lb.envs.atari import make_atari_env
from torchrl_lb.trainer.choices import EnvKind
from torchrl_lb.trainer.config import EnvConfig

__all__ = ["env_factory", "goal_reward_fn", "is_discrete"]


def _gym_make(
    name: str,
    max_episode_steps: int | None,
    gym_module: str | None,
    episodic: bool,
    make_kwargs: tuple = (),
    kind: EnvKind = EnvKind.gym,
) -> gym.Env:
    """The gymnasium env, after importing the package that registers it, made episodic if asked (``kind:
    minatar``: MinAtar's, with channel-first float frames)."""
    if gym_module:
        gym.register_envs(importlib.import_module(gym_module))
    kwargs = dict(make_kwargs)
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    if kind == EnvKind.minatar:
        from torchrl_lb.envs.minatar import make

        return make(name, **kwargs)
    env = gym.make(name, **kwargs)
    return EpisodicGoalWrapper(env) if episodic else env


def _make_one(
    name: str,
    max_episode_steps: int | None,
    info_keys: tuple[str, ...] = (),
    gym_module: str | None = None,
    episodic: bool = False,
    make_kwargs: tuple = (),
    kind: EnvKind = EnvKind.gym,
) -> EnvBase:
    env = GymWrapper(_gym_make(name, max_episode_steps, gym_module, episodic, make_kwargs, kind), device="cpu")
    if info_keys:  # e.g. ("is_success",): written to the "next" entries, where evaluation reads success
        env.set_info_dict_reader(default_info_dict_reader(list(info_keys)))
    return TransformedEnv(
        env,
        # InitTracker marks episode starts (DiscountedReturnToGo never stitches across them); RewardSum gives
        # the training return; StepCounter the episode length.
        Compose(DoubleToFloat(), InitTracker(), StepCounter(), RewardSum()),
    )


def env_factory(env_cfg: EnvConfig, num_envs: int = 1, *, evaluation: bool = False) -> Callable[[], EnvBase]:
    """A picklable callable building the task, batched over ``num_envs`` in one process if more than one.

    ``env_cfg.info_keys`` names entries of the gym ``info`` dict to expose (``is_success`` for goal tasks);
    ``env_cfg.gym_module`` is imported first to register the env (``gymnasium_robotics``); a goal env with
    ``episodic: true`` terminates at success (:class:`~torchrl_lb.envs.EpisodicGoalWrapper`). ``kind: atari``
    builds :func:`~torchrl_lb.envs.atari.make_atari_env` (rewards clipped by ``clip_rewards``, except with
    ``evaluation``, which scores the game); ``kind: minatar`` builds :func:`~torchrl_lb.envs.minatar.make`.
    """
    if env_cfg.kind == EnvKind.atari:  # evaluation scores the game: no reward clipping
        make = partial(
            make_atari_env,
            env_cfg.name,
            frame_skip=env_cfg.frame_skip,
            clip_rewards=env_cfg.clip_rewards and not evaluation,
            repeat_action_probability=env_cfg.repeat_action_probability,
        )
        return make if num_envs == 1 else partial(SerialEnv, num_envs, make)
    make = partial(
        _make_one,
        env_cfg.name,
        env_cfg.max_episode_steps,
        tuple(env_cfg.info_keys),
        env_cfg.gym_module,
        env_cfg.goal_env and env_cfg.episodic,
        _make_kwargs(env_cfg),
        env_cfg.kind,
    )
    return make if num_envs == 1 else partial(SerialEnv, num_envs, make)


def _make_kwargs(env_cfg: EnvConfig) -> tuple:
    """``env.make_kwargs`` (extra ``gymnasium.make`` arguments, e.g. a Pioneer backend), hashable."""
    return tuple(sorted(dict(env_cfg.make_kwargs).items()))


def goal_reward_fn(env_cfg: EnvConfig) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
    """The goal env's own vectorised ``compute_reward(achieved, desired, info)``, on tensors."""
    env = _gym_make(env_cfg.name, None, env_cfg.gym_module, False, _make_kwargs(env_cfg))
    unwrapped = env.unwrapped
    if not hasattr(unwrapped, "compute_reward"):
        raise ValueError(f"{env_cfg.name} has no compute_reward: it is not a goal env.")
    env.close()  # compute_reward is arithmetic on goals: the simulator is not needed
    return partial(_tensor_reward, unwrapped.compute_reward)


def _tensor_reward(compute_reward, achieved: torch.Tensor, desired: torch.Tensor) -> torch.Tensor:
    shape = achieved.shape[:-1]
    flat_achieved = achieved.reshape(-1, achieved.shape[-1]).numpy()
    reward = compute_reward(flat_achieved, desired.reshape(-1, desired.shape[-1]).numpy(), None)
    return torch.as_tensor(np.asarray(reward), dtype=torch.float32).reshape(shape)


def is_discrete(env: EnvBase) -> bool:
    spec = env.action_spec
    if isinstance(spec, (OneHot, Categorical)):
        return True
    if isinstance(spec, Bounded):
        return False
    raise TypeError(f"Unsupported action spec {type(spec).__name__}.")
