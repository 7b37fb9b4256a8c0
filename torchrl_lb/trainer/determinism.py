"""Whether an env's transitions are random: the returns actually experienced lower-bound the optimal value only
in a deterministic env, so the return bound (lb_dr) is refused on a stochastic one."""

from __future__ import annotations

import importlib
import inspect
from typing import Any

from omegaconf import DictConfig

from torchrl_lb.trainer.choices import EnvKind

__all__ = ["env_stochasticity"]


def env_stochasticity(env_cfg: DictConfig) -> str | None:
    """Why the env's transitions are random (None if nothing is known to make them so): ``env.stochastic``,
    sticky actions or a random frame skip (ALE), slippery or rainy toy-text tasks, LunarLander's engine
    dispersion, Blackjack's cards. Random initial states are fine: a return from a state is still achievable
    from it."""
    if env_cfg.stochastic:
        return "env.stochastic is set"
    made = _env_kwargs(env_cfg)
    if made is None:
        return None
    kwargs, entry = made
    name = env_cfg.name
    sticky = kwargs.get("repeat_action_probability", 0.0) or 0.0
    if env_cfg.kind == EnvKind.minatar:  # MinAtar's Environment takes it through **kwargs: its default is not visible
        from torchrl_lb.envs.minatar import STICKY_ACTION_DEFAULT

        sticky = kwargs.get("sticky_action_prob", STICKY_ACTION_DEFAULT) or 0.0
    if sticky > 0:
        return f"{name} repeats the previous action with probability {sticky} (sticky actions)"
    frameskip = kwargs.get("frameskip")
    if isinstance(frameskip, (tuple, list)):
        low, high = frameskip
        return f"{name} skips a random {low} to {high - 1} frames per step (frameskip={tuple(frameskip)})"
    for flag in ("is_slippery", "is_rainy", "fickle_passenger"):
        if kwargs.get(flag):
            return f"{name} has {flag}=True (random moves)"
    if entry.endswith(":LunarLander"):
        return f"{name} disperses every engine impulse at random (and may blow wind)"
    if entry.endswith(":BlackjackEnv"):
        return f"{name} deals cards at random"
    return None


def _env_kwargs(env_cfg: DictConfig) -> tuple[dict, str] | None:
    """The kwargs the env is made with (its constructor's defaults, its registration's, then the config's), and
    its entry point; None if the id is not registered (the env factory will say so)."""
    import gymnasium as gym

    try:
        if env_cfg.kind == EnvKind.atari:
            gym.register_envs(importlib.import_module("ale_py"))
        elif env_cfg.kind == EnvKind.minatar:
            from torchrl_lb.envs.minatar import register

            register()
        elif env_cfg.gym_module:
            gym.register_envs(importlib.import_module(env_cfg.gym_module))
        spec = gym.spec(env_cfg.name)
    except (gym.error.Error, ImportError):
        return None
    kwargs = _constructor_defaults(spec.entry_point)
    kwargs.update(spec.kwargs)
    kwargs.update(dict(env_cfg.make_kwargs))
    if env_cfg.repeat_action_probability is not None:
        kwargs["repeat_action_probability"] = env_cfg.repeat_action_probability
    return kwargs, str(spec.entry_point)


def _constructor_defaults(entry_point: Any) -> dict:
    """The default arguments of the env class behind ``entry_point`` (FrozenLake is slippery by default)."""
    from gymnasium.envs.registration import load_env_creator

    try:
        creator = load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point
        parameters = inspect.signature(creator).parameters.values()
    except Exception:  # noqa: BLE001 - e.g. Box2D missing: the env factory reports it; judge by the id alone
        return {}
    return {p.name: p.default for p in parameters if p.default is not inspect.Parameter.empty}
