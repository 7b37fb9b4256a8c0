"""The README's two lines on a tiny batch, with nothing but the package's core dependencies installed.

CI runs this from a clean venv holding only the built wheel: a plain DQN pipeline (TorchRL's ``DQNLoss`` and
``TensorDictReplayBuffer``) gets the bound made at write time and used in its TD target.
"""

import sys

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss, HardUpdate

from torchrl_lb import DiscountedReturnToGo, lower_bound

GAMMA, STEPS, OBS, ACTIONS = 0.9, 5, 3, 2
torch.manual_seed(0)

rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=STEPS)
loss = DQNLoss(
    QValueActor(nn.Linear(OBS, ACTIONS), in_keys=["observation"], action_space="one-hot"),
    action_space="one-hot",
    delay_value=True,
)
loss.make_value_estimator(gamma=GAMMA)
HardUpdate(loss, value_network_update_interval=10)

DiscountedReturnToGo(gamma=GAMMA).attach(rb)  # the two lines
lower_bound(loss, rb)

# One episode of STEPS transitions with reward 1 per step, terminated at its last step.
done = torch.zeros(STEPS, 1, dtype=torch.bool)
done[-1] = True
episode = TensorDict(
    {
        "observation": torch.randn(STEPS, OBS),
        "action": nn.functional.one_hot(torch.randint(ACTIONS, (STEPS,)), ACTIONS),
        "next": {
            "observation": torch.randn(STEPS, OBS),
            "reward": torch.ones(STEPS, 1),
            "done": done,
            "terminated": done.clone(),
        },
        "collector": {"traj_ids": torch.zeros(STEPS, dtype=torch.int64)},
    },
    batch_size=[STEPS],
)
rb.extend(episode)

stored = rb.storage.get(slice(0, STEPS))
expected = torch.tensor([sum(GAMMA**k for k in range(STEPS - t)) for t in range(STEPS)])
bound = stored.get("lower_bound").reshape(-1)
assert torch.allclose(bound, expected), (bound, expected)
losses = loss(rb.sample())
assert torch.isfinite(losses["loss"]), losses
print(f"two-line example OK: bounds {bound.tolist()}, loss {float(losses['loss'].detach()):.4f}", file=sys.stderr)
