"""Episodic Fetch: termination at success vs truncation at the time limit, success in TorchRL's evaluation,
and hindsight relabelling of real FetchReach data with the env's own compute_reward."""

import gymnasium as gym
import gymnasium_robotics
import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.data import LazyTensorStorage

from torchrl_lb.data import HindsightReplayBuffer
from torchrl_lb.data.hindsight import OFFSET_KEY
from torchrl_lb.envs import EpisodicGoalWrapper
from torchrl_lb.trainer.config import EnvConfig
from torchrl_lb.trainer.envs import env_factory, goal_reward_fn
from torchrl_lb.trainer.evaluation import evaluate

gym.register_envs(gymnasium_robotics)
REACH = EnvConfig(
    name="FetchReach-v4", gym_module="gymnasium_robotics", goal_env=True, episodic=True, info_keys=["is_success"]
)


def reach_controller(observation: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Moves the gripper (observation[:3]) straight at the goal: solves FetchReach in a few steps."""
    return np.concatenate([np.clip(10.0 * (goal - observation[:3]), -1.0, 1.0), [0.0]])


def test_success_terminates_the_episode():
    env = EpisodicGoalWrapper(gym.make("FetchReach-v4"))
    obs, info = env.reset(seed=0)
    assert info["is_success"] == 0.0
    for step in range(50):
        obs, reward, terminated, truncated, info = env.step(reach_controller(obs["observation"], obs["desired_goal"]))
        if terminated:
            break
    assert terminated and not truncated and info["is_success"] == 1.0 and reward == 0.0
    assert step < 49  # well before the time limit


def test_time_limit_truncates_without_terminating():
    env = EpisodicGoalWrapper(gym.make("FetchReach-v4"))
    obs, _ = env.reset(seed=1)
    away = -reach_controller(obs["observation"], obs["desired_goal"])  # drive away from the goal
    for step in range(50):
        obs, reward, terminated, truncated, info = env.step(away)
        assert not terminated and reward == -1.0
    assert truncated and step == 49


def test_wrapper_refuses_a_non_goal_env():
    with pytest.raises(TypeError, match="not a goal env"):
        EpisodicGoalWrapper(gym.make("CartPole-v1"))


def test_success_rate_reaches_torchrl_evaluation():
    env = env_factory(REACH)()

    def act(observation, goal):
        return torch.as_tensor(
            np.stack(
                [
                    reach_controller(o, g)
                    for o, g in zip(observation.numpy().reshape(-1, 10), goal.numpy().reshape(-1, 3))
                ]
            ),
            dtype=torch.float32,
        ).reshape(*observation.shape[:-1], 4)

    policy = TensorDictModule(act, ["observation", "desired_goal"], ["action"])
    metrics = evaluate(policy, env, episodes=3, max_steps=50)
    assert metrics["eval/success_rate"] == 1.0
    assert -10 < metrics["eval/return"] <= 0  # a few -1 steps, then 0 and termination


def test_relabelling_real_fetch_data_with_its_compute_reward():
    env = env_factory(REACH)()
    env.set_seed(0)
    torch.manual_seed(0)  # the random actions
    data = env.rollout(120, break_when_any_done=False)  # random actions: a few episodes, the last one unfinished
    data["collector", "traj_ids"] = torch.cumsum(data["is_init"].squeeze(-1).long(), 0)
    rb = HindsightReplayBuffer(
        goal_reward_fn(REACH), 0.98, her_ratio=1.0, goal_bound=True, storage=LazyTensorStorage(1000), batch_size=200
    )
    rb.extend(data)
    last_end = int(data["next", "done"].squeeze(-1).nonzero()[-1, 0])
    assert last_end < 119 and len(rb) == last_end + 1 and rb.num_pending == 119 - last_end
    torch.manual_seed(0)
    sample = rb.sample()
    distance = np.linalg.norm(sample["next", "achieved_goal"].numpy() - sample["desired_goal"].numpy(), axis=-1)
    reward = -(distance > 0.05).astype(np.float32)  # Fetch's sparse reward, recomputed independently
    assert np.array_equal(sample["next", "reward"].squeeze(-1).numpy(), reward)
    assert np.array_equal(sample["next", "terminated"].squeeze(-1).numpy(), reward == 0)
    d = sample[OFFSET_KEY]
    assert (d >= 1).all()
    assert sample["next", "terminated"].squeeze(-1)[d == 1].all()  # d = 1: the next state is the goal
