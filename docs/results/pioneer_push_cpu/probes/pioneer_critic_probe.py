"""What each Pioneer Push critic believes about the policies' real returns: every run's first critic, at its latest
checkpoint, read on every run's own deterministic episodes (the same reset seeds), beside the discounted return
those episodes actually earned.

The logged learned value is a batch mean over replayed states, older actions and relabelled goals, so two runs'
values differ with their data as much as with their critics. Here the states, goals and actions are fixed, and
each critic is compared with the truth on them. Per (critic, episodes): the mean ``Q(s_0, a_0)``; the mean
``Q(s_t, a_t) - G_t`` over every step of the successful episodes, where the return-to-go ``G_t`` is exact (the task
terminates on success); and the same at ``s_0`` over all episodes, a failed one's value taken as
``-1 / (1 - gamma)``, its value if it never succeeds (true to within the tail the episode cap hides); and the share
of all visited steps where ``Q`` is below that floor, which no policy's value is (every reward is -1 or 0).

    python docs/results/pioneer_push_cpu/probes/pioneer_critic_probe.py multirun/i15_pioneer/PioneerPush_her_seed1 \\
        multirun/i15_pioneer/PioneerPush_lb_gd_seed1 --episodes 100
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.objectives.value.functional import reward2go

from pioneer_policy_probe import load_run
from torchrl_lb.trainer.envs import env_factory


def returns_to_go(reward: torch.Tensor, gamma: float) -> torch.Tensor:
    """Discounted sum of the rewards from each step to the end of one episode, ``[T]`` -> ``[T]`` (TorchRL's
    ``reward2go``)."""
    done = torch.zeros(reward.shape[0], 1, dtype=torch.bool)
    done[-1] = True
    return reward2go(reward.unsqueeze(-1), done, gamma, time_dim=-2).squeeze(-1)


def episodes(env, policy, seeds: list[int], max_steps: int) -> list:
    """The deterministic episodes of ``policy``, one per reset seed (TorchRL's ``rollout``)."""
    rollouts = []
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for seed in seeds:
            env.set_seed(seed)
            rollouts.append(env.rollout(max_steps, policy, break_when_any_done=True))
    return rollouts


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", type=Path, nargs="+")
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    runs = [(run_dir.name, load_run(run_dir)) for run_dir in args.run_dirs]
    cfg = runs[0][1][0]
    gamma, floor = float(cfg.algo.gamma), -1.0 / (1.0 - float(cfg.algo.gamma))
    env = env_factory(cfg.env, evaluation=True)()
    seeds = [1_000_000 + i for i in range(args.episodes)]
    print(
        f"{args.episodes} deterministic episodes per policy, the same reset seeds; gamma {gamma}; "
        f"a failed episode's value taken as {floor:.1f}\n"
    )
    print(
        "| episodes of | success | true value at s_0 | critic of | checkpoint | Q(s_0, a_0) | Q - G at s_0 "
        "| Q - G, every step of the successes | steps with Q below the floor |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for policy_name, (_, policy_algo, _) in runs:
        rollouts = episodes(env, policy_algo.policy, seeds, cfg.eval.max_steps)
        success = [bool(r["next", "is_success"].any()) for r in rollouts]
        returns = [returns_to_go(r["next", "reward"].reshape(-1), gamma) for r in rollouts]
        true_s0 = torch.tensor([float(g[0]) if ok else floor for g, ok in zip(returns, success)])
        for critic_name, (_, critic_algo, path) in runs:
            values = [critic_algo.q_value(r) for r in rollouts]  # Q(s_t, a_t) along each episode
            q_s0 = torch.stack([q[0] for q in values])
            gaps = [q - g for q, g, ok in zip(values, returns, success) if ok]
            gap_successes = float(torch.cat(gaps).mean()) if gaps else float("nan")
            below = float((torch.cat(values) < floor).float().mean())
            print(
                f"| {policy_name} | {sum(success) / len(success):.2f} | {float(true_s0.mean()):.1f} | "
                f"{critic_name} | {path.name} | {float(q_s0.mean()):.1f} | {float((q_s0 - true_s0).mean()):+.1f} "
                f"| {gap_successes:+.1f} | {below:.2f} |"
            )


if __name__ == "__main__":
    main()
