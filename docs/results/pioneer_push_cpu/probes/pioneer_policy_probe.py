"""What a Pioneer Push policy does with the cube: a trained run's deterministic policy (from its latest checkpoint)
beside uniformly random actions and the scripted controller, on the same episodes (same reset seeds).

Per policy, over ``--episodes`` episodes: the success rate; how often the car touches the cube at all (the cube
moves more than 5 cm); how far the cube moves; how much closer to its goal it ends (initial minus final
cube-goal distance: positive is toward the goal); the car's closest approach to the cube; and how hard the
policy drives (mean |action|, the share of action components beyond 0.95, i.e. at the clip). It tells a critic
that has not learned where the cube should go from an actor that never reaches it.

    python docs/results/pioneer_push_cpu/probes/pioneer_policy_probe.py multirun/i15_pioneer/PioneerPush_her_u40_seed0 --episodes 100

Prints a markdown table and, with ``--json``, the same numbers as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict.nn import TensorDictModule
from torchrl.envs import ExplorationType, set_exploration_type

from torchrl_lb.envs.pioneer.controller import push_action
from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.checkpoint import VerifiedCheckpoint, checkpoint_rotation, latest_checkpoint
from torchrl_lb.trainer.envs import env_factory

MOVED = 0.05  # metres: the cube counts as touched beyond this displacement
CAR_XY, CUBE_XY = slice(0, 2), slice(7, 9)  # in PioneerEnv's 12-d observation


def load_policy(run_dir: Path):
    """The run's config and its deterministic policy with the weights (and observation statistics) of its latest
    checkpoint."""
    cfg, algo, path = load_run(run_dir)
    return cfg, algo.policy, path


def load_run(run_dir: Path):
    """The run's config and its algorithm (actor, critics, observation statistics) at its latest checkpoint."""
    cfg = OmegaConf.load(run_dir / "config.yaml")
    spec_env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, spec_env)
    spec_env.close()
    components = {"loss": algo.loss}
    if algo.normalizer is not None:
        components["normalizer"] = algo.normalizer
    path = latest_checkpoint(checkpoint_rotation(run_dir, cfg.checkpoint.keep))
    VerifiedCheckpoint(**components).load(path)
    return cfg, algo, path


def episode(env, policy, seed: int, max_steps: int) -> dict[str, float]:
    """One deterministic episode of ``policy`` (a TensorDict module writing ``action``) from reset seed ``seed``,
    run by TorchRL's ``rollout``; the cube's and car's track, summarised."""
    env.set_seed(seed)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        rollout = env.rollout(max_steps, policy, break_when_any_done=True)
    track = rollout["next", "observation"]
    cube0, cube1 = rollout["observation"][0, CUBE_XY], track[-1, CUBE_XY]
    goal, actions = rollout["desired_goal"][0], rollout["action"]
    moved = float((cube1 - cube0).norm())
    return {
        "success": float(rollout["next", "is_success"].any()),
        "touched": float(moved > MOVED),
        "cube_moved_m": moved,
        "toward_goal_m": float((cube0 - goal).norm() - (cube1 - goal).norm()),
        "closest_car_cube_m": float((track[:, CAR_XY] - track[:, CUBE_XY]).norm(dim=-1).min()),
        "mean_abs_action": float(actions.abs().mean()),
        "at_clip": float((actions.abs() > 0.95).float().mean()),
        "steps": float(rollout.shape[0]),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    cfg, policy, path = load_policy(args.run_dir)
    env = env_factory(cfg.env, evaluation=True)()
    rng = np.random.default_rng(0)

    def random(observation: torch.Tensor) -> torch.Tensor:
        return torch.as_tensor(rng.uniform(-1.0, 1.0, size=2), dtype=torch.float32)

    def scripted(observation: torch.Tensor, desired_goal: torch.Tensor) -> torch.Tensor:
        return torch.as_tensor(push_action(observation.numpy(), desired_goal.numpy()), dtype=torch.float32)

    policies = {
        f"learned ({path.name})": policy,
        "random": TensorDictModule(random, ["observation"], ["action"]),
        "scripted controller": TensorDictModule(scripted, ["observation", "desired_goal"], ["action"]),
    }
    seeds = [1_000_000 + i for i in range(args.episodes)]
    results = {}
    for name, module in policies.items():
        rows = [episode(env, module, seed, cfg.eval.max_steps) for seed in seeds]
        results[name] = {key: float(np.mean([row[key] for row in rows])) for key in rows[0]}
    columns = list(next(iter(results.values())))
    print(f"{args.episodes} episodes each, the same reset seeds; run {args.run_dir.name}\n")
    print("| policy | " + " | ".join(columns) + " |")
    print("|---|" + "---|" * len(columns))
    for name, row in results.items():
        print(f"| {name} | " + " | ".join(f"{row[key]:.3f}" for key in columns) + " |")
    if args.json:
        print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
