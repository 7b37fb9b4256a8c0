"""Atari as in the paper (Sections 5.1.1, A.3): deterministic ALE, 4-frame action repeat, 84x84 grey frames, the
last 4 stacked (stored as uint8; networks scale them to [-1, 1]), optional reward clipping, and the life-loss
signal that training treats as termination (for the TD target and the stored return alike).

Everything is TorchRL's: ``GymEnv(..., frame_skip=4)`` on a ``NoFrameskip-v4`` game (sticky actions off),
``ToTensorImage``, ``GrayScale``, ``Resize``, ``CatFrames``, ``EndOfLifeTransform``, ``RewardClipping``.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from torchrl.envs import (
    CatFrames,
    Compose,
    EndOfLifeTransform,
    EnvBase,
    GrayScale,
    GymEnv,
    InitTracker,
    Resize,
    RewardClipping,
    RewardSum,
    StepCounter,
    ToTensorImage,
    TransformedEnv,
)

__all__ = ["make_atari_env", "END_OF_LIFE_KEY", "FRAMES", "SIZE", "repeat_action_probability"]

#: Written by EndOfLifeTransform: True on the step a life is lost (and at game over).
END_OF_LIFE_KEY = "end-of-life"
FRAMES, SIZE = 4, 84


def _register() -> None:
    import ale_py

    gym.register_envs(ale_py)


def repeat_action_probability(name: str, **make_kwargs) -> float:
    """The env's sticky-action probability (0 for ``NoFrameskip-v4``, 0.25 for ``ALE/*-v5``)."""
    _register()
    kwargs = dict(gym.spec(name).kwargs)
    kwargs.update(make_kwargs)
    return float(kwargs.get("repeat_action_probability", 0.0))


def make_atari_env(
    name: str,
    *,
    frame_skip: int = 4,
    clip_rewards: bool = True,
    repeat_action_probability: float | None = None,
) -> EnvBase:
    """The paper's Atari env: ``name`` is a gymnasium id such as ``"BreakoutNoFrameskip-v4"``.

    ``pixels`` is ``[4, 84, 84]`` uint8 (oldest frame first); ``("next", "end-of-life")`` marks life losses.
    ``episode_reward`` sums the unclipped game score; with ``clip_rewards`` the reward is clipped to [-1, 1].
    """
    _register()
    kwargs = {} if repeat_action_probability is None else {"repeat_action_probability": repeat_action_probability}
    base = GymEnv(name, frame_skip=frame_skip, device="cpu", **kwargs)
    transforms = [
        ToTensorImage(from_int=False, dtype=torch.uint8),  # HWC -> CHW, kept as uint8
        GrayScale(),
        Resize(SIZE, SIZE),
        CatFrames(FRAMES, dim=-3),
        EndOfLifeTransform(eol_key=END_OF_LIFE_KEY),
        InitTracker(),
        StepCounter(),
        RewardSum(),  # the game score, before clipping
    ]
    if clip_rewards:
        transforms.append(RewardClipping(-1.0, 1.0))
    return TransformedEnv(base, Compose(*transforms))
