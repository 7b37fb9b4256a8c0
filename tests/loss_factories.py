"""Small instances of the five supported TorchRL losses, and batches they can consume."""
from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import Bounded, OneHot
from torchrl.modules import MLP, OneHotCategorical, ProbabilisticActor, QValueActor, TanhNormal, ValueOperator
from torchrl.objectives import DDPGLoss, DiscreteSACLoss, DQNLoss, SACLoss, TD3Loss
from transitions import transitions

OBS, ACT, NUM_ACTIONS = 5, 2, 3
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


def make_sac() -> SACLoss:
    module = TensorDictModule(
        nn.Sequential(_mlp(OBS, 2 * ACT), NormalParamExtractor()), ["observation"], ["loc", "scale"]
    )
    actor = ProbabilisticActor(
        module, in_keys=["loc", "scale"], spec=_continuous_spec(), distribution_class=TanhNormal,
        return_log_prob=True,
    )
    return SACLoss(actor, _q_continuous(), action_spec=_continuous_spec())


def make_discrete_sac() -> DiscreteSACLoss:
    module = TensorDictModule(_mlp(OBS, NUM_ACTIONS), ["observation"], ["logits"])
    actor = ProbabilisticActor(
        module, in_keys=["logits"], spec=OneHot(NUM_ACTIONS), distribution_class=OneHotCategorical,
        return_log_prob=True,
    )
    qvalue = ValueOperator(_mlp(OBS, NUM_ACTIONS), in_keys=["observation"], out_keys=["action_value"])
    return DiscreteSACLoss(actor, qvalue, action_space="one-hot", num_actions=NUM_ACTIONS)


LOSS_FACTORIES = {
    "dqn": make_dqn,
    "ddpg": make_ddpg,
    "td3": make_td3,
    "sac": make_sac,
    "discrete_sac": make_discrete_sac,
}
DISCRETE = {"dqn", "discrete_sac"}


def make_batch(name: str, batch: int, *, terminated: bool | torch.Tensor, seed: int = 0) -> TensorDict:
    """A random transition batch for loss ``name``; ``terminated`` marks terminal transitions."""
    gen = torch.Generator().manual_seed(seed)
    if name in DISCRETE:
        index = torch.randint(NUM_ACTIONS, (batch,), generator=gen)
        action = nn.functional.one_hot(index, NUM_ACTIONS).float()
    else:
        action = torch.rand(batch, ACT, generator=gen) * 2 - 1
    observation = torch.randn(batch, OBS, generator=gen)
    next_observation = torch.randn(batch, OBS, generator=gen)
    reward = torch.randn(batch, generator=gen)
    return transitions(torch.as_tensor(terminated).expand(batch), reward, observation=observation,
                       next_observation=next_observation, action=action)
