"""What a SAC run with gSDE has learned at a checkpoint, in the states its deterministic policy visits: the actor's
mean before gSDE's clip (+-2 before the tanh), and the critic's Q over the action range. docs/results.md uses it
to explain why lb-DR breaks SAC's deterministic policy on MountainCarContinuous.

    python sota-implementations/train.py num_threads=1 progress_bar=false experiment=mountaincar_continuous_sac \
        method=lb_dr seed=0 total_frames=24100 checkpoint.every_frames=12000 checkpoint.keep=2 \
        hydra.run.dir=multirun/mcc_sac_probe/lb_dr_seed0        # and method=none
    python docs/results/mountaincar_continuous_sac_parity/probes/mcc_sac_actor_probe.py multirun/mcc_sac_probe/*/checkpoints/frames-* \
        > docs/results/mountaincar_continuous_sac_parity/actor_probe.txt

A checkpoint resets the envs, so what follows it is no longer the sweep's run of the same seed; up to the first
checkpoint it is the same run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from omegaconf import OmegaConf
from torchrl.envs import ExplorationType, set_exploration_type

from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.checkpoint import VerifiedCheckpoint
from torchrl_lb.trainer.envs import env_factory
from torchrl_lb.trainer.evaluation import eval_policy
from torchrl_lb.trainer.gsde import LATENT_KEY, GSDEHead

ACTIONS = torch.linspace(-1.0, 1.0, 41)


def probe(checkpoint: Path, seed: int) -> dict[str, float]:
    """One deterministic episode from the checkpoint's networks, and what the actor and critics say along it."""
    run_dir = checkpoint.parents[1]
    cfg = OmegaConf.load(run_dir / "config.yaml")
    env = env_factory(cfg.env, evaluation=True)()
    algo = build_algorithm(cfg.algo, env)
    VerifiedCheckpoint(loss=algo.loss).load(checkpoint, components=["loss"])
    head = next(module for module in algo.loss.actor_network.modules() if isinstance(module, GSDEHead))
    env.set_seed(seed)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        episode = env.rollout(cfg.eval.max_steps or 999, eval_policy(cfg.eval, algo, env))
        states = episode.exclude("next")
        raw_mean = head.mu(states[LATENT_KEY]).squeeze(-1)  # the actor's mean before the clip
        grid = states.select(*algo.loss.qvalue_network.in_keys, strict=False)
        grid = grid.unsqueeze(-1).expand(*grid.shape, len(ACTIONS)).clone()
        grid.set("action", ACTIONS.expand(*states.shape, -1).unsqueeze(-1).clone())
        q = algo.taken_values(grid.reshape(-1)).min(0).values.reshape(*states.shape, len(ACTIONS))
    best = ACTIONS[q.argmax(-1)]
    taken = torch.tanh(raw_mean.clamp(-head.clip_mean, head.clip_mean))  # the deterministic action
    q_taken = q.gather(-1, (taken[..., None] - ACTIONS).abs().argmin(-1, keepdim=True)).squeeze(-1)
    return {
        "steps": states.numel(),
        "return": float(episode["next", "reward"].sum()),
        "frac |mean| > 2 (clipped)": float((raw_mean.abs() > head.clip_mean).float().mean()),
        "median |mean| before clip": float(raw_mean.abs().median()),
        "Q: mean over states of max_a - min_a": float((q.max(-1).values - q.min(-1).values).mean()),
        "Q: mean of max_a": float(q.max(-1).values.mean()),
        "frac argmax_a Q at |a| = 1": float((best.abs() == 1.0).float().mean()),
        "Q: mean of max_a - Q(policy's action)": float((q.max(-1).values - q_taken).mean()),
        "frac mean > 0": float((raw_mean > 0).float().mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", nargs="+", type=Path)
    parser.add_argument("--seed", type=int, default=10_000)
    args = parser.parse_args()
    for checkpoint in args.checkpoints:
        result = probe(checkpoint, args.seed)
        print(
            f"{checkpoint.parents[1].name} {checkpoint.name}: " + ", ".join(f"{k} {v:.3g}" for k, v in result.items())
        )


if __name__ == "__main__":
    main()
