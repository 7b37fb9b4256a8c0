"""docs/results/pioneer_push_cpu/probes/pioneer_policy_probe.py: its per-episode summary against TorchRL's own rollout of the same episode, and
a trained run's policy loaded from the run's checkpoint; docs/results/pioneer_push_cpu/probes/pioneer_critic_probe.py: its return-to-go against
a loop, and its table from a trained run."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule

from torchrl_lb.envs.pioneer.controller import push_action
from torchrl_lb.trainer.envs import env_factory
from trainer_configs import ROOT, SMOKE, config, train

sys.path.insert(0, str(ROOT / "docs/results/pioneer_push_cpu/probes"))
import pioneer_critic_probe as critic_probe  # noqa: E402
import pioneer_policy_probe as probe  # noqa: E402


def _scripted(observation: torch.Tensor, desired_goal: torch.Tensor) -> torch.Tensor:
    return torch.as_tensor(push_action(observation.numpy(), desired_goal.numpy()), dtype=torch.float32)


@pytest.mark.parametrize("seed", [3, 11])
def test_episode_summary_matches_torchrls_rollout(seed):
    env = env_factory(config("experiment=pioneer_td3_cpu", "env=pioneer_push").env, evaluation=True)()
    scripted = TensorDictModule(_scripted, ["observation", "desired_goal"], ["action"])
    summary = probe.episode(env, scripted, seed, 100)

    env.set_seed(seed)
    rollout = env.rollout(100, scripted, break_when_any_done=True)
    cube0, cube1 = rollout["observation"][0, 7:9].numpy(), rollout["next", "observation"][-1, 7:9].numpy()
    goal = rollout["desired_goal"][0].numpy()
    assert summary["steps"] == rollout.shape[0]
    assert summary["success"] == float(rollout["next", "is_success"].any())
    assert summary["cube_moved_m"] == pytest.approx(float(np.linalg.norm(cube1 - cube0)), abs=1e-6)
    assert summary["toward_goal_m"] == pytest.approx(
        float(np.linalg.norm(cube0 - goal) - np.linalg.norm(cube1 - goal)), abs=1e-6
    )
    gaps = (rollout["next", "observation"][:, 0:2] - rollout["next", "observation"][:, 7:9]).norm(dim=-1)
    assert summary["closest_car_cube_m"] == pytest.approx(float(gaps.min()), abs=1e-6)
    assert summary["mean_abs_action"] == pytest.approx(float(rollout["action"].abs().mean()), abs=1e-6)
    if summary["success"]:  # the controller pushed the cube from >= 0.5 m to within 0.5 m of its goal
        assert summary["touched"] == 1.0 and summary["toward_goal_m"] > 0


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("pioneer_run")
    cfg = config(
        "experiment=pioneer_td3_cpu", "env=pioneer_push", "collector=single", "checkpoint.every_frames=200", *SMOKE
    )
    train(cfg, run_dir)  # a run writes checkpoints before its end (at 200 frames here), not at it
    return run_dir


def test_a_trained_runs_policy_is_loaded_from_its_checkpoint(trained_run):
    _, policy, path = probe.load_policy(trained_run)
    assert path.name == "frames-000000000200"
    saved = [
        tensor
        for name, tensor in torch.load(next(path.glob("components/*-loss/state.pt")), weights_only=True).items()
        if "actor" in name
    ]
    weights = [value for value in policy.state_dict().values() if value.ndim == 2]
    assert weights and all(any(torch.equal(w, s) for s in saved) for w in weights)


def test_returns_to_go_match_a_loop():
    reward = torch.tensor([-1.0, -1.0, 0.5, -1.0, 0.0])
    expected = [sum(0.9**k * float(r) for k, r in enumerate(reward[t:])) for t in range(len(reward))]
    torch.testing.assert_close(critic_probe.returns_to_go(reward, 0.9), torch.tensor(expected))


def test_critic_probe_table_from_a_trained_run(trained_run, capsys):
    critic_probe.main([str(trained_run), str(trained_run), "--episodes", "2"])
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith(f"| {trained_run.name} ")]
    assert len(rows) == 4  # 2 runs' episodes x 2 runs' critics
    for row in rows:
        cells = [cell.strip() for cell in row.strip("|").split("|")]
        success, true_value, q_s0, below = float(cells[1]), float(cells[2]), float(cells[5]), float(cells[8])
        assert 0.0 <= success <= 1.0 and -100.0 <= true_value <= 0.0 and 0.0 <= below <= 1.0
        assert q_s0 == pytest.approx(float(cells[6]) + true_value, abs=0.11)  # Q - G at s_0, rounded
