"""Evaluation: deterministic episodes of the learned policy, or with a fixed share of random actions."""

from __future__ import annotations

import numpy as np
import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type
from torchrl.modules import EGreedyModule

from torchrl_lb.trainer.algorithms import Algorithm
from torchrl_lb.trainer.choices import EvalPolicy
from torchrl_lb.trainer.config import EvalConfig

__all__ = ["eval_policy", "evaluate", "EpsilonRandomActions"]


def eval_policy(eval_cfg: EvalConfig, algo: Algorithm, env: EnvBase) -> TensorDictModuleBase:
    """The deterministic policy, or it with a fixed share ``epsilon`` of random actions (Atari's 5%)."""
    if EvalPolicy(eval_cfg.policy) is EvalPolicy.epsilon:
        return EpsilonRandomActions(algo.policy, env.action_spec, eval_cfg.epsilon)
    return algo.policy


class EpsilonRandomActions(TensorDictModuleBase):
    """The deterministic action of ``policy``, replaced by a uniformly random one with probability ``epsilon``.

    TorchRL's ``EGreedyModule`` acts only under ``ExplorationType.RANDOM``, which would also make a stochastic
    actor sample; evaluation wants the actor's deterministic action and the random share on top.
    """

    def __init__(self, policy: TensorDictModuleBase, action_spec, epsilon: float) -> None:
        super().__init__()
        self.policy = policy
        self.greedy = EGreedyModule(action_spec, eps_init=epsilon, eps_end=epsilon)
        self.in_keys, self.out_keys = list(policy.in_keys), list(policy.out_keys)

    def forward(self, tensordict):
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            tensordict = self.policy(tensordict)
        with set_exploration_type(ExplorationType.RANDOM):
            return self.greedy(tensordict)


@torch.no_grad()
def evaluate(policy, env: EnvBase, episodes: int, max_steps: int) -> dict[str, float]:
    """Average return (and success rate, if the env reports it) over ``episodes`` deterministic episodes."""
    returns, successes = [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(episodes):
            rollout = env.rollout(max_steps, policy, break_when_any_done=True)
            returns.append(float(rollout["next", "reward"].sum()))
            if ("next", "is_success") in rollout.keys(True):
                successes.append(float(rollout["next", "is_success"][-1].any()))
    metrics = {"eval/return": float(np.mean(returns))}
    if successes:
        metrics["eval/success_rate"] = float(np.mean(successes))
    return metrics
