"""What a method is to the trainer: an object that checks its settings, builds the replay buffer, changes the
loss's target, adds loss terms, writes collected batches and closes episodes before an env reset.

A method is a dataclass: its fields are its config (``method.alpha=0.5`` on the command line), registered in
Hydra's ConfigStore under ``method/<name>``, and :func:`~torchrl_lb.trainer.methods.make_method` turns a composed config into the object.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, ClassVar

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers import Storage
from torchrl.envs import RenameTransform
from torchrl.objectives import LossModule

from torchrl_lb import DiscountedReturnToGo
from torchrl_lb._keys import STORED_ACTION_KEY
from torchrl_lb.data import HindsightReplayBuffer
from torchrl_lb.trainer.algorithms import Algorithm
from torchrl_lb.trainer.choices import EnvKind, StorageKind
from torchrl_lb.trainer.config import BufferConfig, EnvConfig, MethodConfig
from torchrl_lb.trainer.determinism import env_stochasticity
from torchrl_lb.transforms import ResettableMultiStep
from torchrl_lb.transforms.frames import StoreNextFrameOnly

__all__ = ["Method", "ExtraLoss", "make_storage", "end_episodes"]

#: An extra loss term of a batch (a scalar), added to the algorithm's losses.
ExtraLoss = Callable[[TensorDictBase], torch.Tensor]


@dataclass
class Method(MethodConfig):
    """The baseline (``method=none``): transitions sampled uniformly, the loss's own TD(0) target.

    Every other method subclasses it and overrides what it changes."""

    name: str = "none"

    #: the buffer keeps a copy of the stored action under STORED_ACTION_KEY, for a method that reads Q(s, a) or
    #: pi(a | s) of it after the loss ran (DQNLoss replaces "action" by the greedy one in what its estimator sees)
    stores_action = False
    #: the loss's TD target is bounded by what the buffer stores (``lower_bound(loss, rb, alpha=method.alpha)``, in
    #: the training script): the lb_* methods
    bounds_target: ClassVar[bool] = False

    def return_to_go(self, gamma: float, env: EnvConfig) -> DiscountedReturnToGo | None:
        """The transform that stores the discounted return-to-go with every row, for the methods that bound by it
        (the training script attaches it, after the method's own transforms); None for the others."""
        return None

    def check(self, cfg: DictConfig) -> None:
        """Refuses, before anything is built, settings this method cannot work with (the composed config)."""

    def replay_buffer(self, storage: Storage, batch_size: int, gamma: float, env: EnvConfig) -> TensorDictReplayBuffer:
        """The buffer: a plain one, with Atari's frame-saving storage transform, and the method's transforms."""
        rb = self.make_buffer(storage, batch_size, gamma, env)
        if env.kind == EnvKind.atari:
            rb.append_transform(StoreNextFrameOnly())  # each stacked observation stored once
        if self.stores_action:  # copied at sample time
            rb.append_transform(RenameTransform(["action"], [STORED_ACTION_KEY], create_copy=True))
        self.add_transforms(rb, gamma, env)
        return rb

    def make_buffer(self, storage: Storage, batch_size: int, gamma: float, env: EnvConfig) -> TensorDictReplayBuffer:
        return TensorDictReplayBuffer(storage=storage, batch_size=batch_size)

    def add_transforms(self, rb: TensorDictReplayBuffer, gamma: float, env: EnvConfig) -> None:
        """The method's own buffer transforms (after the frame and action ones)."""

    def use_termination(self, loss: LossModule, terminated_key: str | None) -> None:
        """Trains with ``env.terminated_key`` (Atari: end-of-life) as the termination of the TD target."""
        if terminated_key:
            loss.set_keys(done=terminated_key, terminated=terminated_key)

    def prepare_loss(
        self, algo: Algorithm, rb: TensorDictReplayBuffer, gamma: float, env: EnvConfig
    ) -> dict[str, ExtraLoss]:
        """Prepares ``algo.loss`` for the method: its termination key (``env.terminated_key``), its target (the
        bounded one for lb-DR, n-step, Retrace...); returns the loss terms the method adds, by name (none here)."""
        self.use_termination(algo.loss, env.terminated_key)
        return {}

    def write(self, rb: TensorDictReplayBuffer, data: TensorDictBase) -> None:
        """Stores a collected batch (``[envs, steps]``), flattened."""
        rb.extend(data.reshape(-1))

    def before_reset(self, rb: TensorDictReplayBuffer) -> None:
        """What the buffer does when the collector's envs start new episodes: on a resume, and at every save with
        ``checkpoint.reset_envs``."""
        end_episodes(rb)


def end_episodes(rb: TensorDictReplayBuffer) -> None:
    """Held-back hindsight episodes are written, unfinished returns closed as truncated, and the rows a
    MultiStepTransform holds back dropped (their n-step returns would run into the new episodes)."""
    if isinstance(rb, HindsightReplayBuffer):
        rb.end_episodes()
    for transform in rb.transform:
        if isinstance(transform, (DiscountedReturnToGo, ResettableMultiStep)):
            transform.end_episodes()


def check_return_bound(method: Method, cfg: DictConfig, alpha: float, allow_stochastic: bool) -> None:
    """Empirical returns lower-bound the optimal value only in deterministic envs: refuses a return bound on a
    stochastic one unless ``alpha < 1`` or ``allow_stochastic``."""
    if alpha < 1.0 or allow_stochastic:
        return
    reason = env_stochasticity(cfg.env)
    if reason:
        raise ValueError(
            f"method={method.name} bounds the target with the return actually experienced, which lower-bounds "
            f"the value only in a deterministic env, but {reason}: a lucky return would over-estimate the value "
            "(paper, Appendix A.6). Use a deterministic env (e.g. <Game>NoFrameskip-v4, "
            "env.repeat_action_probability=0), method.alpha < 1, or method.allow_stochastic=true to accept the bias."
        )


def check_alpha(method: Method, alpha: float) -> None:
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"method.alpha must be in [0, 1], got {alpha}.")


def make_return_to_go(gamma: float, reward_floor: float | None, env: EnvConfig) -> DiscountedReturnToGo:
    """The discounted return-to-go of the rows as stored (after n-step ones, when attached after them), with the
    env's termination (Atari: a life loss ends the return) and worst reward."""
    terminated = env.terminated_key or "terminated"
    return DiscountedReturnToGo(gamma, reward_floor=reward_floor, terminated_key=("next", terminated))


def make_storage(buffer: BufferConfig, size: int) -> Storage:
    """TorchRL's storage of ``buffer.storage``: in memory, or memory-mapped files under ``buffer.scratch_dir``."""
    if StorageKind(buffer.storage) is StorageKind.tensor:
        return LazyTensorStorage(size)
    return LazyMemmapStorage(size, scratch_dir=buffer.scratch_dir)
