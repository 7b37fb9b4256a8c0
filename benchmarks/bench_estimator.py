"""Overhead of LowerBoundedTDEstimator over TorchRL's TD0Estimator in one critic update, interleaved.

Two settings from the paper: DDPG on Fetch (batch 5000, 3x256 MLPs, 31-d observation + goal, 4-d action)
and discrete SAC on Atari (batch 250, Nature-DQN conv net on 4x84x84 frames). Both losses see the same
batch, bound key included (the stock estimator ignores it), and start from the same weights.

    python benchmarks/bench_estimator.py [--repeats N] [--estimate-only]

The last rows time ``value_estimate`` alone on the DDPG batch: the lower-bounded estimator's, and the target
clamp's (``ClippedTDEstimator``, the HER reference's ``clip_return``), against TorchRL's ``TD0Estimator``.
"""

from __future__ import annotations

import argparse
import math

import torch
import statistics

from common import interleaved_times, paired_ratio
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import OneHot
from torchrl.modules import MLP, OneHotCategorical, ProbabilisticActor, ValueOperator
from torchrl.objectives import DDPGLoss, DiscreteSACLoss

from torchrl_lb import LOWER_BOUND_KEY, lower_bound
from torchrl_lb.objectives import ClippedTDEstimator, install_estimator


def ddpg_case(batch: int = 5000, obs: int = 31, act: int = 4):
    class Critic(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = MLP(in_features=obs + act, out_features=1, num_cells=[256, 256, 256])

        def forward(self, observation, action):
            return self.net(torch.cat([observation, action], -1))

    actor = TensorDictModule(
        nn.Sequential(MLP(in_features=obs, out_features=act, num_cells=[256, 256, 256]), nn.Tanh()),
        ["observation"],
        ["action"],
    )
    loss = DDPGLoss(actor, ValueOperator(Critic(), in_keys=["observation", "action"]))
    loss.make_value_estimator(gamma=0.98)
    data = TensorDict(
        {
            "observation": torch.randn(batch, obs),
            "action": torch.rand(batch, act) * 2 - 1,
            LOWER_BOUND_KEY: torch.where(torch.rand(batch, 1) < 0.5, -math.inf, -torch.rand(batch, 1) * 10),
            "next": {
                "observation": torch.randn(batch, obs),
                "reward": -torch.ones(batch, 1),
                "done": torch.zeros(batch, 1, dtype=torch.bool),
                "terminated": torch.zeros(batch, 1, dtype=torch.bool),
            },
        },
        [batch],
    )

    def update(loss_module, optimizer):
        def step():
            value_loss, _ = loss_module.loss_value(data)
            optimizer.zero_grad()
            value_loss.backward()
            optimizer.step()

        return step

    return loss, update, lambda m: torch.optim.Adam(m.value_network_params.values(True, True), lr=1e-3)


def _estimator_batch(batch: int = 5000) -> TensorDict:
    return TensorDict(
        {
            LOWER_BOUND_KEY: torch.where(torch.rand(batch, 1) < 0.5, -math.inf, -torch.rand(batch, 1) * 10),
            "next": {
                "reward": -torch.ones(batch, 1),
                "done": torch.zeros(batch, 1, dtype=torch.bool),
                "terminated": torch.zeros(batch, 1, dtype=torch.bool),
            },
        },
        [batch],
    )


def discrete_sac_case(batch: int = 250, actions: int = 6):
    def trunk():  # Nature-DQN: 32x8s4, 64x4s2, 64x3s1, fc 512
        return nn.Sequential(
            nn.Conv2d(4, 32, 8, 4),
            nn.ReLU(),
            nn.Conv2d(32, 64, 4, 2),
            nn.ReLU(),
            nn.Conv2d(64, 64, 3, 1),
            nn.ReLU(),
            nn.Flatten(),
            nn.Linear(64 * 7 * 7, 512),
            nn.ReLU(),
            nn.Linear(512, actions),
        )

    actor = ProbabilisticActor(
        TensorDictModule(trunk(), ["pixels"], ["logits"]),
        in_keys=["logits"],
        spec=OneHot(actions),
        distribution_class=OneHotCategorical,
        return_log_prob=True,
    )
    qvalue = ValueOperator(trunk(), in_keys=["pixels"], out_keys=["action_value"])
    loss = DiscreteSACLoss(actor, qvalue, action_space="one-hot", num_actions=actions)
    loss.make_value_estimator(gamma=0.99)
    index = torch.randint(actions, (batch,))
    data = TensorDict(
        {
            "pixels": torch.rand(batch, 4, 84, 84) * 2 - 1,
            "action": nn.functional.one_hot(index, actions).float(),
            LOWER_BOUND_KEY: torch.where(torch.rand(batch, 1) < 0.5, -math.inf, torch.rand(batch, 1) * 10),
            "next": {
                "pixels": torch.rand(batch, 4, 84, 84) * 2 - 1,
                "reward": torch.rand(batch, 1),
                "done": torch.zeros(batch, 1, dtype=torch.bool),
                "terminated": torch.zeros(batch, 1, dtype=torch.bool),
            },
        },
        [batch],
    )

    def update(loss_module, optimizer):
        def step():
            out = loss_module(data)
            total = out["loss_qvalue"] + out["loss_actor"] + out["loss_alpha"]
            optimizer.zero_grad()
            total.backward()
            optimizer.step()

        return step

    return loss, update, lambda m: torch.optim.Adam(m.parameters(), lr=5e-4)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=100)
    parser.add_argument("--estimate-only", action="store_true", help="only the value_estimate rows")
    args = parser.parse_args(argv)
    print(
        "| setting | stock TD0 (ms/update, median) | lower-bounded (ms/update, median) | ratio (median of pairs) "
        "| A/A control ratio |"
    )
    print("|---|---|---|---|---|")
    cases = (
        ()
        if args.estimate_only
        else (
            ("DDPG critic update, batch 5000, 3x256 MLP", ddpg_case, args.repeats),
            ("discrete SAC update, batch 250, Nature-DQN conv", discrete_sac_case, max(5, args.repeats // 3)),
        )
    )
    for name, case, repeats in cases:
        # Three identical losses built from one seed; the third is lower-bounded. "stock again" is an A/A
        # control: its ratio to "stock" shows the noise floor of the measurement.
        losses = {}
        for label in ("stock", "stock again", "bounded"):
            torch.manual_seed(0)
            losses[label], make_update, make_optim = case()
        lower_bound(losses["bounded"])
        times = interleaved_times(
            {label: make_update(loss, make_optim(loss)) for label, loss in losses.items()}, repeats=repeats
        )
        print(
            f"| {name} | {statistics.median(times['stock']) * 1e3:.2f} | "
            f"{statistics.median(times['bounded']) * 1e3:.2f} | {paired_ratio(times, 'bounded', 'stock'):.3f} | "
            f"{paired_ratio(times, 'stock again', 'stock'):.3f} |",
            flush=True,
        )
    # The work the bound adds, alone: the two estimators' value_estimate on the DDPG batch.
    torch.manual_seed(0)
    stock, _, _ = ddpg_case()
    torch.manual_seed(0)
    bounded = lower_bound(ddpg_case()[0])
    torch.manual_seed(0)
    clamped = install_estimator(ddpg_case()[0], ClippedTDEstimator, value_min=-50.0, value_max=0.0)
    data = _estimator_batch()
    next_value = torch.randn(len(data), 1)
    times = interleaved_times(
        {
            "stock": lambda: stock.value_estimator.value_estimate(data, next_value=next_value),
            "bounded": lambda: bounded.value_estimator.value_estimate(data, next_value=next_value),
            "clamped": lambda: clamped.value_estimator.value_estimate(data, next_value=next_value),
        },
        repeats=1000,
    )
    for label, name in (
        ("bounded", "value_estimate alone, batch 5000"),
        ("clamped", "value_estimate alone, clamped to [-50, 0] (ClippedTDEstimator), batch 5000"),
    ):
        extra = statistics.median(times[label]) - statistics.median(times["stock"])
        print(
            f"| {name} | {statistics.median(times['stock']) * 1e6:.0f} us | "
            f"{statistics.median(times[label]) * 1e6:.0f} us | {extra * 1e6:+.0f} us per update "
            f"(ratio {paired_ratio(times, label, 'stock'):.2f}) | |"
        )


if __name__ == "__main__":
    main()
