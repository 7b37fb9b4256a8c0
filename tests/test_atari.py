"""Atari: the paper's preprocessing, storing each frame stack once, the determinism guard, and life loss as
the end of the stored return."""

import math

import pytest
import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from trainer_configs import SMOKE, config, train

from torchrl_lb import LOWER_BOUND_KEY, DiscountedReturnToGo
from torchrl_lb.envs.atari import END_OF_LIFE_KEY, make_atari_env
from torchrl_lb.trainer.validation import check_config
from torchrl_lb.trainer.networks import NatureCNN
from torchrl_lb.transforms.frames import StoreNextFrameOnly

GAMMA = 0.99


@pytest.fixture(scope="module")
def rollout():
    torch.manual_seed(0)  # the random actions
    env = make_atari_env("BreakoutNoFrameskip-v4")
    env.set_seed(0)
    data = env.rollout(300, break_when_any_done=False)  # random play: lives lost, one game over and reset
    env.close()
    return data


def test_frames_are_84x84_grey_uint8_stacks_of_4(rollout):
    assert rollout["pixels"].shape == (300, 4, 84, 84) and rollout["pixels"].dtype == torch.uint8
    assert rollout["pixels"].float().std() > 0  # not a blank screen
    # next stack = this stack shifted by one frame + the new frame
    assert torch.equal(rollout["next", "pixels"][:, :3], rollout["pixels"][:, 1:])
    # consecutive steps continue the stack, except across a reset
    starts = rollout["is_init"].squeeze(-1)
    assert starts[0] and starts[1:].any()  # the game was over and restarted
    following = ~starts[1:]
    assert torch.equal(rollout["pixels"][1:][following], rollout["next", "pixels"][:-1][following])
    for t in torch.nonzero(starts).squeeze(-1).tolist():  # a new game starts with its first frame repeated
        frames = rollout["pixels"][t]
        assert all(torch.equal(frames[0], frames[k]) for k in range(1, 4))


def test_network_input_is_scaled_to_minus_one_one():
    net = NatureCNN(4, 84, 3)
    seen = {}
    net.conv[0].register_forward_hook(lambda module, inputs, output: seen.update(x=inputs[0]))
    net(torch.tensor([0, 255], dtype=torch.uint8).repeat_interleave(4 * 84 * 42).reshape(1, 4, 84, 84))
    assert seen["x"].min() == -1.0 and seen["x"].max() == 1.0


def test_reward_clipping_and_the_unclipped_score():
    env = make_atari_env("BreakoutNoFrameskip-v4", clip_rewards=False)
    assert "reward" in env.full_reward_spec.keys()
    clipped = make_atari_env("BreakoutNoFrameskip-v4")
    assert [type(t).__name__ for t in clipped.transform][-1] == "RewardClipping"
    assert "RewardClipping" not in [type(t).__name__ for t in env.transform]


def test_each_stack_is_stored_once_and_rebuilt_exactly(rollout):
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), transform=StoreNextFrameOnly(), batch_size=300)
    rb.extend(rollout.clone())
    stored = rb.storage[:]
    assert ("next", "pixels") not in stored.keys(True) and stored["next", "pixels_newest"].shape[-3:] == (1, 84, 84)
    pixel_bytes = sum(
        stored.get(key)[0].numel() * stored.get(key).element_size() for key in ("pixels", ("next", "pixels_newest"))
    )
    assert pixel_bytes == 4 * 84 * 84 + 84 * 84  # 35,280 bytes of frames per transition instead of 56,448
    sample = rb.sample()
    index = sample["index"] if "index" in sample.keys() else None
    assert index is not None
    assert torch.equal(sample["next", "pixels"], rollout["next", "pixels"][index])
    assert torch.equal(sample["pixels"], rollout["pixels"][index])


def test_store_next_frame_only_refuses_stacks_that_do_not_shift(rollout):
    bad = rollout[:5].clone()
    bad["next", "pixels"] = torch.zeros_like(bad["next", "pixels"])
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10), transform=StoreNextFrameOnly())
    with pytest.raises(ValueError, match="shifted by one frame"):
        rb.extend(bad)


def test_life_loss_ends_the_stored_return(rollout):
    """Reference: segments end at every end-of-life (terminated); the unfinished tail has no bound."""
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), batch_size=10)
    rb.append_transform(StoreNextFrameOnly())
    DiscountedReturnToGo(GAMMA, terminated_key=("next", END_OF_LIFE_KEY)).attach(rb)
    for start in range(0, 300, 37):  # episodes split across writes
        rb.extend(rollout[start : start + 37].clone())
    eol = rollout["next", END_OF_LIFE_KEY].squeeze(-1).tolist()
    reward = rollout["next", "reward"].squeeze(-1).tolist()
    assert sum(eol) >= 3
    expected, running, seen_end = [0.0] * 300, 0.0, False
    for t in reversed(range(300)):
        if eol[t]:
            running, seen_end = 0.0, True
        running = reward[t] + GAMMA * running
        expected[t] = running if seen_end else -math.inf
    got = rb.storage[:][LOWER_BOUND_KEY][:300].reshape(-1).tolist()
    assert got[-1] == -math.inf
    assert all(g == e or abs(g - e) < 1e-4 for g, e in zip(got, expected))


@pytest.mark.parametrize(
    "overrides, refused",
    [
        (["env.name=ALE/Breakout-v5", "method=lb_dr"], True),  # sticky actions 0.25 by default
        (["env.repeat_action_probability=0.25", "method=lb_dr"], True),
        (["env.name=ALE/Breakout-v5", "method=lb_dr", "method.alpha=0.5"], False),
        (["env.name=ALE/Breakout-v5", "method=lb_dr", "method.allow_stochastic=true"], False),
        (["env.name=ALE/Breakout-v5", "method=none"], False),
        (["method=lb_dr"], False),  # BreakoutNoFrameskip-v4: deterministic
    ],
)
def test_determinism_guard(overrides, refused):
    cfg = config("experiment=atari_sac_cpu", "env=atari_breakout", *overrides)
    if refused:
        with pytest.raises(ValueError, match="deterministic env"):
            check_config(cfg)
    else:
        check_config(cfg)


def test_any_env_flagged_stochastic_is_refused():
    cfg = config("env=cartpole", "method=lb_dr", "env.stochastic=true")
    with pytest.raises(ValueError, match="env.stochastic is set"):
        check_config(cfg)


ATARI_SMOKE = [
    *SMOKE,
    "collector=single",
    "collector.num_envs=2",
    "algo.frames_per_batch=32",
    "algo.init_random_frames=64",
    "total_frames=192",
    "eval.every_frames=192",
    "eval.max_steps=100",
    "algo.batch_size=16",
    "buffer.storage=tensor",
    "algo.buffer_size=10000",
]
#: The paper's Atari bundle of each algorithm (the DQN one has no CPU-scale twin; ATARI_SMOKE scales it down).
BUNDLE = {"discrete_sac": "experiment=atari_sac_cpu", "dqn": "experiment=atari_dqn_paper"}


@pytest.mark.parametrize("method", ["none", "lb_dr"])
@pytest.mark.parametrize("algo", ["discrete_sac", "dqn"])
def test_breakout_smoke_run(algo, method, tmp_path):
    cfg = config(BUNDLE[algo], "env=atari_breakout", f"method={method}", *ATARI_SMOKE)
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] == 192 and "eval/return" in metrics and "train/q_value" in metrics
    assert ("lower_bound/frac_bounded" in metrics) == (method == "lb_dr")


@pytest.mark.parametrize("algo,method", [("discrete_sac", "retrace"), ("dqn", "opt_tight"), ("dqn", "q_lb")])
def test_breakout_related_method_smoke_run(algo, method, tmp_path):
    """Sub-trajectory methods on stored frame stacks, with a life loss as termination (not done)."""
    cfg = config(BUNDLE[algo], "env=atari_breakout", f"method={method}", *ATARI_SMOKE)
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] == 192 and "eval/return" in metrics
