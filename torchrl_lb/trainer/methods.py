"""The methods a run can use (``method=...``): what each one stores, how it samples, what it changes in the loss.

The paper's methods bound the target (``lb_dr``, ``lb_gd``, ``lb_dr_gd``, next to the baselines ``none`` and
``her``). The related methods of its Appendix A.5 and Section 4.2 are here as baselines built from TorchRL's own
pieces where they exist:

* ``nstep``: n-step transitions (TorchRL's :class:`~torchrl.envs.MultiStepTransform`); ``nstep_lb_dr`` bounds
  their target with the stored return as well;
* ``td_lambda``: TD(lambda) targets (TorchRL's :class:`~torchrl.objectives.value.TDLambdaEstimator`) on sampled
  sub-trajectories (TorchRL's :class:`~torchrl.data.replay_buffers.SliceSampler`);
* ``retrace``: Retrace targets (:class:`~torchrl_lb.objectives.retrace.RetraceEstimator`) on sub-trajectories;
* ``opt_tight``: He et al.'s optimality tightening, a penalty on Q outside n-step bounds;
* ``q_lb``: self-imitation style, a penalty on Q below the stored return (the value bounded, not the target).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, SliceSampler, TensorDictReplayBuffer
from torchrl.envs import RenameTransform
from torchrl.objectives import ValueEstimators

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo, lower_bound
from torchrl_lb._keys import STORED_ACTION_KEY
from torchrl_lb.data import HindsightReplayBuffer
from torchrl_lb.objectives.install import install_estimator
from torchrl_lb.objectives.retrace import BEHAVIOUR_LOG_PROB_KEY, RetraceEstimator
from torchrl_lb.objectives.tightening import OptimalityTighteningEstimator, value_bound_penalty
from torchrl_lb.trainer.algorithms import Algorithm
from torchrl_lb.trainer.envs import goal_reward_fn
from torchrl_lb.transforms import N_STEP_TERMINATED_KEY, ResettableMultiStep, multi_step_transforms
from torchrl_lb.transforms.frames import StoreNextFrameOnly

__all__ = ["Method", "METHODS", "check_method", "replay_buffer", "sequence_sampler", "install_method", "cut_episodes",
           "fill_behaviour_log_prob"]

ExtraLoss = Callable[[TensorDictBase], torch.Tensor]

#: The collector's trajectory ids (a new one per episode) and the env's ``StepCounter``: what orders the rows of a
#: trajectory for sub-trajectory sampling.
TRAJ_KEY = ("collector", "traj_ids")
STEP_COUNT_KEY = "step_count"


@dataclass(frozen=True)
class Method:
    """What a method needs from the pipeline."""

    goal: bool = False  # hindsight relabelling (a goal-conditioned env)
    goal_bound: bool = False  # the goal-distance bound on relabelled rows
    return_bound: bool = False  # the discounted return-to-go stored with every transition
    target_bound: bool = False  # the loss's target is lower bounded (LowerBoundedTDEstimator)
    multi_step: bool = False  # n-step transitions (MultiStepTransform)
    sequences: bool = False  # the buffer samples sub-trajectories (SliceSampler)
    behaviour: bool = False  # the collecting policy's log mu(a | s) is stored (Retrace)
    # Q(s, a) or pi(a | s) of the action taken is read after the loss ran: the buffer keeps a copy of the stored
    # action (DQNLoss replaces "action" by the greedy one in the copy its estimator sees)
    stored_action: bool = False


METHODS: dict[str, Method] = {
    "none": Method(),
    "lb_dr": Method(return_bound=True, target_bound=True),
    "her": Method(goal=True),
    "lb_gd": Method(goal=True, goal_bound=True, target_bound=True),
    "lb_dr_gd": Method(goal=True, goal_bound=True, return_bound=True, target_bound=True),
    "nstep": Method(multi_step=True),
    "nstep_lb_dr": Method(multi_step=True, return_bound=True, target_bound=True),
    "td_lambda": Method(sequences=True),
    "retrace": Method(sequences=True, behaviour=True, stored_action=True),
    "opt_tight": Method(sequences=True, stored_action=True),
    "q_lb": Method(return_bound=True, stored_action=True),
}

#: Algorithms whose target policy has a log-probability at the stored actions (Retrace's traces). DDPG's and
#: TD3's deterministic continuous actors have density 0 there: their Retrace is the one-step target.
RETRACE_ALGORITHMS = ("dqn", "sac", "discrete_sac")


def check_method(cfg: DictConfig) -> None:
    """Refuses method settings that cannot work, before anything is built."""
    name = cfg.method.name
    if name not in METHODS:
        raise ValueError(f"Unknown method {name!r}; known: {sorted(METHODS)}.")
    method = METHODS[name]
    if method.goal and not cfg.env.get("goal_env", False):
        raise ValueError(f"method={name} needs a goal-conditioned env; {cfg.env.name} is not one.")
    if method.goal_bound and not cfg.env.get("episodic", False):
        raise ValueError(f"method={name} needs an episodic goal env (env.episodic=true): the goal bound "
                         "assumes the episode ends when the goal is reached.")
    if method.target_bound and not 0.0 <= cfg.method.alpha <= 1.0:
        raise ValueError(f"method.alpha must be in [0, 1], got {cfg.method.alpha}.")
    if method.multi_step:
        if cfg.collector.kind not in ("single", "multi_sync"):
            raise ValueError(f"method={name} needs collector=single or multi_sync: MultiStepTransform joins each "
                             "batch to the previous one env by env, which batches from alternating workers break.")
        if cfg.env.get("kind") == "atari":
            raise ValueError(f"method={name} is not supported on Atari: n-step next observations are not the "
                             "current stack shifted by one frame, which the frame-saving storage needs.")
    if method.sequences:
        slice_len = cfg.method.slice_len
        if not 1 <= slice_len <= cfg.algo.batch_size:
            raise ValueError(f"method.slice_len must be in [1, algo.batch_size={cfg.algo.batch_size}], got {slice_len}.")
    if name == "td_lambda" and cfg.env.get("terminated_key"):
        raise ValueError(f"method=td_lambda does not support env.terminated_key ({cfg.env.terminated_key}): TorchRL's "
                         "TD(lambda) carries the return on across a row that is terminated but not done (a life "
                         "loss), and the sampler marks slice ends in 'done'. Use retrace or opt_tight, which stop "
                         "at either.")
    if name == "retrace" and cfg.algo.name not in RETRACE_ALGORITHMS:
        raise ValueError(f"method=retrace needs a target policy with a log-probability ({', '.join(RETRACE_ALGORITHMS)}); "
                         f"{cfg.algo.name}'s deterministic actor has density 0 at a stored continuous action, so "
                         "every trace would be 0 (the one-step target).")
    if "n_steps" in cfg.method and cfg.method.n_steps < 1:
        raise ValueError(f"method.n_steps must be positive, got {cfg.method.n_steps}.")


def replay_buffer(cfg: DictConfig) -> TensorDictReplayBuffer:
    """The buffer of ``cfg.method``: relabelling, bounds, n-step rows or sub-trajectory sampling."""
    method = METHODS[cfg.method.name]
    kwargs = dict(storage=_storage(cfg), batch_size=cfg.algo.batch_size)
    if method.sequences:
        slice_len = cfg.method.slice_len
        kwargs.update(batch_size=(cfg.algo.batch_size // slice_len) * slice_len, sampler=sequence_sampler(slice_len))
    if method.goal:
        rb = HindsightReplayBuffer(
            goal_reward_fn(cfg.env), cfg.algo.gamma, her_ratio=cfg.method.her_ratio, goal_bound=method.goal_bound,
            tight=cfg.method.get("tight", False), episodic=cfg.env.get("episodic", True), **kwargs,
        )
    else:
        rb = TensorDictReplayBuffer(**kwargs)
    if cfg.env.get("kind") == "atari":
        rb.append_transform(StoreNextFrameOnly())  # each stacked observation stored once
    if method.stored_action:  # copied at sample time
        rb.append_transform(RenameTransform(["action"], [STORED_ACTION_KEY], create_copy=True))
    terminated = cfg.env.get("terminated_key") or "terminated"  # Atari: a life loss ends the return
    if method.multi_step:  # n-step rows, then flattened (a Compose inverts in reverse)
        for transform in multi_step_transforms(cfg.method.n_steps, cfg.algo.gamma, terminated_key=terminated):
            rb.append_transform(transform)
    if method.return_bound:  # computed on the rows as stored, after the n-step transforms
        DiscountedReturnToGo(
            cfg.algo.gamma, reward_floor=cfg.method.get("reward_floor"), terminated_key=("next", terminated),
        ).attach(rb)
    return rb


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
    return SliceSampler(slice_len=slice_len, traj_key=TRAJ_KEY, step_key=STEP_COUNT_KEY, fragmented=True,
                        strict_length=True)


def _storage(cfg: DictConfig):
    if cfg.buffer.storage == "tensor":
        return LazyTensorStorage(cfg.algo.buffer_size)
    if cfg.buffer.storage == "memmap":
        return LazyMemmapStorage(cfg.algo.buffer_size, scratch_dir=cfg.buffer.scratch_dir)
    raise ValueError(f"buffer.storage must be 'tensor' or 'memmap', got {cfg.buffer.storage!r}.")


def install_method(cfg: DictConfig, algo: Algorithm, rb: TensorDictReplayBuffer) -> dict[str, ExtraLoss]:
    """Changes ``algo.loss``'s target as the method needs; returns the extra loss terms it adds, by name."""
    name, method_cfg, loss = cfg.method.name, cfg.method, algo.loss
    if METHODS[name].multi_step:  # is the n-step next observation terminal (not the row's own flag)
        loss.set_keys(terminated=N_STEP_TERMINATED_KEY)
    if METHODS[name].target_bound:
        lower_bound(loss, rb, alpha=method_cfg.alpha)
    if name == "td_lambda":
        loss.make_value_estimator(ValueEstimators.TDLambda, gamma=cfg.algo.gamma, lmbda=method_cfg.lmbda)
    elif name == "retrace":
        install_estimator(loss, RetraceEstimator, lmbda=method_cfg.lmbda, slice_len=method_cfg.slice_len,
                          taken_value=_target_taken_value(algo), log_prob=algo.log_prob)
    elif name == "opt_tight":
        install_estimator(loss, OptimalityTighteningEstimator, n_steps=method_cfg.n_steps,
                          slice_len=method_cfg.slice_len, taken_value=_target_taken_value(algo))
        estimator = loss.value_estimator

        def tightening(batch: TensorDictBase) -> torch.Tensor:
            return value_bound_penalty(algo.taken_values(batch), *estimator.bounds, coef=method_cfg.coef)

        return {"loss_tightening": tightening}
    elif name == "q_lb":
        def value_lower_bound(batch: TensorDictBase) -> torch.Tensor:
            return value_bound_penalty(algo.taken_values(batch), lower=batch[LOWER_BOUND_KEY], coef=method_cfg.coef)

        return {"loss_value_lower_bound": value_lower_bound}
    return {}


def _target_taken_value(algo: Algorithm) -> ExtraLoss:
    """``Q'(s, a)`` of the stored actions: the target critic, the smaller of two (as TD3's and SAC's targets)."""
    def taken_value(batch: TensorDictBase) -> torch.Tensor:
        return algo.taken_values(batch, target=True).amin(0)
    return taken_value


def fill_behaviour_log_prob(algo: Algorithm, data: TensorDictBase) -> None:
    """Gives the uniformly random actions of the first frames their ``log mu`` (the random policy writes none)."""
    if BEHAVIOUR_LOG_PROB_KEY not in data.keys() and algo.random_log_prob is not None:
        data.set(BEHAVIOUR_LOG_PROB_KEY, torch.full(data.shape, algo.random_log_prob))


def cut_episodes(rb: TensorDictReplayBuffer) -> None:
    """What the buffer does before the collector's envs are reset (every checkpoint): held-back hindsight
    episodes are written, unfinished returns closed as truncated, and the rows a MultiStepTransform holds back
    are dropped (their n-step returns would run into the new episodes)."""
    if isinstance(rb, HindsightReplayBuffer):
        rb.end_episodes()
    for transform in rb.transform:
        if isinstance(transform, (DiscountedReturnToGo, ResettableMultiStep)):
            transform.end_episodes()
