"""Networks, exploration and TorchRL losses for each supported algorithm, built from the ``algo`` config.

Every builder returns an :class:`Algorithm`; the training loop treats them all alike.
"""
from __future__ import annotations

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

from torchrl_lb.trainer.envs import is_discrete

__all__ = ["Algorithm", "ALGORITHMS", "build_algorithm"]


@dataclass
class Algorithm:
    """What the loop needs from an algorithm."""

    loss: LossModule
    policy: TensorDictModule  # acts in evaluation (deterministic, or greedy)
    exploration_policy: TensorDictModule  # acts while collecting
    target_updater: TargetNetUpdater
    anneal: Callable[[int], None]  # advances exploration schedules by a number of frames

    @torch.no_grad()
    def q_value(self, batch: TensorDictBase) -> torch.Tensor:
        """The learned Q(s, a) of the batch's actions (first critic), as the paper's learned-value plots use."""
        loss = self.loss
        if hasattr(loss, "qvalue_network_params"):
            network, params = loss.qvalue_network, loss.qvalue_network_params[0]
        else:
            network, params = loss.value_network, loss.value_network_params
        with params.to_module(network):
            out = network(batch.select(*network.in_keys).clone())
        if "state_action_value" in out.keys():
            return out["state_action_value"].squeeze(-1)
        return (out["action_value"] * batch["action"]).sum(-1)  # discrete: one-hot actions


def _mlp(inputs: int, outputs: int, cfg: DictConfig) -> nn.Module:
    return MLP(in_features=inputs, out_features=outputs, num_cells=list(cfg.hidden), activation_class=nn.ReLU)


class _Critic(nn.Module):
    """Q(s, a) for continuous actions."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: DictConfig) -> None:
        super().__init__()
        self.net = _mlp(obs_dim + act_dim, 1, cfg)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([observation, action], -1))


def _sizes(env: EnvBase) -> tuple[int, int]:
    return env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]


def _no_anneal(frames: int) -> None:
    return None


def _dqn(cfg: DictConfig, env: EnvBase) -> Algorithm:
    obs_dim, num_actions = _sizes(env)
    actor = QValueActor(_mlp(obs_dim, num_actions, cfg), in_keys=["observation"], spec=env.action_spec)
    greedy = EGreedyModule(
        env.action_spec, eps_init=cfg.eps_init, eps_end=cfg.eps_end, annealing_num_steps=cfg.eps_anneal_frames
    )
    loss = DQNLoss(actor, action_space=env.action_spec, delay_value=True, double_dqn=cfg.double_dqn)
    loss.make_value_estimator(gamma=cfg.gamma)
    return Algorithm(
        loss=loss,
        policy=actor,
        exploration_policy=TensorDictSequential(actor, greedy),
        target_updater=HardUpdate(loss, value_network_update_interval=cfg.target_update_interval),
        anneal=greedy.step,
    )


def _deterministic_actor(cfg: DictConfig, env: EnvBase) -> TensorDictSequential:
    obs_dim, act_dim = _sizes(env)
    spec = env.action_spec
    return TensorDictSequential(
        TensorDictModule(_mlp(obs_dim, act_dim, cfg), ["observation"], ["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=spec),
    )


def _gaussian_exploration(cfg: DictConfig, env: EnvBase, actor: TensorDictModule):
    noise = AdditiveGaussianModule(
        env.action_spec, sigma_init=cfg.sigma_init, sigma_end=cfg.sigma_end, annealing_num_steps=cfg.sigma_anneal_frames
    )
    return TensorDictSequential(actor, noise), noise.step


def _ddpg(cfg: DictConfig, env: EnvBase) -> Algorithm:
    obs_dim, act_dim = _sizes(env)
    actor = _deterministic_actor(cfg, env)
    critic = ValueOperator(_Critic(obs_dim, act_dim, cfg), in_keys=["observation", "action"])
    loss = DDPGLoss(actor, critic, delay_actor=True, delay_value=True)
    loss.make_value_estimator(gamma=cfg.gamma)
    exploration, anneal = _gaussian_exploration(cfg, env, actor)
    return Algorithm(loss, actor, exploration, SoftUpdate(loss, tau=cfg.tau), anneal)


def _td3(cfg: DictConfig, env: EnvBase) -> Algorithm:
    obs_dim, act_dim = _sizes(env)
    actor = _deterministic_actor(cfg, env)
    critic = ValueOperator(_Critic(obs_dim, act_dim, cfg), in_keys=["observation", "action"])
    loss = TD3Loss(
        actor, critic, action_spec=env.action_spec, num_qvalue_nets=2,
        policy_noise=cfg.policy_noise, noise_clip=cfg.noise_clip,
    )
    loss.make_value_estimator(gamma=cfg.gamma)
    exploration, anneal = _gaussian_exploration(cfg, env, actor)
    return Algorithm(loss, actor, exploration, SoftUpdate(loss, tau=cfg.tau), anneal)


def _sac(cfg: DictConfig, env: EnvBase) -> Algorithm:
    obs_dim, act_dim = _sizes(env)
    module = TensorDictModule(
        nn.Sequential(_mlp(obs_dim, 2 * act_dim, cfg), NormalParamExtractor()), ["observation"], ["loc", "scale"]
    )
    actor = ProbabilisticActor(
        module, in_keys=["loc", "scale"], spec=env.action_spec, distribution_class=TanhNormal,
        distribution_kwargs={"low": env.action_spec.space.low, "high": env.action_spec.space.high},
        return_log_prob=False,
    )
    critic = ValueOperator(_Critic(obs_dim, act_dim, cfg), in_keys=["observation", "action"])
    loss = SACLoss(
        actor, critic, action_spec=env.action_spec, num_qvalue_nets=2, alpha_init=cfg.alpha_init,
        fixed_alpha=cfg.fixed_alpha,
    )
    loss.make_value_estimator(gamma=cfg.gamma)
    return Algorithm(loss, actor, actor, SoftUpdate(loss, tau=cfg.tau), _no_anneal)


def _discrete_sac(cfg: DictConfig, env: EnvBase) -> Algorithm:
    obs_dim, num_actions = _sizes(env)
    actor = ProbabilisticActor(
        TensorDictModule(_mlp(obs_dim, num_actions, cfg), ["observation"], ["logits"]), in_keys=["logits"],
        spec=env.action_spec, distribution_class=OneHotCategorical, return_log_prob=False,
    )
    critic = ValueOperator(_mlp(obs_dim, num_actions, cfg), in_keys=["observation"], out_keys=["action_value"])
    loss = DiscreteSACLoss(
        actor, critic, action_space=env.action_spec, num_actions=num_actions, num_qvalue_nets=2,
        target_entropy_weight=cfg.target_entropy_weight,
    )
    loss.make_value_estimator(gamma=cfg.gamma)
    return Algorithm(loss, actor, actor, SoftUpdate(loss, tau=cfg.tau), _no_anneal)


#: name -> (builder, whether it needs discrete actions)
ALGORITHMS: dict[str, tuple[Callable[[DictConfig, EnvBase], Algorithm], bool]] = {
    "dqn": (_dqn, True),
    "discrete_sac": (_discrete_sac, True),
    "ddpg": (_ddpg, False),
    "td3": (_td3, False),
    "sac": (_sac, False),
}


def build_algorithm(cfg: DictConfig, env: EnvBase) -> Algorithm:
    """The algorithm ``cfg.name`` for ``env``; a clear error for an action space it cannot handle."""
    if cfg.name not in ALGORITHMS:
        raise ValueError(f"Unknown algorithm {cfg.name!r}; known: {sorted(ALGORITHMS)}.")
    builder, discrete = ALGORITHMS[cfg.name]
    if discrete != is_discrete(env):
        kind = "discrete" if discrete else "continuous"
        raise ValueError(f"algo={cfg.name} needs {kind} actions, but this env's actions are not {kind}.")
    return builder(cfg, env)
