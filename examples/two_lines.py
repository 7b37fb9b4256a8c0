"""A plain TorchRL DQN on CartPole-v1, lower bounded by the two marked lines (without them: plain DQN).

The loop is the one of TorchRL's sota-implementations DQN. The two lines store, in the replay buffer, the
discounted return-to-go f of every episode that terminates, and make DQNLoss's TD target max(f, y).
"""

import argparse

import torch
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import (
    Compose,
    ExplorationType,
    GymEnv,
    InitTracker,
    RewardSum,
    StepCounter,
    TransformedEnv,
    set_exploration_type,
)
from torchrl.modules import MLP, EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo, lower_bound

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--frames", type=int, default=30_000, help="total env steps")
parser.add_argument("--random-frames", type=int, default=1_000, help="uniformly random steps before learning")
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()
GAMMA, FRAMES_PER_BATCH, UPDATES_PER_BATCH, BATCH_SIZE, EVAL_EVERY = 0.99, 250, 125, 64, 10
torch.set_num_threads(1)
torch.manual_seed(args.seed)


def make_env(seed):
    # InitTracker marks episode starts (no return is stitched across a reset); RewardSum gives the train return.
    env = TransformedEnv(GymEnv("CartPole-v1"), Compose(InitTracker(), StepCounter(), RewardSum()))
    env.set_seed(seed)
    return env


env, eval_env = make_env(args.seed), make_env(args.seed + 1_000)
actor = QValueActor(
    MLP(in_features=4, out_features=2, num_cells=[256, 256]), in_keys=["observation"], spec=env.action_spec
)
greedy = EGreedyModule(env.action_spec, eps_init=1.0, eps_end=0.04, annealing_num_steps=8_000)
collector = Collector(
    env,
    TensorDictSequential(actor, greedy),
    frames_per_batch=FRAMES_PER_BATCH,
    total_frames=args.frames,
    init_random_frames=args.random_frames,
)
rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100_000), batch_size=BATCH_SIZE)
loss = DQNLoss(actor, action_space=env.action_spec, loss_function="smooth_l1", delay_value=True)
loss.make_value_estimator(gamma=GAMMA)
target_updater = HardUpdate(loss, value_network_update_interval=UPDATES_PER_BATCH)  # copy once per batch
optim = torch.optim.Adam(loss.parameters(), lr=1e-3)

DiscountedReturnToGo(gamma=GAMMA).attach(rb)  # lower bounding, line 1 of 2: store f, the return-to-go
lower_bound(loss, rb)  # lower bounding, line 2 of 2: TD target y -> max(f, y)

frames, updates, raised, eval_return = 0, 0, 0.0, float("nan")
for i, data in enumerate(collector):
    rb.extend(data.reshape(-1))
    frames += data.numel()
    greedy.step(data.numel())  # anneal epsilon
    if frames < args.random_frames:
        continue
    for _ in range(UPDATES_PER_BATCH):
        optim.zero_grad()
        loss(rb.sample())["loss"].backward()
        torch.nn.utils.clip_grad_norm_(loss.parameters(), 10.0)
        optim.step()
        target_updater.step()
        raised += getattr(loss.value_estimator, "diagnostics", {}).get("frac_bound_higher", 0.0)  # share f > y
    updates += UPDATES_PER_BATCH
    collector.update_policy_weights_()
    if i % EVAL_EVERY == 0 or frames >= collector.total_frames:
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):  # 3 greedy episodes
            eval_return = sum(eval_env.rollout(500, actor)["next", "reward"].sum().item() for _ in range(3)) / 3
        done = data["next", "done"]
        train_return = data["next", "episode_reward"][done].mean().item() if done.any() else float("nan")
        print(
            f"frames {frames:6d}  train return {train_return:5.1f}  eval return {eval_return:5.1f}  "
            f"eps {greedy.eps.item():.2f}",
            flush=True,
        )
collector.shutdown()

# f of each stored transition: -inf (no bound) until its episode terminates, and without line 1
bounds = rb.storage.get(slice(0, len(rb))).get(LOWER_BOUND_KEY, torch.full((len(rb), 1), -torch.inf))
print(
    f"lower bound: {type(loss.value_estimator).__name__}, finite bounds {int(bounds.isfinite().sum())}/{len(rb)}"
    f" (max {bounds.max().item():.2f}), targets raised {float(raised) / max(updates, 1):.1%}"
)
print(f"final eval return: {eval_return:.1f}")
