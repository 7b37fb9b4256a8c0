"""Offline lb-DR: TorchRL's DiscreteCQLLoss on a fixed CartPole-v1 dataset, lower bounded by its return-to-go.

A noisy scripted controller collects the dataset in-process; it is written to the replay buffer once. The
buffer's DiscountedReturnToGo computes the discounted return-to-go f of every transition of each terminated
episode as the dataset is written, and lower_bound(loss, rb) makes CQL's TD target max(f, y). Training never
steps the env again (it only evaluates the greedy policy). Without the two marked lines: plain discrete CQL.
"""

import argparse

import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import ExplorationType, GymEnv, InitTracker, TransformedEnv, set_exploration_type
from torchrl.modules import MLP, QValueActor
from torchrl.objectives import DiscreteCQLLoss, HardUpdate

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo, lower_bound

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--dataset-frames", type=int, default=20_000, help="size of the fixed dataset")
parser.add_argument("--updates", type=int, default=10_000, help="offline gradient steps")
parser.add_argument("--noise", type=float, default=0.5, help="share of random actions of the data's controller")
parser.add_argument("--no-bound", action="store_true", help="plain discrete CQL (drops the two marked lines)")
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()
GAMMA, BATCH_SIZE, EVAL_EVERY = 0.99, 128, 1_000
torch.set_num_threads(1)
torch.manual_seed(args.seed)


def make_env(seed):
    env = TransformedEnv(GymEnv("CartPole-v1"), InitTracker())  # InitTracker: no return stitched across a reset
    env.set_seed(seed)
    return env


class NoisyController(torch.nn.Module):
    """Pushes the cart toward where the pole falls; with probability ``noise`` a uniformly random action."""

    def __init__(self, noise: float) -> None:
        super().__init__()
        self.noise = noise

    def forward(self, observation):
        push_right = (observation[..., 2] + 0.5 * observation[..., 3] > 0).long()
        random = torch.rand(push_right.shape) < self.noise
        action = torch.where(random, torch.randint(2, push_right.shape), push_right)
        return torch.nn.functional.one_hot(action, 2)


# The fixed dataset: collected once, written once; the return-to-go is computed as it is written.
env = make_env(args.seed)
behaviour = TensorDictModule(NoisyController(args.noise), ["observation"], ["action"])
collector = Collector(env, behaviour, frames_per_batch=args.dataset_frames, total_frames=args.dataset_frames)
dataset = next(iter(collector)).reshape(-1)
collector.shutdown()
rb = TensorDictReplayBuffer(storage=LazyTensorStorage(args.dataset_frames), batch_size=BATCH_SIZE)
if not args.no_bound:
    DiscountedReturnToGo(gamma=GAMMA).attach(rb)  # lower bounding, line 1 of 2: store f, the return-to-go
rb.extend(dataset)

actor = QValueActor(
    MLP(in_features=4, out_features=2, num_cells=[256, 256]), in_keys=["observation"], spec=env.action_spec
)
loss = DiscreteCQLLoss(actor, action_space=env.action_spec, loss_function="smooth_l1", delay_value=True)
loss.make_value_estimator(gamma=GAMMA)
if not args.no_bound:
    lower_bound(loss, rb)  # lower bounding, line 2 of 2: TD target y -> max(f, y)
target_updater = HardUpdate(loss, value_network_update_interval=250)
optim = torch.optim.Adam(loss.parameters(), lr=3e-4)

eval_env = make_env(args.seed + 1_000)
raised, eval_return = 0.0, float("nan")
for update in range(1, args.updates + 1):
    out = loss(rb.sample())
    optim.zero_grad()
    (out["loss_qvalue"] + out["loss_cql"]).backward()
    optim.step()
    target_updater.step()
    raised += float(getattr(loss.value_estimator, "diagnostics", {}).get("frac_bound_higher", 0.0))  # share f > y
    if update % EVAL_EVERY == 0 or update == args.updates:
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):  # 3 greedy episodes
            eval_return = sum(eval_env.rollout(500, actor)["next", "reward"].sum().item() for _ in range(3)) / 3
        print(
            f"updates {update:6d}  loss_qvalue {out['loss_qvalue'].item():7.3f}  eval return {eval_return:5.1f}",
            flush=True,
        )

# f of each stored transition: -inf (no bound) where its episode was cut by the end of collection or a time limit
bounds = rb.storage.get(slice(0, len(rb))).get(LOWER_BOUND_KEY, torch.full((len(rb), 1), -torch.inf))
print(f"dataset: {len(rb)} transitions, {int(dataset['next', 'terminated'].sum())} terminated episodes")
print(
    f"lower bound: {type(loss.value_estimator).__name__}, finite bounds {int(bounds.isfinite().sum())}/{len(rb)}"
    f" (max {bounds.max().item():.2f}), targets raised {raised / args.updates:.1%}"
)
print(f"final eval return: {eval_return:.1f}")
