"""The paper's methods, and the n-step baselines: ``lb_dr`` bounds the target with the stored discounted return,
``her`` relabels goals, ``lb_gd`` bounds relabelled rows by the goal distance, ``lb_dr_gd`` does both;
``nstep`` stores n-step transitions (TorchRL's MultiStepTransform), ``nstep_lb_dr`` bounds their target."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Optional

from omegaconf import DictConfig
from tensordict import TensorDictBase
from torchrl.data import TensorDictReplayBuffer
from torchrl.data.replay_buffers import Storage

from torchrl_lb import DiscountedReturnToGo
from torchrl_lb.data import HindsightReplayBuffer
from torchrl_lb.trainer.algorithms import Algorithm
from torchrl_lb.trainer.choices import CollectorKind, EnvKind
from torchrl_lb.trainer.config import EnvConfig, algorithm_type
from torchrl_lb.trainer.ranges import POSITIVE_INT, UNIT, knob
from torchrl_lb.trainer.envs import goal_reward_fn
from torchrl_lb.trainer.methods.base import (
    ExtraLoss,
    Method,
    check_alpha,
    check_return_bound,
    make_return_to_go,
)
from torchrl_lb.transforms import N_STEP_TERMINATED_KEY, multi_step_transforms

__all__ = ["LBDR", "HER", "LBGD", "LBDRGD", "NStep", "NStepLBDR"]

_REWARD_FLOOR = "${oc.select:env.reward_floor,null}"  # the env's worst reward, if it declares one


@dataclass
class LBDR(Method):
    """lb-DR: ``y <- (1 - alpha) y + alpha max(f, y)`` with ``f`` the stored discounted return-to-go."""

    name: str = "lb_dr"
    alpha: float = knob(1.0, UNIT)
    bounds_target: ClassVar[bool] = True
    reward_floor: Optional[float] = _REWARD_FLOOR  # bounds the tail of a truncated episode
    allow_stochastic: bool = False  # accept the bias of a return bound on a stochastic env

    def check(self, cfg: DictConfig) -> None:
        check_alpha(self, self.alpha)
        check_return_bound(self, cfg, self.alpha, self.allow_stochastic)

    def return_to_go(self, gamma: float, env: EnvConfig) -> DiscountedReturnToGo:
        return make_return_to_go(gamma, self.reward_floor, env)


@dataclass
class HER(Method):
    """HER: a share ``her_ratio`` of each batch gets a future achieved goal (no bound)."""

    name: str = "her"
    her_ratio: float = knob(0.8, UNIT)

    def check(self, cfg: DictConfig) -> None:
        if not cfg.env.goal_env:
            raise ValueError(f"method={self.name} needs a goal-conditioned env; {cfg.env.name} is not one.")
        if cfg.collector.kind == CollectorKind.multi_async or (
            cfg.collector.kind == CollectorKind.ray and not cfg.collector.sync
        ):
            raise ValueError(
                f"method={self.name} needs every env in every batch (collector=single, multi_sync, or ray "
                "with collector.sync=true): its hindsight buffer closes a trajectory missing from a "
                "batch, so batches of one worker at a time would cut the other workers' episodes."
            )

    def make_buffer(self, storage: Storage, batch_size: int, gamma: float, env: EnvConfig) -> TensorDictReplayBuffer:
        return self.relabelling_buffer(storage, batch_size, gamma, env, goal_bound=False, tight=False)

    def relabelling_buffer(
        self, storage: Storage, batch_size: int, gamma: float, env: EnvConfig, *, goal_bound: bool, tight: bool
    ) -> HindsightReplayBuffer:
        return HindsightReplayBuffer(
            goal_reward_fn(env),
            gamma,
            her_ratio=self.her_ratio,
            goal_bound=goal_bound,
            tight=tight,
            episodic=env.episodic,
            storage=storage,
            batch_size=batch_size,
        )


@dataclass
class LBGD(HER):
    """HER + the goal-distance bound on relabelled rows: ``f = -(1 - gamma^d) / (1 - gamma)``."""

    name: str = "lb_gd"
    alpha: float = knob(1.0, UNIT)
    bounds_target: ClassVar[bool] = True
    tight: bool = False  # true: the first step k <= d at which the stored trajectory already reaches the new goal

    def check(self, cfg: DictConfig) -> None:
        super().check(cfg)
        if not cfg.env.episodic:
            raise ValueError(
                f"method={self.name} needs an episodic goal env (env.episodic=true): the goal bound "
                "assumes the episode ends when the goal is reached."
            )
        check_alpha(self, self.alpha)

    def make_buffer(self, storage: Storage, batch_size: int, gamma: float, env: EnvConfig) -> TensorDictReplayBuffer:
        return self.relabelling_buffer(storage, batch_size, gamma, env, goal_bound=True, tight=self.tight)


@dataclass
class LBDRGD(LBGD):
    """HER + both bounds: the return-to-go on rows that keep their goal, the goal-distance bound on relabelled
    ones (the stored return belongs to the original goal)."""

    name: str = "lb_dr_gd"
    reward_floor: Optional[float] = None
    allow_stochastic: bool = False

    def check(self, cfg: DictConfig) -> None:
        super().check(cfg)
        check_return_bound(self, cfg, self.alpha, self.allow_stochastic)

    def return_to_go(self, gamma: float, env: EnvConfig) -> DiscountedReturnToGo:
        return make_return_to_go(gamma, self.reward_floor, env)


@dataclass
class NStep(Method):
    """n-step transitions: ``y = sum_{k<n} gamma^k r_{t+k} + gamma^n Q'(s_{t+n})``, uncorrected off-policy (the
    stored actions after ``t`` were the behaviour policy's; paper, Appendix A.5.1)."""

    name: str = "nstep"
    n_steps: int = knob(3, POSITIVE_INT)

    def check(self, cfg: DictConfig) -> None:
        if cfg.collector.kind not in (CollectorKind.single, CollectorKind.multi_sync):
            raise ValueError(
                f"method={self.name} needs collector=single or multi_sync: MultiStepTransform joins "
                "each batch to the previous one env by env, which batches from alternating workers break."
            )
        if cfg.env.kind == EnvKind.atari:
            raise ValueError(
                f"method={self.name} is not supported on Atari: n-step next observations are not the "
                "current stack shifted by one frame, which the frame-saving storage needs."
            )
        if not algorithm_type(cfg.algo).reads_n_step_discount:
            raise ValueError(
                f"method={self.name} does not work with algo={cfg.algo.name}: its TorchRL loss drops "
                "steps_to_next_obs before its target, so it would discount n-step rows by gamma instead "
                "of gamma ** n."
            )

    def add_transforms(self, rb: TensorDictReplayBuffer, gamma: float, env: EnvConfig) -> None:
        # n-step rows, then flattened (a Compose inverts in reverse)
        for transform in multi_step_transforms(self.n_steps, gamma, terminated_key=env.terminated_key or "terminated"):
            rb.append_transform(transform)

    def prepare_loss(
        self, algo: Algorithm, rb: TensorDictReplayBuffer, gamma: float, env: EnvConfig
    ) -> dict[str, ExtraLoss]:
        self.use_termination(algo.loss, env.terminated_key)
        algo.loss.set_keys(terminated=N_STEP_TERMINATED_KEY)  # is the n-step next observation terminal
        return {}

    def write(self, rb: TensorDictReplayBuffer, data: TensorDictBase) -> None:
        rb.extend(data)  # MultiStepTransform needs the time dimension


@dataclass
class NStepLBDR(NStep):
    """n-step targets lower bounded by the stored discounted return (lb-DR on top of MultiStepTransform)."""

    name: str = "nstep_lb_dr"
    alpha: float = knob(1.0, UNIT)
    bounds_target: ClassVar[bool] = True
    reward_floor: Optional[float] = _REWARD_FLOOR
    allow_stochastic: bool = False

    def check(self, cfg: DictConfig) -> None:
        check_alpha(self, self.alpha)
        super().check(cfg)
        check_return_bound(self, cfg, self.alpha, self.allow_stochastic)

    def return_to_go(self, gamma: float, env: EnvConfig) -> DiscountedReturnToGo:
        return make_return_to_go(  # attached after the n-step transforms: of the rows as stored
            gamma, self.reward_floor, env
        )
