"""The related methods of the paper's Appendix A.5 and Section 4.2, as baselines built from TorchRL's pieces
where they exist: TD(lambda), Retrace and optimality tightening on sampled sub-trajectories, and a penalty on Q
below the stored return (``q_lb``: the value bounded, not the target)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.data import Bounded, SliceSampler, TensorDictReplayBuffer
from torchrl.data.replay_buffers import Storage
from torchrl.modules import ProbabilisticActor
from torchrl.objectives import DQNLoss, LossModule, ValueEstimators

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo
from torchrl_lb.objectives.install import install_estimator
from torchrl_lb.objectives.retrace import BEHAVIOUR_LOG_PROB_KEY, RetraceEstimator
from torchrl_lb.objectives.tightening import OptimalityTighteningEstimator, value_bound_penalty
from torchrl_lb.trainer.algorithms import Algorithm, stored_action
from torchrl_lb.trainer.config import ALGORITHM_CONFIGS, EnvConfig, algorithm_type
from torchrl_lb.trainer.ranges import POSITIVE_INT, UNIT, Range, knob
from torchrl_lb.trainer.methods.base import ExtraLoss, Method, check_return_bound, make_return_to_go

__all__ = [
    "Sequences",
    "TDLambda",
    "Retrace",
    "OptTight",
    "QLB",
    "sequence_sampler",
    "recording_actor",
    "target_log_prob",
    "target_taken_value",
    "TRAJ_KEY",
    "STEP_COUNT_KEY",
]

#: The collector's trajectory ids (a new one per episode) and the env's ``StepCounter``: what orders the rows of a
#: trajectory for sub-trajectory sampling.
TRAJ_KEY = ("collector", "traj_ids")
STEP_COUNT_KEY = "step_count"


def sequence_sampler(slice_len: int) -> SliceSampler:
    """Samples whole slices of ``slice_len`` consecutive steps of one trajectory, in time order.

    The loop writes each collector batch flattened env by env, so a trajectory's rows lie in chunks of
    ``frames_per_batch / num_envs`` rows, interleaved with the other envs' and continued by later writes.
    ``fragmented=True`` orders the stored rows by trajectory id (``("collector", "traj_ids")``, a new one per
    episode) and step (the env's ``StepCounter``), so a slice may span chunks but never an episode end (the next
    episode has another id), nor a gap left where the ring buffer overwrote the oldest rows. Episodes shorter
    than ``slice_len`` are never sampled (``strict_length``). The sampler flags each slice's last row
    ``truncated`` (and ``done``), which ends every multi-step target there.
    """
    if slice_len < 1:
        raise ValueError(f"slice_len must be positive, got {slice_len}.")
    return SliceSampler(
        slice_len=slice_len, traj_key=TRAJ_KEY, step_key=STEP_COUNT_KEY, fragmented=True, strict_length=True
    )


@dataclass
class Sequences(Method):
    """Batches of whole sub-trajectories of ``slice_len`` steps (the base of the multi-step-target methods)."""

    slice_len: int = knob(3, POSITIVE_INT)

    def check(self, cfg: DictConfig) -> None:
        if OmegaConf.select(cfg, "algo.target_range", default=None) is not None:
            raise ValueError(
                f"method={self.name} replaces the TD(0) target by a multi-step one, which does not clamp "
                "to algo.target_range: set algo.target_range=null with it."
            )
        if not 1 <= self.slice_len <= cfg.algo.batch_size:
            raise ValueError(
                f"method.slice_len must be in [1, algo.batch_size={cfg.algo.batch_size}], got {self.slice_len}."
            )

    def make_buffer(self, storage: Storage, batch_size: int, gamma: float, env: EnvConfig) -> TensorDictReplayBuffer:
        return TensorDictReplayBuffer(
            storage=storage,
            batch_size=(batch_size // self.slice_len) * self.slice_len,
            sampler=sequence_sampler(self.slice_len),
        )

    def use_termination(self, loss: LossModule, terminated_key: str | None) -> None:
        """A multi-step target keeps ``done`` too, where the sampler marks the end of each slice."""
        if terminated_key:
            loss.set_keys(terminated=terminated_key)


@dataclass
class TDLambda(Sequences):
    """TD(lambda) targets (TorchRL's TDLambdaEstimator); each row looks ahead to the end of its slice. The paper's
    best: 3 steps, lambda 0.95 (Appendix A.5.1)."""

    name: str = "td_lambda"
    lmbda: float = knob(0.95, UNIT)

    def check(self, cfg: DictConfig) -> None:
        super().check(cfg)
        if not algorithm_type(cfg.algo).critics_readable:
            raise ValueError(
                f"method=td_lambda is checked with {', '.join(_with('critics_readable'))}, not "
                f"{cfg.algo.name}, whose loss computes its next values its own way (REDQ: a random pair "
                "of critics, on a selection of the batch; CrossQ: online critics, jointly with (s, a))."
            )
        if cfg.env.terminated_key:
            raise ValueError(
                f"method=td_lambda does not support env.terminated_key ({cfg.env.terminated_key}): "
                "TorchRL's TD(lambda) carries the return on across a row that is terminated but not "
                "done (a life loss), and the sampler marks slice ends in 'done'. Use retrace or "
                "opt_tight, which stop at either."
            )

    def prepare_loss(
        self, algo: Algorithm, rb: TensorDictReplayBuffer, gamma: float, env: EnvConfig
    ) -> dict[str, ExtraLoss]:
        self.use_termination(algo.loss, env.terminated_key)
        algo.loss.make_value_estimator(ValueEstimators.TDLambda, gamma=gamma, lmbda=self.lmbda)
        return {}


def _with(capability: str) -> list[str]:
    """The algorithms that have ``capability`` (a class attribute of their config), for the messages."""
    return [name for name, config in ALGORITHM_CONFIGS.items() if getattr(config, capability)]


def check_reads_critics(method: str, algo: DictConfig) -> None:
    """Refuses a method that reads the critics itself with an algorithm whose critics it would misread."""
    if not algorithm_type(algo).critics_readable:
        raise ValueError(
            f"method={method} reads the loss's critics itself, which is wired for "
            f"{', '.join(_with('critics_readable'))}, not {algo.name}: REDQ's target is the min over a "
            "random pair of its critics and CrossQ has no target networks (and batch-renormalised "
            "critics)."
        )


@dataclass
class Retrace(Sequences):
    """Retrace (Munos et al., 2016): traces ``c = lmbda * min(1, pi / mu)``, ``mu`` stored at collection. DQN's
    greedy target policy makes ``c = lmbda`` on greedy actions, 0 otherwise; SAC and discrete SAC store log mu."""

    name: str = "retrace"
    lmbda: float = knob(0.95, UNIT)

    stores_action = True

    def check(self, cfg: DictConfig) -> None:
        super().check(cfg)
        check_reads_critics(self.name, cfg.algo)
        if not algorithm_type(cfg.algo).target_policy_has_density:
            retrace = [name for name in _with("target_policy_has_density") if name in _with("critics_readable")]
            raise ValueError(
                f"method=retrace needs a target policy with a log-probability ({', '.join(retrace)}); "
                f"{cfg.algo.name}'s deterministic actor has density 0 at a stored continuous action, so "
                "every trace would be 0 (the one-step target)."
            )

    def prepare_loss(
        self, algo: Algorithm, rb: TensorDictReplayBuffer, gamma: float, env: EnvConfig
    ) -> dict[str, ExtraLoss]:
        self.use_termination(algo.loss, env.terminated_key)
        self._random_log_prob = None
        if isinstance(algo.exploration_policy, ProbabilisticActor):  # it records log mu of what it samples
            algo.exploration_policy = recording_actor(algo.exploration_policy)
            self._random_log_prob = _uniform_log_prob(algo.exploration_policy.spec["action"])
        install_estimator(
            algo.loss,
            RetraceEstimator,
            lmbda=self.lmbda,
            slice_len=self.slice_len,
            taken_value=target_taken_value(algo),
            log_prob=target_log_prob(algo),
        )
        return {}

    def write(self, rb: TensorDictReplayBuffer, data: TensorDictBase) -> None:
        """Gives the uniformly random actions of the first frames their ``log mu`` (the random policy writes none)."""
        if BEHAVIOUR_LOG_PROB_KEY not in data.keys() and self._random_log_prob is not None:
            data.set(BEHAVIOUR_LOG_PROB_KEY, torch.full(data.shape, self._random_log_prob))
        super().write(rb, data)


@dataclass
class OptTight(Sequences):
    """He et al. (2016): the TD loss plus ``coef * (relu(L - Q)^2 + relu(Q - U)^2)``, with ``L`` and ``U`` the
    bootstrapped bounds from the 2- to (n_steps + 1)-step returns after and before each row, on sub-trajectories
    of ``slice_len = 2 n_steps + 3``. Their K = 4 and penalty 4 (paper, Appendix A.5.2)."""

    name: str = "opt_tight"
    n_steps: int = knob(4, POSITIVE_INT)
    slice_len: int = knob(11, POSITIVE_INT)
    coef: float = knob(4.0, Range(0.0))

    stores_action = True

    def check(self, cfg: DictConfig) -> None:
        super().check(cfg)
        check_reads_critics(self.name, cfg.algo)
        if self.n_steps < 1:
            raise ValueError(f"method.n_steps must be positive, got {self.n_steps}.")

    def prepare_loss(
        self, algo: Algorithm, rb: TensorDictReplayBuffer, gamma: float, env: EnvConfig
    ) -> dict[str, ExtraLoss]:
        self.use_termination(algo.loss, env.terminated_key)
        install_estimator(
            algo.loss,
            OptimalityTighteningEstimator,
            n_steps=self.n_steps,
            slice_len=self.slice_len,
            taken_value=target_taken_value(algo),
        )
        estimator, coef = algo.loss.value_estimator, self.coef

        def tightening(batch: TensorDictBase) -> torch.Tensor:
            return value_bound_penalty(algo.taken_values(batch), *estimator.bounds, coef=coef)

        return {"loss_tightening": tightening}


@dataclass
class QLB(Method):
    """Self-imitation style (Oh et al., 2018): the TD loss plus ``coef * relu(f - Q)^2`` with ``f`` the stored
    discounted return; an over-estimating Q gets no push back from it (paper, Section 4.2)."""

    name: str = "q_lb"
    coef: float = knob(1.0, Range(0.0))
    reward_floor: Optional[float] = "${oc.select:env.reward_floor,null}"
    allow_stochastic: bool = False

    stores_action = True

    def check(self, cfg: DictConfig) -> None:
        check_reads_critics(self.name, cfg.algo)
        check_return_bound(self, cfg, 1.0, self.allow_stochastic)

    def return_to_go(self, gamma: float, env: EnvConfig) -> DiscountedReturnToGo:
        return make_return_to_go(gamma, self.reward_floor, env)

    def prepare_loss(
        self, algo: Algorithm, rb: TensorDictReplayBuffer, gamma: float, env: EnvConfig
    ) -> dict[str, ExtraLoss]:
        self.use_termination(algo.loss, env.terminated_key)
        coef = self.coef

        def value_lower_bound(batch: TensorDictBase) -> torch.Tensor:
            return value_bound_penalty(algo.taken_values(batch), lower=batch[LOWER_BOUND_KEY], coef=coef)

        return {"loss_value_lower_bound": value_lower_bound}


def target_taken_value(algo: Algorithm) -> ExtraLoss:
    """``Q'(s, a)`` of the stored actions: the target critic, the smaller of two (as TD3's and SAC's targets)."""

    def taken_value(batch: TensorDictBase) -> torch.Tensor:
        return algo.taken_values(batch, target=True).amin(0)

    return taken_value


def target_log_prob(algo: Algorithm) -> Callable[[TensorDictBase], torch.Tensor]:
    """``log pi(a | s)`` of the stored actions under the target policy of the loss's TD target: DQN's greedy one
    (0 for the greedy action, ``-inf`` for the others), or the stochastic actor's density."""
    if isinstance(algo.loss, DQNLoss):
        return _greedy_log_prob(algo.policy, algo.loss)
    actor = algo.policy

    def log_prob(batch: TensorDictBase) -> torch.Tensor:
        return actor.get_dist(batch.select(*actor.in_keys).clone()).log_prob(stored_action(batch))

    return log_prob


def _greedy_log_prob(actor, loss: DQNLoss) -> Callable[[TensorDictBase], torch.Tensor]:
    """The policy is greedy in the online network for double DQN, in the target network otherwise (``max_a Q'``)."""

    def log_prob(batch: TensorDictBase) -> torch.Tensor:
        inputs = batch.select(*actor.in_keys).clone()
        if loss.double_dqn:
            greedy = actor(inputs)["action"]
        else:
            with loss.target_value_network_params.to_module(actor):
                greedy = actor(inputs)["action"]
        return torch.where((greedy * stored_action(batch)).sum(-1) > 0.5, 0.0, -torch.inf)

    return log_prob


def recording_actor(actor: ProbabilisticActor) -> ProbabilisticActor:
    """The same networks as ``actor``, also writing ``log mu(a | s)`` of the action they sample under
    :data:`~torchrl_lb.objectives.retrace.BEHAVIOUR_LOG_PROB_KEY` (Retrace's behaviour probabilities)."""
    return ProbabilisticActor(
        actor.module[0],
        in_keys=actor.module[1].in_keys,
        spec=actor.spec["action"],
        distribution_class=actor.module[1].distribution_class,
        distribution_kwargs=actor.module[1].distribution_kwargs,
        return_log_prob=True,
        log_prob_key=BEHAVIOUR_LOG_PROB_KEY,
    )


def _uniform_log_prob(spec) -> float:
    """``log mu`` of a uniformly random action (the first frames'): over a box, or over the discrete actions."""
    if isinstance(spec, Bounded):
        return -float(torch.log(spec.space.high - spec.space.low).sum())
    return -math.log(spec.shape[-1])
