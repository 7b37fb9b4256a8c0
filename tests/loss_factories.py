"""Small instances of the supported TorchRL losses, and batches they can consume."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import Bounded, OneHot
from torchrl.modules import (
    MLP,
    OneHotCategorical,
    ProbabilisticActor,
    QValueActor,
    QValueModule,
    SafeSequential,
    TanhNormal,
    ValueOperator,
)
from torchrl.modules.models.multiagent import QMixer
from torchrl.objectives import (
    CQLLoss,
    CrossQLoss,
    DDPGLoss,
    DiscreteCQLLoss,
    DiscreteIQLLoss,
    DiscreteSACLoss,
    DQNLoss,
    IQLLoss,
    REDQLoss,
    SACLoss,
    TD3BCLoss,
    TD3Loss,
)
from torchrl.objectives.multiagent import QMixerLoss
from transitions import transitions

OBS, ACT, NUM_ACTIONS = 5, 2, 3
N_AGENTS, STATE = 3, 4
GAMMA = 0.9


def _mlp(inp: int, out: int) -> nn.Module:
    return MLP(in_features=inp, out_features=out, num_cells=[16, 16])


def _continuous_spec() -> Bounded:
    return Bounded(-1.0, 1.0, shape=(ACT,))


def _q_continuous() -> ValueOperator:
    class Critic(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = _mlp(OBS + ACT, 1)

        def forward(self, obs, action):
            return self.net(torch.cat([obs, action], -1))

    return ValueOperator(Critic(), in_keys=["observation", "action"])


def make_dqn() -> DQNLoss:
    actor = QValueActor(_mlp(OBS, NUM_ACTIONS), in_keys=["observation"], spec=OneHot(NUM_ACTIONS))
    return DQNLoss(actor, action_space="one-hot", delay_value=True)


def make_ddpg() -> DDPGLoss:
    actor = TensorDictModule(nn.Sequential(_mlp(OBS, ACT), nn.Tanh()), ["observation"], ["action"])
    return DDPGLoss(actor, _q_continuous())


def make_td3() -> TD3Loss:
    actor = TensorDictModule(nn.Sequential(_mlp(OBS, ACT), nn.Tanh()), ["observation"], ["action"])
    return TD3Loss(actor, _q_continuous(), action_spec=_continuous_spec(), num_qvalue_nets=2)


def _tanh_normal_actor() -> ProbabilisticActor:
    module = TensorDictModule(
        nn.Sequential(_mlp(OBS, 2 * ACT), NormalParamExtractor()), ["observation"], ["loc", "scale"]
    )
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=_continuous_spec(),
        distribution_class=TanhNormal,
        return_log_prob=True,
    )


def _categorical_actor() -> ProbabilisticActor:
    module = TensorDictModule(_mlp(OBS, NUM_ACTIONS), ["observation"], ["logits"])
    return ProbabilisticActor(
        module,
        in_keys=["logits"],
        spec=OneHot(NUM_ACTIONS),
        distribution_class=OneHotCategorical,
        return_log_prob=True,
    )


def _state_value() -> ValueOperator:
    return ValueOperator(_mlp(OBS, 1), in_keys=["observation"])


def make_sac() -> SACLoss:
    return SACLoss(_tanh_normal_actor(), _q_continuous(), action_spec=_continuous_spec())


def make_discrete_sac() -> DiscreteSACLoss:
    qvalue = ValueOperator(_mlp(OBS, NUM_ACTIONS), in_keys=["observation"], out_keys=["action_value"])
    return DiscreteSACLoss(_categorical_actor(), qvalue, action_space="one-hot", num_actions=NUM_ACTIONS)


def make_crossq() -> CrossQLoss:
    return CrossQLoss(_tanh_normal_actor(), _q_continuous(), action_spec=_continuous_spec())


def make_redq() -> REDQLoss:
    return REDQLoss(
        _tanh_normal_actor(), _q_continuous(), num_qvalue_nets=3, sub_sample_len=2, action_spec=_continuous_spec()
    )


def make_td3_bc() -> TD3BCLoss:
    actor = TensorDictModule(nn.Sequential(_mlp(OBS, ACT), nn.Tanh()), ["observation"], ["action"])
    return TD3BCLoss(actor, _q_continuous(), action_spec=_continuous_spec())


def make_cql() -> CQLLoss:
    """Target ``min Q'(s', a') - alpha * log pi(a' | s')``; the regulariser samples random and policy actions."""
    return CQLLoss(
        _tanh_normal_actor(), _q_continuous(), action_spec=_continuous_spec(), num_random=4, deterministic_backup=False
    )


def make_cql_max_q_backup() -> CQLLoss:
    """The other target, ``min Q'`` of the best of sampled next actions; and a Lagrange multiplier."""
    return CQLLoss(
        _tanh_normal_actor(),
        _q_continuous(),
        action_spec=_continuous_spec(),
        num_random=4,
        max_q_backup=True,
        with_lagrange=True,
    )


def make_discrete_cql() -> DiscreteCQLLoss:
    qvalue = QValueActor(_mlp(OBS, NUM_ACTIONS), in_keys=["observation"], spec=OneHot(NUM_ACTIONS))
    return DiscreteCQLLoss(qvalue, action_space="one-hot", delay_value=True)


def make_iql() -> IQLLoss:
    return IQLLoss(_tanh_normal_actor(), _q_continuous(), _state_value(), expectile=0.7)


def make_discrete_iql() -> DiscreteIQLLoss:
    qvalue = ValueOperator(_mlp(OBS, NUM_ACTIONS), in_keys=["observation"], out_keys=["state_action_value"])
    return DiscreteIQLLoss(_categorical_actor(), qvalue, _state_value(), action_space="one-hot", expectile=0.7)


def make_qmixer() -> QMixerLoss:
    """Agents with a shared local Q network, mixed by a state-conditioned QMix network into the team's value."""
    local = SafeSequential(
        TensorDictModule(_mlp(OBS, NUM_ACTIONS), [("agents", "observation")], [("agents", "action_value")]),
        QValueModule(
            action_value_key=("agents", "action_value"),
            action_space="one-hot",
            out_keys=[("agents", "action"), ("agents", "action_value"), ("agents", "chosen_action_value")],
        ),
    )
    mixer = TensorDictModule(
        QMixer(state_shape=(STATE,), mixing_embed_dim=8, n_agents=N_AGENTS, device="cpu"),
        in_keys=[("agents", "chosen_action_value"), "state"],
        out_keys=["chosen_action_value"],
    )
    return QMixerLoss(local, mixer, action_space="one-hot", delay_value=True)


LOSS_FACTORIES = {
    "dqn": make_dqn,
    "ddpg": make_ddpg,
    "td3": make_td3,
    "sac": make_sac,
    "discrete_sac": make_discrete_sac,
    "crossq": make_crossq,
    "redq": make_redq,
    "td3_bc": make_td3_bc,
    "cql": make_cql,
    "cql_max_q_backup": make_cql_max_q_backup,
    "discrete_cql": make_discrete_cql,
    "iql": make_iql,
    "discrete_iql": make_discrete_iql,
    "qmixer": make_qmixer,
}
DISCRETE = {"dqn", "discrete_sac", "discrete_cql", "discrete_iql"}
MULTI_AGENT = {"qmixer"}

#: The losses that keep only "next", the actor's inputs and the action of their batch before the target.
BOUND_UNDER_NEXT = {"redq", "iql", "discrete_iql"}

#: The loss term that regresses onto the TD target (the others do not see the reward).
CRITIC_TERM = {"dqn": "loss", "ddpg": "loss_value", "qmixer": "loss"}


def make_batch(name: str, batch: int, *, terminated: bool | torch.Tensor, seed: int = 0) -> TensorDict:
    """A random transition batch for loss ``name``; ``terminated`` marks terminal transitions."""
    gen = torch.Generator().manual_seed(seed)
    if name in MULTI_AGENT:
        return _multi_agent_batch(batch, terminated, gen)
    if name in DISCRETE:
        index = torch.randint(NUM_ACTIONS, (batch,), generator=gen)
        action = nn.functional.one_hot(index, NUM_ACTIONS).float()
    else:
        action = torch.rand(batch, ACT, generator=gen) * 2 - 1
    observation = torch.randn(batch, OBS, generator=gen)
    next_observation = torch.randn(batch, OBS, generator=gen)
    reward = torch.randn(batch, generator=gen)
    return transitions(
        torch.as_tensor(terminated).expand(batch),
        reward,
        observation=observation,
        next_observation=next_observation,
        action=action,
    )


def _multi_agent_batch(batch: int, terminated: bool | torch.Tensor, gen: torch.Generator) -> TensorDict:
    """Per-agent observations and one-hot actions under ``"agents"``; a global state, reward and flags."""

    def agents(*entries: torch.Tensor) -> dict:
        return {"agents": TensorDict(dict(zip(("observation", "action"), entries)), [batch, N_AGENTS])}

    index = torch.randint(NUM_ACTIONS, (batch, N_AGENTS), generator=gen)
    action = nn.functional.one_hot(index, NUM_ACTIONS).float()
    observation, next_observation = (torch.randn(batch, N_AGENTS, OBS, generator=gen) for _ in range(2))
    state, next_state = (torch.randn(batch, STATE, generator=gen) for _ in range(2))
    reward = torch.randn(batch, generator=gen)
    return transitions(
        torch.as_tensor(terminated).expand(batch),
        reward,
        entries={**agents(observation, action), "state": state},
        next_entries={**agents(next_observation), "state": next_state},
    )
