"""What a Pioneer Push policy does with the cube: a trained run's deterministic policy (from its latest checkpoint)
beside uniformly random actions and the scripted controller, on the same episodes (same reset seeds).

Per policy, over ``--episodes`` episodes: the success rate; how often the car touches the cube at all (the cube
moves more than 5 cm); how far the cube moves; how much closer to its goal it ends (initial minus final
cube-goal distance: positive is toward the goal); the car's closest approach to the cube; and how hard the
policy drives (mean |action|, the share of action components beyond 0.95, i.e. at the clip). It tells a critic
that has not learned where the cube should go from an actor that never reaches it.

    python benchmarks/pioneer_policy_probe.py multirun/i15_pioneer/PioneerPush_her_u40_seed0 --episodes 100

Prints a markdown table and, with ``--json``, the same numbers as JSON.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf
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
    cfg = OmegaConf.load(run_dir / "config.yaml")
    spec_env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, spec_env)
    spec_env.close()
    components = {"loss": algo.loss}
    if algo.normalizer is not None:
        components["normalizer"] = algo.normalizer
    path = latest_checkpoint(checkpoint_rotation(run_dir, cfg.checkpoint.keep))
    VerifiedCheckpoint(**components).load(path)
    return cfg, algo.policy, path


def episode(env, act, seed: int, max_steps: int) -> dict[str, float]:
    """One episode with ``act(tensordict) -> action tensor``; the cube's and car's track, summarised."""
    env.set_seed(seed)
    td = env.reset()
    first = td["observation"].numpy().copy()
    goal = td["desired_goal"].numpy().copy()
    cube0 = first[CUBE_XY]
    closest, actions, success, last = np.inf, [], False, first
    for _ in range(max_steps):
        td["action"] = act(td)
        actions.append(td["action"].numpy().copy())
        td = env.step(td)
        nxt = td["next"]
        last = nxt["observation"].numpy()
        closest = min(closest, float(np.linalg.norm(last[CAR_XY] - last[CUBE_XY])))
        success = success or bool(nxt["is_success"].any())
        if bool(nxt["done"].any()):
            break
        td = nxt.clone()
    actions = np.stack(actions)
    cube1 = last[CUBE_XY]
    return {
        "success": float(success),
        "touched": float(np.linalg.norm(cube1 - cube0) > MOVED),
        "cube_moved_m": float(np.linalg.norm(cube1 - cube0)),
        "toward_goal_m": float(np.linalg.norm(cube0 - goal) - np.linalg.norm(cube1 - goal)),
        "closest_car_cube_m": closest,
        "mean_abs_action": float(np.abs(actions).mean()),
        "at_clip": float((np.abs(actions) > 0.95).mean()),
        "steps": float(len(actions)),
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

    def learned(td):
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            return policy(td.clone())["action"]

    def random(td):
        return torch.as_tensor(rng.uniform(-1.0, 1.0, size=2), dtype=torch.float32)

    def scripted(td):
        return torch.as_tensor(push_action(td["observation"].numpy(), td["desired_goal"].numpy()), dtype=torch.float32)

    policies = {f"learned ({path.name})": learned, "random": random, "scripted controller": scripted}
    seeds = [1_000_000 + i for i in range(args.episodes)]
    results = {}
    for name, act in policies.items():
        rows = [episode(env, act, seed, cfg.eval.max_steps) for seed in seeds]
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
