"""Networks, exploration and TorchRL losses for each supported algorithm, built from the ``algo`` config.

Every builder returns an :class:`Algorithm`; the training loop treats them all alike.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.envs import EnvBase
from torchrl.modules import (
    MLP,
    AdditiveGaussianModule,
    EGreedyModule,
    OneHotCategorical,
    ProbabilisticActor,
    QValueActor,
    TanhModule,
    TanhNormal,
    ValueOperator,
)
from torchrl.objectives import (
    DDPGLoss,
    DiscreteSACLoss,
    DQNLoss,
    HardUpdate,
    LossModule,
    SACLoss,
    SoftUpdate,
    TD3Loss,
)
from torchrl.objectives.utils import TargetNetUpdater

from torchrl_lb._keys import STORED_ACTION_KEY
from torchrl_lb.objectives.retrace import BEHAVIOUR_LOG_PROB_KEY
from torchrl_lb.trainer.envs import is_discrete
from torchrl_lb.trainer.normalization import ConcatInputs, NatureCNN, RunningNorm

__all__ = ["Algorithm", "ALGORITHMS", "build_algorithm", "input_keys"]


@dataclass
class Algorithm:
    """What the loop needs from an algorithm."""

    loss: LossModule
    policy: TensorDictModule  # acts in evaluation (deterministic, or greedy)
    exploration_policy: TensorDictModule  # acts while collecting
    target_updater: TargetNetUpdater
    anneal: Callable[[int], None]  # advances exploration schedules by a number of frames
    normalizer: RunningNorm | None = None  # observation statistics, updated from every collected batch
    action_l2: float = 0.0  # weight of the actor's action penalty (HER's DDPG: 0.05)
    action_scale: torch.Tensor | float = 1.0  # the largest action magnitude, per dimension
    # The target policy's log pi(a | s) of the stored actions (Retrace's traces), or None for deterministic
    # continuous actors, whose density at a stored action is 0 (their Retrace would be the one-step target).
    log_prob: Callable[[TensorDictBase], torch.Tensor] | None = None
    # log mu of the random actions taken before learning starts (uniform), for Retrace; None if not recorded.
    random_log_prob: float | None = None

    def observe(self, data: TensorDictBase) -> None:
        """Sees every collected batch (before it is stored): updates the observation statistics."""
        if self.normalizer is not None:
            self.normalizer.update(data)

    def extra_loss(self, batch: TensorDictBase) -> torch.Tensor | None:
        """``action_l2 * mean((a / a_max)^2)`` of the actor's actions on the batch (HER's), or None."""
        if not self.action_l2:
            return None
        actions = self.policy(batch.select(*self.policy.in_keys).clone())["action"]
        return self.action_l2 * (actions / self.action_scale).square().mean()

    @torch.no_grad()
    def q_value(self, batch: TensorDictBase) -> torch.Tensor:
        """The learned Q(s, a) of the batch's actions (first critic), as the paper's learned-value plots use."""
        return self.taken_values(batch)[0]

    def taken_values(self, batch: TensorDictBase, *, target: bool = False) -> torch.Tensor:
        """``Q(s, a)`` of the batch's stored actions, ``[num_critics, N]``: of the online critics (differentiable,
        for the value penalties of ``opt_tight`` and ``q_lb``) or of the target ones (``target=True``)."""
        loss = self.loss
        if hasattr(loss, "qvalue_network_params"):
            network = loss.qvalue_network
            params = loss.target_qvalue_network_params if target else loss.qvalue_network_params
            critics = [params[index] for index in range(params.batch_size[0])]
        else:
            network = loss.value_network
            critics = [loss.target_value_network_params if target else loss.value_network_params]
        action = _stored_action(batch)
        inputs = batch.select(*network.in_keys)
        if "action" in inputs.keys():
            inputs.set("action", action)
        values = []
        for critic in critics:  # one or two critics
            with critic.to_module(network):
                out = network(inputs.clone())
            if "state_action_value" in out.keys():
                values.append(out["state_action_value"].squeeze(-1))
            else:  # discrete: one-hot actions
                values.append((out["action_value"] * action).sum(-1))
        return torch.stack(values)


def _stored_action(batch: TensorDictBase) -> torch.Tensor:
    """The action the batch's rows took (:data:`~torchrl_lb._keys.STORED_ACTION_KEY` if the buffer copied it)."""
    action = batch.get(STORED_ACTION_KEY, None)
    return batch["action"] if action is None else action


def _mlp(inputs: int, outputs: int, cfg: DictConfig) -> nn.Module:
    return MLP(in_features=inputs, out_features=outputs, num_cells=list(cfg.hidden), activation_class=nn.ReLU)


def input_keys(env: EnvBase) -> list[str]:
    """What the networks see: stacked frames, or the observation (and the desired goal on goal tasks)."""
    if "pixels" in env.observation_spec.keys():
        return ["pixels"]
    keys = ["observation"]
    if "desired_goal" in env.observation_spec.keys():
        keys.append("desired_goal")
    return keys


class _Inputs:
    """The network inputs of one env: keys, total size and the (optional, shared) normaliser."""

    def __init__(self, cfg: DictConfig, env: EnvBase) -> None:
        self.keys = input_keys(env)
        self.shape = env.observation_spec[self.keys[0]].shape
        sizes = {key: env.observation_spec[key].shape[-1] for key in self.keys}
        self.size = sum(sizes.values())
        self.norm = RunningNorm(sizes, clip=cfg.get("obs_norm_clip", 5.0)) if cfg.get("obs_norm", False) else None

    def net(self, outputs: int, cfg: DictConfig, extra: int = 0) -> nn.Module:
        if self.keys == ["pixels"]:
            if extra:
                raise ValueError("Pixel observations are supported with discrete actions (dqn, discrete_sac) only.")
            frames, size = self.shape[-3], self.shape[-1]
            return NatureCNN(frames, size, outputs, hidden=cfg.get("cnn_hidden", 512))
        return ConcatInputs(_mlp(self.size + extra, outputs, cfg), self.keys, self.norm)


def _critic(inputs: _Inputs, act_dim: int, cfg: DictConfig) -> ValueOperator:
    """Q(s, a) for continuous actions."""
    return ValueOperator(inputs.net(1, cfg, extra=act_dim), in_keys=[*inputs.keys, "action"])


def _action_dim(env: EnvBase) -> int:
    return env.action_spec.shape[-1]


def _no_anneal(frames: int) -> None:
    return None


def _dqn(cfg: DictConfig, env: EnvBase) -> Algorithm:
    inputs, num_actions = _Inputs(cfg, env), _action_dim(env)
    actor = QValueActor(inputs.net(num_actions, cfg), in_keys=inputs.keys, spec=env.action_spec)
    greedy = EGreedyModule(
        env.action_spec, eps_init=cfg.eps_init, eps_end=cfg.eps_end, annealing_num_steps=cfg.eps_anneal_frames
    )
    loss = DQNLoss(actor, action_space=env.action_spec, delay_value=True, double_dqn=cfg.double_dqn,
                   loss_function=cfg.loss_function)
    loss.make_value_estimator(gamma=cfg.gamma)
    return Algorithm(
        loss=loss,
        policy=actor,
        exploration_policy=TensorDictSequential(actor, greedy),
        target_updater=HardUpdate(loss, value_network_update_interval=cfg.target_update_interval),
        anneal=greedy.step,
        normalizer=inputs.norm,
        log_prob=_greedy_log_prob(actor, loss, cfg.double_dqn),
    )


def _greedy_log_prob(actor: QValueActor, loss: DQNLoss, double_dqn: bool) -> Callable[[TensorDictBase], torch.Tensor]:
    """``log pi(a | s)`` of the target policy of DQN's target: 0 for its greedy action, ``-inf`` for the others.
    The policy is greedy in the online network for double DQN, in the target network otherwise (``max_a Q'``)."""
    def log_prob(batch: TensorDictBase) -> torch.Tensor:
        inputs = batch.select(*actor.in_keys).clone()
        if double_dqn:
            greedy = actor(inputs)["action"]
        else:
            with loss.target_value_network_params.to_module(actor):
                greedy = actor(inputs)["action"]
        return torch.where((greedy * _stored_action(batch)).sum(-1) > 0.5, 0.0, -torch.inf)
    return log_prob


def _actor_log_prob(actor: ProbabilisticActor) -> Callable[[TensorDictBase], torch.Tensor]:
    """``log pi(a | s)`` of a stochastic actor at the stored actions."""
    def log_prob(batch: TensorDictBase) -> torch.Tensor:
        return actor.get_dist(batch.select(*actor.in_keys).clone()).log_prob(_stored_action(batch))
    return log_prob


def _recording_actor(actor: ProbabilisticActor, env: EnvBase) -> ProbabilisticActor:
    """The same networks as ``actor``, also writing ``log mu(a | s)`` of the action they sample under
    :data:`~torchrl_lb.objectives.retrace.BEHAVIOUR_LOG_PROB_KEY` (Retrace's behaviour probabilities)."""
    return ProbabilisticActor(
        actor.module[0], in_keys=actor.module[1].in_keys, spec=env.action_spec,
        distribution_class=actor.module[1].distribution_class,
        distribution_kwargs=actor.module[1].distribution_kwargs, return_log_prob=True,
        log_prob_key=BEHAVIOUR_LOG_PROB_KEY,
    )


def _deterministic_actor(inputs: _Inputs, cfg: DictConfig, env: EnvBase) -> TensorDictSequential:
    return TensorDictSequential(
        TensorDictModule(inputs.net(_action_dim(env), cfg), inputs.keys, ["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=env.action_spec),
    )


def _exploration(cfg: DictConfig, env: EnvBase, actor: TensorDictModule):
    """Gaussian action noise (annealed), then with probability ``random_eps`` a uniform random action (HER's
    DDPG: 0.2 and 0.3)."""
    noise = AdditiveGaussianModule(
        env.action_spec, sigma_init=cfg.sigma_init, sigma_end=cfg.sigma_end, annealing_num_steps=cfg.sigma_anneal_frames
    )
    modules = [actor, noise]
    if cfg.get("random_eps", 0.0):
        modules.append(EGreedyModule(env.action_spec, eps_init=cfg.random_eps, eps_end=cfg.random_eps))
    return TensorDictSequential(*modules), noise.step


def _soft_update(cfg: DictConfig, loss: LossModule) -> SoftUpdate:
    return SoftUpdate(loss, tau=cfg.tau)


def _deterministic_algorithm(cfg: DictConfig, env: EnvBase, loss: LossModule, actor, inputs: _Inputs) -> Algorithm:
    loss.make_value_estimator(gamma=cfg.gamma)
    exploration, anneal = _exploration(cfg, env, actor)
    high = env.action_spec.space.high
    return Algorithm(loss, actor, exploration, _soft_update(cfg, loss), anneal, normalizer=inputs.norm,
                     action_l2=cfg.get("action_l2", 0.0),
                     action_scale=torch.maximum(high.abs(), env.action_spec.space.low.abs()))


def _ddpg(cfg: DictConfig, env: EnvBase) -> Algorithm:
    inputs = _Inputs(cfg, env)
    actor = _deterministic_actor(inputs, cfg, env)
    loss = DDPGLoss(actor, _critic(inputs, _action_dim(env), cfg), delay_actor=True, delay_value=True)
    return _deterministic_algorithm(cfg, env, loss, actor, inputs)


def _td3(cfg: DictConfig, env: EnvBase) -> Algorithm:
    inputs = _Inputs(cfg, env)
    actor = _deterministic_actor(inputs, cfg, env)
    loss = TD3Loss(
        actor, _critic(inputs, _action_dim(env), cfg), action_spec=env.action_spec, num_qvalue_nets=2,
        policy_noise=cfg.policy_noise, noise_clip=cfg.noise_clip,
    )
    return _deterministic_algorithm(cfg, env, loss, actor, inputs)


def _sac(cfg: DictConfig, env: EnvBase) -> Algorithm:
    inputs, act_dim = _Inputs(cfg, env), _action_dim(env)
    module = TensorDictModule(
        nn.Sequential(inputs.net(2 * act_dim, cfg), NormalParamExtractor()), inputs.keys, ["loc", "scale"]
    )
    actor = ProbabilisticActor(
        module, in_keys=["loc", "scale"], spec=env.action_spec, distribution_class=TanhNormal,
        distribution_kwargs={"low": env.action_spec.space.low, "high": env.action_spec.space.high},
        return_log_prob=False,
    )
    loss = SACLoss(
        actor, _critic(inputs, act_dim, cfg), action_spec=env.action_spec, num_qvalue_nets=2,
        alpha_init=cfg.alpha_init, fixed_alpha=cfg.fixed_alpha,
    )
    loss.make_value_estimator(gamma=cfg.gamma)
    low, high = env.action_spec.space.low, env.action_spec.space.high
    return Algorithm(loss, actor, actor, _soft_update(cfg, loss), _no_anneal, normalizer=inputs.norm,
                     log_prob=_actor_log_prob(actor), random_log_prob=-float(torch.log(high - low).sum()))


def spread_entropy(num_actions: int, spread: float) -> float:
    """Entropy of putting ``1 - spread`` on one action and ``spread`` evenly on the others (the paper's target
    entropy for discrete SAC on Atari: spread 0.1)."""
    if num_actions < 2:
        raise ValueError("A target entropy needs at least two actions.")
    rest = spread / (num_actions - 1)
    return -((1 - spread) * math.log(1 - spread) + spread * math.log(rest))


def _target_entropy(cfg: DictConfig, num_actions: int) -> str | float:
    spread = cfg.get("target_entropy_spread")
    return "auto" if spread is None else spread_entropy(num_actions, spread)


def _discrete_sac(cfg: DictConfig, env: EnvBase) -> Algorithm:
    inputs, num_actions = _Inputs(cfg, env), _action_dim(env)
    actor = ProbabilisticActor(
        TensorDictModule(inputs.net(num_actions, cfg), inputs.keys, ["logits"]), in_keys=["logits"],
        spec=env.action_spec, distribution_class=OneHotCategorical, return_log_prob=False,
    )
    critic = ValueOperator(inputs.net(num_actions, cfg), in_keys=inputs.keys, out_keys=["action_value"])
    loss = DiscreteSACLoss(
        actor, critic, action_space=env.action_spec, num_actions=num_actions, num_qvalue_nets=2,
        target_entropy_weight=cfg.target_entropy_weight, target_entropy=_target_entropy(cfg, num_actions),
    )
    loss.make_value_estimator(gamma=cfg.gamma)
    return Algorithm(loss, actor, actor, _soft_update(cfg, loss), _no_anneal, normalizer=inputs.norm,
                     log_prob=_actor_log_prob(actor), random_log_prob=-math.log(num_actions))


#: name -> (builder, whether it needs discrete actions)
ALGORITHMS: dict[str, tuple[Callable[[DictConfig, EnvBase], Algorithm], bool]] = {
    "dqn": (_dqn, True),
    "discrete_sac": (_discrete_sac, True),
    "ddpg": (_ddpg, False),
    "td3": (_td3, False),
    "sac": (_sac, False),
}


def build_algorithm(cfg: DictConfig, env: EnvBase, *, record_behaviour: bool = False) -> Algorithm:
    """The algorithm ``cfg.name`` for ``env``; a clear error for an action space it cannot handle.

    ``record_behaviour``: stochastic collecting actors also store the log-probability of each action they take
    (Retrace's ``mu``); the others need none (a greedy target policy's traces do not depend on ``mu``)."""
    if cfg.name not in ALGORITHMS:
        raise ValueError(f"Unknown algorithm {cfg.name!r}; known: {sorted(ALGORITHMS)}.")
    builder, discrete = ALGORITHMS[cfg.name]
    if discrete != is_discrete(env):
        kind = "discrete" if discrete else "continuous"
        raise ValueError(f"algo={cfg.name} needs {kind} actions, but this env's actions are not {kind}.")
    algo = builder(cfg, env)
    if record_behaviour and isinstance(algo.exploration_policy, ProbabilisticActor):
        algo.exploration_policy = _recording_actor(algo.exploration_policy, env)
    return algo
