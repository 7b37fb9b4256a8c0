"""Success rate: exposed from the env's info dict by config, measured by evaluation, logged by the trainer."""

import line_reach  # noqa: F401  (registers LineReach-v0)
import torch
from tensordict.nn import TensorDictModule
from trainer_configs import SMOKE, config, run_logs, train

from torchrl_lb.trainer.config import EnvConfig
from torchrl_lb.trainer.envs import env_factory
from torchrl_lb.trainer.evaluation import evaluate

ENV = EnvConfig(name=line_reach.ENV_ID, max_episode_steps=None, info_keys=["is_success"])


def _constant_policy(env, action: int) -> TensorDictModule:
    one_hot = torch.nn.functional.one_hot(torch.tensor(action), env.action_spec.shape[-1]).to(env.action_spec.dtype)
    return TensorDictModule(lambda obs: one_hot.expand(*obs.shape[:-1], -1), ["observation"], ["action"])


def test_success_rate_is_measured_per_episode():
    env = env_factory(ENV)()
    right = evaluate(_constant_policy(env, 1), env, episodes=3, max_steps=50)
    left = evaluate(_constant_policy(env, 0), env, episodes=3, max_steps=50)
    assert right == {"eval/return": -4.0, "eval/success_rate": 1.0}  # 4 steps of -1, then 0 at the goal
    assert left == {"eval/return": -20.0, "eval/success_rate": 0.0}  # truncated at 20 steps, never there


def test_env_without_info_keys_reports_no_success_rate():
    env = env_factory(EnvConfig(name=line_reach.ENV_ID, max_episode_steps=None))()
    assert "eval/success_rate" not in evaluate(_constant_policy(env, 1), env, episodes=1, max_steps=50)


def test_trainer_logs_success_rate(tmp_path):
    cfg = config(
        "algo=dqn",
        "env=cartpole",
        f"env.name={line_reach.ENV_ID}",
        "env.info_keys=[is_success]",
        "method=lb_dr",
        *SMOKE,
    )
    metrics = train(cfg, run_dir=tmp_path)
    assert 0.0 <= metrics["eval/success_rate"] <= 1.0
    assert run_logs(tmp_path)["eval/success_rate"] == [(400, metrics["eval/success_rate"])]
