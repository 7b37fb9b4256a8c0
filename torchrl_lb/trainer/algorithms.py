"""Networks, exploration and TorchRL losses for each supported algorithm, built from the ``algo`` config.

Every builder returns an :class:`Algorithm`; the training loop treats them all alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import TensorSpec
from torchrl.envs import EnvBase
from torchrl.modules import (
    MLP,
    BatchRenorm1d,
    AdditiveGaussianModule,
    OrnsteinUhlenbeckProcessModule,
    EGreedyModule,
    OneHotCategorical,
    ProbabilisticActor,
    QValueActor,
    TanhModule,
    TanhNormal,
    ValueOperator,
)
from torchrl.objectives import (
    CrossQLoss,
    DDPGLoss,
    DiscreteSACLoss,
    DQNLoss,
    HardUpdate,
    LossModule,
    REDQLoss,
    SACLoss,
    SoftUpdate,
    TD3Loss,
)
from torchrl.objectives.utils import TargetNetUpdater

from torchrl_lb._keys import STORED_ACTION_KEY
from torchrl_lb.objectives import ClippedTDEstimator, install_estimator
from torchrl_lb.trainer.envs import is_discrete
from torchrl_lb.trainer.config import (
    AlgoConfig,
    CrossQConfig,
    DDPGConfig,
    DiscreteSACConfig,
    DQNConfig,
    REDQConfig,
    SACConfig,
    TD3Config,
)
from torchrl_lb.trainer.gsde import LATENT_KEY, NOISY_LOC_KEY, GSDEExploration, GSDEHead
from torchrl_lb.trainer.networks import ConcatInputs, MinAtarCNN, NatureCNN
from torchrl_lb.trainer.normalization import RunningNorm

__all__ = ["ACTOR_TERMS", "Algorithm", "ALGORITHMS", "build_algorithm", "input_keys", "objective"]


@dataclass
class Algorithm:
    """What the loop needs from an algorithm."""

    loss: LossModule
    policy: TensorDictModule  # acts in evaluation (deterministic, or greedy)
    exploration_policy: TensorDictModule  # acts while collecting
    target_updater: TargetNetUpdater | None  # None: no target networks (CrossQ)
    anneal: Callable[[int], None]  # advances exploration schedules by a number of frames
    normalizer: RunningNorm | None = None  # observation statistics, updated from every collected batch
    action_spec: TensorSpec | None = None  # the env's
    # Loss terms of the algorithm itself, by name, added to the loss module's (HER's DDPG: the action penalty).
    extra_losses: dict[str, Callable[[TensorDictBase], torch.Tensor]] = field(default_factory=dict)

    def backward(self, losses: TensorDictBase, *, actor_step: bool = True) -> torch.Tensor:
        """Back-propagates :func:`objective` (every term; the actor's only on its turn) into gradients zeroed to
        None, and returns it. Off the actor's turn, the actor's parameters and the learned temperature keep no
        gradient, so that Adam skips them (REDQ's critic loss reaches the actor with zero gradients, and Adam
        would still move it by its moments)."""
        total = objective(losses, actor_step=actor_step)
        total.backward()
        if not actor_step:
            for parameter in self.actor_parameters():
                parameter.grad = None
        return total

    def actor_parameters(self) -> list[nn.Parameter]:
        """What only the actor's terms train: the actor's parameters and the entropy temperature, if learned
        (none for DQN)."""
        loss = self.loss
        if not hasattr(loss, "actor_network_params"):
            return []
        parameters = list(loss.actor_network_params.values(True, True))
        log_alpha = getattr(loss, "log_alpha", None)
        if isinstance(log_alpha, nn.Parameter):
            parameters.append(log_alpha)
        return parameters

    def observe(self, data: TensorDictBase) -> None:
        """Sees every collected batch (before it is stored): updates the observation statistics."""
        if self.normalizer is not None:
            self.normalizer.update(data)

    @torch.no_grad()
    def q_value(self, batch: TensorDictBase) -> torch.Tensor:
        """The learned Q(s, a) of the batch's actions (first critic), as the paper's learned-value plots use.
        Read in eval mode, so that a readout never moves normalisation statistics (CrossQ's critics)."""
        network = self._critic_network()
        training = network.training
        network.eval()
        try:
            return self.taken_values(batch)[0]
        finally:
            network.train(training)

    def _critic_network(self) -> nn.Module:
        loss = self.loss
        return loss.qvalue_network if hasattr(loss, "qvalue_network_params") else loss.value_network

    def taken_values(self, batch: TensorDictBase, *, target: bool = False) -> torch.Tensor:
        """``Q(s, a)`` of the batch's stored actions, ``[num_critics, N]``: of the online critics (differentiable,
        for the value penalties of ``opt_tight`` and ``q_lb``) or of the target ones (``target=True``)."""
        loss, network = self.loss, self._critic_network()
        if hasattr(loss, "qvalue_network_params"):
            params = loss.target_qvalue_network_params if target else loss.qvalue_network_params
            critics = [params[index] for index in range(params.batch_size[0])]
        else:
            critics = [loss.target_value_network_params if target else loss.value_network_params]
        action = stored_action(batch)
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


#: The loss terms that train the actor and its entropy temperature (TorchRL's names, and the action penalty's):
#: with ``algo.policy_delay`` they join the objective only on the actor's turn.
ACTOR_TERMS = frozenset({"loss_actor", "loss_alpha", "loss_action_l2"})


def objective(losses: dict[str, torch.Tensor], *, actor_step: bool = True) -> torch.Tensor:
    """What one gradient step descends: the sum of the loss terms (``loss`` and ``loss_*``), less the actor's
    (:data:`ACTOR_TERMS`) when it is not the actor's turn; :meth:`Algorithm.backward` then clears whatever gradient
    still reaches the actor, so that Adam leaves it and its moments as a separate actor optimiser that does not step
    would (TD3, SB3's CrossQ)."""
    return sum(
        value
        for key, value in losses.items()
        if (key.startswith("loss_") or key == "loss") and (actor_step or key not in ACTOR_TERMS)
    )


def make_td0_estimator(loss: LossModule, cfg: AlgoConfig) -> None:
    """Gives ``loss`` TorchRL's TD(0) estimator at the algorithm's discount; with ``algo.target_range``, a
    :class:`~torchrl_lb.objectives.ClippedTDEstimator` clamping the target to it (HER's ``clip_return``)."""
    loss.make_value_estimator(gamma=cfg.gamma)
    if cfg.target_range is not None:
        low, high = cfg.target_range
        install_estimator(loss, ClippedTDEstimator, value_min=low, value_max=high)


def stored_action(batch: TensorDictBase) -> torch.Tensor:
    """The action the batch's rows took (:data:`~torchrl_lb._keys.STORED_ACTION_KEY` if the buffer copied it)."""
    action = batch.get(STORED_ACTION_KEY, None)
    return batch["action"] if action is None else action


def _mlp(inputs: int, outputs: int, cfg: AlgoConfig) -> nn.Module:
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

    def __init__(self, cfg: AlgoConfig, env: EnvBase) -> None:
        self.keys = input_keys(env)
        self.shape = env.observation_spec[self.keys[0]].shape
        sizes = {key: env.observation_spec[key].shape[-1] for key in self.keys}
        self.size = sum(sizes.values())
        self.norm = RunningNorm(sizes, clip=cfg.obs_norm_clip) if cfg.obs_norm else None

    def net(self, outputs: int, cfg: AlgoConfig, extra: int = 0) -> nn.Module:
        """``cfg.network`` (null: ``nature_cnn`` on stacked frames, ``mlp`` otherwise) to ``outputs`` values."""
        network = cfg.network or ("nature_cnn" if self.keys == ["pixels"] else "mlp")
        if network == "mlp":
            if self.keys == ["pixels"]:
                raise ValueError("algo.network=mlp on stacked frames: use nature_cnn (or leave it null).")
            if len(self.shape) != 1:
                raise ValueError(
                    f"The observation has shape {tuple(self.shape)}: an MLP takes vectors; frames need "
                    "a convolutional torso (algo.network=minatar_cnn on env.kind=minatar)."
                )
            return ConcatInputs(_mlp(self.size + extra, outputs, cfg), self.keys, self.norm)
        if extra:
            raise ValueError(f"algo.network={network} is supported with discrete actions (dqn, discrete_sac) only.")
        if network == "nature_cnn":
            if self.keys != ["pixels"]:
                raise ValueError("algo.network=nature_cnn needs stacked frames ('pixels', env.kind=atari).")
            frames, size = self.shape[-3], self.shape[-1]
            return NatureCNN(frames, size, outputs, hidden=cfg.cnn_hidden)
        if len(self.keys) != 1 or len(self.shape) != 3:
            raise ValueError(
                f"algo.network=minatar_cnn needs one channel-first frame observation (C x H x W, "
                f"env.kind=minatar), got {self.keys} of shape {tuple(self.shape)}."
            )
        channels, height, width = self.shape
        return MinAtarCNN(channels, height, width, outputs, hidden=cfg.cnn_hidden)


def _critic(inputs: _Inputs, act_dim: int, cfg: AlgoConfig) -> ValueOperator:
    """Q(s, a) for continuous actions."""
    return ValueOperator(inputs.net(1, cfg, extra=act_dim), in_keys=[*inputs.keys, "action"])


def _action_dim(env: EnvBase) -> int:
    return env.action_spec.shape[-1]


def _no_anneal(frames: int) -> None:
    return None


def _dqn(cfg: DQNConfig, env: EnvBase) -> Algorithm:
    inputs, num_actions = _Inputs(cfg, env), _action_dim(env)
    actor = QValueActor(inputs.net(num_actions, cfg), in_keys=inputs.keys, spec=env.action_spec)
    greedy = EGreedyModule(
        env.action_spec, eps_init=cfg.eps_init, eps_end=cfg.eps_end, annealing_num_steps=cfg.eps_anneal_frames
    )
    loss = DQNLoss(
        actor,
        action_space=env.action_spec,
        delay_value=True,
        double_dqn=cfg.double_dqn,
        loss_function=cfg.loss_function,
    )
    make_td0_estimator(loss, cfg)
    return Algorithm(
        loss=loss,
        policy=actor,
        exploration_policy=TensorDictSequential(actor, greedy),
        target_updater=HardUpdate(loss, value_network_update_interval=cfg.target_update_interval),
        anneal=greedy.step,
        normalizer=inputs.norm,
        action_spec=env.action_spec,
    )


def _deterministic_actor(inputs: _Inputs, cfg: AlgoConfig, env: EnvBase) -> TensorDictSequential:
    return TensorDictSequential(
        TensorDictModule(inputs.net(_action_dim(env), cfg), inputs.keys, ["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=env.action_spec),
    )


def _exploration(cfg: DDPGConfig, env: EnvBase, actor: TensorDictModule):
    """Gaussian (or Ornstein-Uhlenbeck) action noise, annealed, then with probability ``random_eps`` a uniform
    random action (HER's DDPG: Gaussian 0.2 and 0.3)."""
    if cfg.noise == "ou":
        # TorchRL scales a sigma-1 process by eps: the process of sigma eps, annealed like the Gaussian's std. It
        # restarts from 0 where the env's InitTracker marks an episode start.
        noise = OrnsteinUhlenbeckProcessModule(
            env.action_spec,
            eps_init=cfg.sigma_init,
            eps_end=cfg.sigma_end,
            annealing_num_steps=cfg.sigma_anneal_frames,
            theta=0.15,
            sigma=1.0,
            dt=0.01,
        )
    else:
        noise = AdditiveGaussianModule(
            env.action_spec,
            sigma_init=cfg.sigma_init,
            sigma_end=cfg.sigma_end,
            annealing_num_steps=cfg.sigma_anneal_frames,
        )
    modules = [actor, noise]
    if cfg.random_eps:
        modules.append(EGreedyModule(env.action_spec, eps_init=cfg.random_eps, eps_end=cfg.random_eps))
    return TensorDictSequential(*modules), noise.step


def _soft_update(cfg: AlgoConfig, loss: LossModule) -> SoftUpdate:
    return SoftUpdate(loss, tau=cfg.tau)


def _deterministic_algorithm(cfg: DDPGConfig, env: EnvBase, loss: LossModule, actor, inputs: _Inputs) -> Algorithm:
    make_td0_estimator(loss, cfg)
    exploration, anneal = _exploration(cfg, env, actor)
    high = env.action_spec.space.high
    extra_losses = {}
    if cfg.action_l2:
        scale = torch.maximum(high.abs(), env.action_spec.space.low.abs())
        extra_losses["loss_action_l2"] = ActionPenalty(actor, cfg.action_l2, scale)
    return Algorithm(
        loss,
        actor,
        exploration,
        _soft_update(cfg, loss),
        anneal,
        normalizer=inputs.norm,
        action_spec=env.action_spec,
        extra_losses=extra_losses,
    )


class ActionPenalty:
    """``weight * mean((a / a_max)^2)`` of the actor's actions on a batch: HER's DDPG actor penalty.

    DDPG's and TD3's actor losses have just run the actor on the batch's observations, with gradients: a forward
    hook on the actor keeps that output, and the penalty reuses it rather than running the actor again (a fifth of
    a Fetch update). It is reused only when it was computed, with a gradient, from this very batch's input tensors
    (the same storage, kept alive until used); otherwise the actor runs again."""

    def __init__(self, actor: TensorDictModule, weight: float, scale: torch.Tensor, reuse: bool = True) -> None:
        self.actor, self.weight, self.scale = actor, weight, scale
        self._seen: tuple[list[torch.Tensor], torch.Tensor] | None = None  # (inputs, action) of the last grad call
        if reuse:
            actor.register_forward_hook(self._keep)

    def _keep(self, module: nn.Module, args: tuple, output) -> None:
        """Keeps the inputs and action of an actor call that carries a gradient (an actor loss's)."""
        if not args or not isinstance(output, TensorDictBase):
            return
        action = output.get("action", None)
        if action is not None and action.requires_grad:
            self._seen = ([args[0].get(key) for key in self.actor.in_keys], action)

    def _reusable(self, batch: TensorDictBase) -> torch.Tensor | None:
        seen, self._seen = self._seen, None
        if seen is None:
            return None
        inputs, action = seen
        same = all(
            kept.data_ptr() == batch.get(key).data_ptr() and kept.shape == batch.get(key).shape
            for kept, key in zip(inputs, self.actor.in_keys)
        )
        return action if same else None

    def __call__(self, batch: TensorDictBase) -> torch.Tensor:
        actions = self._reusable(batch)
        if actions is None:
            actions = self.actor(batch.select(*self.actor.in_keys).clone())["action"]
            self._seen = None  # (the hook kept this call too)
        return self.weight * (actions / self.scale).square().mean()


def _ddpg(cfg: DDPGConfig, env: EnvBase) -> Algorithm:
    inputs = _Inputs(cfg, env)
    actor = _deterministic_actor(inputs, cfg, env)
    loss = DDPGLoss(
        actor,
        _critic(inputs, _action_dim(env), cfg),
        delay_actor=True,
        delay_value=True,
        loss_function=cfg.loss_function,
    )
    return _deterministic_algorithm(cfg, env, loss, actor, inputs)


def _td3(cfg: TD3Config, env: EnvBase) -> Algorithm:
    inputs = _Inputs(cfg, env)
    actor = _deterministic_actor(inputs, cfg, env)
    loss = TD3Loss(
        actor,
        _critic(inputs, _action_dim(env), cfg),
        action_spec=env.action_spec,
        num_qvalue_nets=2,
        policy_noise=cfg.policy_noise,
        noise_clip=cfg.noise_clip,
        loss_function=cfg.loss_function,
    )
    return _deterministic_algorithm(cfg, env, loss, actor, inputs)


def _tanh_normal_actor(inputs: _Inputs, cfg: SACConfig, env: EnvBase) -> tuple[ProbabilisticActor, TensorDictModule]:
    """SAC's actor, a tanh-squashed Gaussian over the action box, and the policy that collects with it: the actor
    itself, or with ``exploration=gsde`` the gSDE noise on the actor's features (the Gaussian's scale is then
    state-dependent, ``torchrl_lb.trainer.gsde``)."""
    if cfg.exploration == "gsde":
        if inputs.keys == ["pixels"]:
            raise ValueError("algo.exploration=gsde is built for vector observations.")
        features = MLP(
            in_features=inputs.size,
            out_features=cfg.hidden[-1],
            num_cells=list(cfg.hidden[:-1]),
            activation_class=nn.ReLU,
            activate_last_layer=True,
        )
        head = GSDEHead(cfg.hidden[-1], _action_dim(env), log_std_init=cfg.gsde_log_std_init, expln=cfg.gsde_expln)
        module = TensorDictSequential(
            TensorDictModule(ConcatInputs(features, inputs.keys, inputs.norm), inputs.keys, [LATENT_KEY]),
            TensorDictModule(head, [LATENT_KEY], ["loc", "scale"]),
        )
    else:
        module = TensorDictModule(
            nn.Sequential(inputs.net(2 * _action_dim(env), cfg), NormalParamExtractor()),
            inputs.keys,
            ["loc", "scale"],
        )
    space = env.action_spec.space
    actor = ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=env.action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": space.low, "high": space.high},
        return_log_prob=False,
    )
    if cfg.exploration != "gsde":
        return actor, actor
    noise = GSDEExploration(head, resample_every=cfg.gsde_resample_every)
    squash = TanhModule(in_keys=[NOISY_LOC_KEY], out_keys=["action"], spec=env.action_spec)
    return actor, TensorDictSequential(module, noise, squash)


def _sac_family_kwargs(cfg: SACConfig, env: EnvBase) -> dict:
    """What SAC, REDQ and CrossQ's TorchRL losses are all built with: the action box, the entropy temperature
    and the critic's loss."""
    return {
        "action_spec": env.action_spec,
        "alpha_init": cfg.alpha_init,
        "fixed_alpha": cfg.fixed_alpha,
        "loss_function": cfg.loss_function,
    }


def _stochastic_algorithm(
    cfg: SACConfig,
    env: EnvBase,
    loss: LossModule,
    actor,
    exploration,
    inputs: _Inputs,
    target_updater: TargetNetUpdater | None,
) -> Algorithm:
    make_td0_estimator(loss, cfg)
    return Algorithm(
        loss, actor, exploration, target_updater, _no_anneal, normalizer=inputs.norm, action_spec=env.action_spec
    )


def _sac(cfg: SACConfig, env: EnvBase) -> Algorithm:
    inputs = _Inputs(cfg, env)
    actor, exploration = _tanh_normal_actor(inputs, cfg, env)
    loss = SACLoss(actor, _critic(inputs, _action_dim(env), cfg), num_qvalue_nets=2, **_sac_family_kwargs(cfg, env))
    return _stochastic_algorithm(cfg, env, loss, actor, exploration, inputs, _soft_update(cfg, loss))


def _redq(cfg: REDQConfig, env: EnvBase) -> Algorithm:
    inputs = _Inputs(cfg, env)
    actor, exploration = _tanh_normal_actor(inputs, cfg, env)
    loss = REDQLoss(
        actor,
        _critic(inputs, _action_dim(env), cfg),
        num_qvalue_nets=cfg.num_qvalue_nets,
        sub_sample_len=cfg.sub_sample_len,
        **_sac_family_kwargs(cfg, env),
    )
    # REDQLoss registers its target-entropy buffer on first use: make it now, so that a fresh loss has the
    # buffer a checkpoint holds (else resuming fails with an unexpected key).
    _ = loss.target_entropy
    return _stochastic_algorithm(cfg, env, loss, actor, exploration, inputs, _soft_update(cfg, loss))


def _renormalized_critic(inputs: _Inputs, act_dim: int, cfg: CrossQConfig) -> ValueOperator:
    """CrossQ's critic: Batch Renormalization on the (observation, action) input and after each hidden layer."""
    if inputs.keys == ["pixels"]:
        raise ValueError("algo=crossq is built for vector observations.")

    def renorm(width: int) -> BatchRenorm1d:
        return BatchRenorm1d(
            width, momentum=cfg.batch_renorm_momentum, eps=cfg.batch_renorm_eps, warmup_steps=cfg.batch_renorm_warmup
        )

    width = inputs.size + act_dim
    layers: list[nn.Module] = [renorm(width)]
    for hidden in cfg.hidden:
        layers += [nn.Linear(width, hidden), nn.ReLU(), renorm(hidden)]
        width = hidden
    layers.append(nn.Linear(width, 1))
    return ValueOperator(
        ConcatInputs(nn.Sequential(*layers), inputs.keys, inputs.norm), in_keys=[*inputs.keys, "action"]
    )


def _crossq(cfg: CrossQConfig, env: EnvBase) -> Algorithm:
    inputs = _Inputs(cfg, env)
    actor, exploration = _tanh_normal_actor(inputs, cfg, env)
    loss = CrossQLoss(
        actor, _renormalized_critic(inputs, _action_dim(env), cfg), num_qvalue_nets=2, **_sac_family_kwargs(cfg, env)
    )
    return _stochastic_algorithm(cfg, env, loss, actor, exploration, inputs, None)  # CrossQ: no target networks


def spread_entropy(num_actions: int, spread: float) -> float:
    """Entropy of putting ``1 - spread`` on one action and ``spread`` evenly on the others (the paper's target
    entropy for discrete SAC on Atari: spread 0.1)."""
    if num_actions < 2:
        raise ValueError("A target entropy needs at least two actions.")
    rest = spread / (num_actions - 1)
    return -((1 - spread) * math.log(1 - spread) + spread * math.log(rest))


def _target_entropy(cfg: DiscreteSACConfig, num_actions: int) -> str | float:
    spread = cfg.target_entropy_spread
    return "auto" if spread is None else spread_entropy(num_actions, spread)


def _discrete_sac(cfg: DiscreteSACConfig, env: EnvBase) -> Algorithm:
    inputs, num_actions = _Inputs(cfg, env), _action_dim(env)
    actor = ProbabilisticActor(
        TensorDictModule(inputs.net(num_actions, cfg), inputs.keys, ["logits"]),
        in_keys=["logits"],
        spec=env.action_spec,
        distribution_class=OneHotCategorical,
        return_log_prob=False,
    )
    critic = ValueOperator(inputs.net(num_actions, cfg), in_keys=inputs.keys, out_keys=["action_value"])
    loss = DiscreteSACLoss(
        actor,
        critic,
        action_space=env.action_spec,
        num_actions=num_actions,
        num_qvalue_nets=2,
        target_entropy_weight=cfg.target_entropy_weight,
        target_entropy=_target_entropy(cfg, num_actions),
        loss_function=cfg.loss_function,
    )
    make_td0_estimator(loss, cfg)
    return Algorithm(
        loss, actor, actor, _soft_update(cfg, loss), _no_anneal, normalizer=inputs.norm, action_spec=env.action_spec
    )


#: name -> (builder, whether it needs discrete actions)
ALGORITHMS: dict[str, tuple[Callable[[AlgoConfig, EnvBase], Algorithm], bool]] = {
    "dqn": (_dqn, True),
    "discrete_sac": (_discrete_sac, True),
    "ddpg": (_ddpg, False),
    "td3": (_td3, False),
    "sac": (_sac, False),
    "redq": (_redq, False),
    "crossq": (_crossq, False),
}


def build_algorithm(cfg: AlgoConfig, env: EnvBase) -> Algorithm:
    """The algorithm ``cfg.name`` for ``env``; a clear error for an action space it cannot handle."""
    if cfg.name not in ALGORITHMS:
        raise ValueError(f"Unknown algorithm {cfg.name!r}; known: {sorted(ALGORITHMS)}.")
    builder, discrete = ALGORITHMS[cfg.name]
    if discrete != is_discrete(env):
        kind = "discrete" if discrete else "continuous"
        raise ValueError(f"algo={cfg.name} needs {kind} actions, but this env's actions are not {kind}.")
    return builder(cfg, env)
