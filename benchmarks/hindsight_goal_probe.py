"""Why a goal bound rarely lifts a hindsight target: the share of relabelled goals that the next state already
meets, read off a run's stored episodes.

The hindsight buffer gives a relabelled row the achieved goal ``d`` steps later, ``d`` uniform in
``1..steps_left``, and the goal bound ``-(1 - gamma^d) / (1 - gamma)`` (-1/0 rewards). Where the next state
already meets that goal (the object did not move between the two steps, say), the relabelled reward is 0; in an
episodic task the transition then terminates, so its target is 0 and the bound (at most -1) cannot lift it
(without termination, the value of staying put is about 0, and the bound lifts only a target far too low). This
reads the buffer of the run's latest checkpoint (rows are written one whole episode at a time, in the order the
episodes end, so the row index is the order of collection) and gives, per window of stored rows: the exact
expected share of relabelled draws whose reward is already 0, taken over every ``d`` each row can draw, with the
env's own ``compute_reward``; and the share of episodes in which the achieved goal never left its start (moved
less than ``--still`` metres).

    python benchmarks/hindsight_goal_probe.py multirun/i15_fetch_push/FetchPush_lb_gd_seed1 --window 100000
"""
from __future__ import annotations

import argparse
from pathlib import Path

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from torchrl_lb.trainer.checkpoint import checkpoint_rotation, latest_checkpoint
from torchrl_lb.trainer.envs import goal_reward_fn

BUFFER_STORAGE = Path("components") / "0000-buffer" / "storage"


def met_share(next_achieved: torch.Tensor, steps_left: torch.Tensor, reward_fn, success_reward: float = 0.0,
              chunk: int = 20_000) -> torch.Tensor:
    """Per row ``i``: the share of ``d`` in ``1..steps_left[i]`` whose goal ``next_achieved[i + d - 1]`` the row's
    own ``next_achieved[i]`` already meets (reward ``success_reward``). Rows of one episode are contiguous."""
    rows, width = next_achieved.shape[0], int(steps_left.max())
    ahead = torch.arange(width)
    shares = torch.empty(rows)
    for start in range(0, rows, chunk):
        index = torch.arange(start, min(start + chunk, rows))
        slots = (index[:, None] + ahead).clamp_max(rows - 1)  # past the episode's end: masked below
        goals = next_achieved[slots]
        reward = reward_fn(next_achieved[index][:, None].expand_as(goals), goals).reshape(slots.shape)
        valid = ahead < steps_left[index][:, None]
        shares[index] = ((reward == success_reward) & valid).sum(-1) / valid.sum(-1)
    return shares


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", type=Path, nargs="+")
    parser.add_argument("--window", type=int, default=100_000, help="rows per window (rows ~ frames collected)")
    parser.add_argument("--still", type=float, default=0.01, help="an episode's goal 'never left its start' below this")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    print("| run | checkpoint | stored rows | share of relabelled draws already met (reward 0), per window "
          "| share of episodes whose achieved goal stayed within --still of its start, per window |")
    print("|---|---|---|---|---|")
    for run_dir in args.run_dirs:
        cfg = OmegaConf.load(run_dir / "config.yaml")
        path = latest_checkpoint(checkpoint_rotation(run_dir, cfg.checkpoint.keep))
        stored = TensorDict.load_memmap(path / BUFFER_STORAGE)
        rows = int(OmegaConf.load(path / BUFFER_STORAGE / "storage_metadata.json")["len"])
        if rows == stored.shape[0]:
            raise SystemExit(f"{run_dir}: the buffer is full and has wrapped; its row order is not collection order.")
        next_achieved = stored["next", "achieved_goal"][:rows].clone()
        steps_left = stored["_hindsight", "steps_left"][:rows].clone()
        step = stored["_hindsight", "step"][:rows].clone()
        shares = met_share(next_achieved, steps_left, goal_reward_fn(cfg.env))
        first = step == 0
        start_goal = stored["achieved_goal"][:rows][first]
        last = torch.nonzero(steps_left == 1).reshape(-1)  # each episode's last row
        if start_goal.shape[0] != last.numel():
            raise SystemExit(f"{run_dir}: {start_goal.shape[0]} episode starts but {last.numel()} ends are stored.")
        moved = (next_achieved[last] - start_goal).norm(dim=-1)
        met, still = [], []
        for lo in range(0, rows, args.window):
            hi = min(lo + args.window, rows)
            met.append(f"{float(shares[lo:hi].mean()):.2f}")
            in_window = (last >= lo) & (last < hi)
            still.append(f"{float((moved[in_window] < args.still).float().mean()):.2f}")
        print(f"| {run_dir.name} | {path.name} | {rows} | {' / '.join(met)} | {' / '.join(still)} |")


if __name__ == "__main__":
    main()
