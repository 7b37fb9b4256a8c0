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
env's own ``compute_reward``, and the same over every row stored by the window's end (what a batch sampled then
draws from); and the share of episodes whose achieved goal ended within ``--still`` metres of where it started.

    python docs/results/fetch_push_cpu/probes/hindsight_goal_probe.py multirun/i15_fetch_push/FetchPush_lb_gd_seed1 --window 100000
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict, TensorDictBase

from torchrl_lb.data.hindsight import STEP_KEY, STEPS_LEFT_KEY
from torchrl_lb.trainer.checkpoint import checkpoint_rotation, latest_checkpoint
from torchrl_lb.trainer.envs import goal_reward_fn

BUFFER_STORAGE = Path("components") / "0000-buffer" / "storage"


def met_share(
    next_achieved: torch.Tensor, steps_left: torch.Tensor, reward_fn, success_reward: float = 0.0, chunk: int = 20_000
) -> torch.Tensor:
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


def window_stats(stored: TensorDictBase, reward_fn, window: int, still: float) -> dict[str, list[float]]:
    """Per window of ``window`` stored rows (one whole episode after another, in collection order): ``met``, the
    share of relabelled draws from the window's rows already met; ``met_so_far``, the same over every row stored up
    to the window's end (what a uniform batch sampled then holds); ``still``, the share of the episodes ending in
    the window whose achieved goal ended within ``still`` of where it started."""
    next_achieved = stored["next", "achieved_goal"]
    steps_left, step = stored[STEPS_LEFT_KEY], stored[STEP_KEY]
    shares = met_share(next_achieved, steps_left, reward_fn)
    starts = torch.nonzero(step == 0).reshape(-1)
    ends = torch.nonzero(steps_left == 1).reshape(-1)  # each episode's last row
    if starts.numel() != ends.numel() or not bool((starts <= ends).all()) or not bool((ends[:-1] < starts[1:]).all()):
        raise ValueError(f"{starts.numel()} episode starts and {ends.numel()} ends do not pair up into whole episodes.")
    moved = (next_achieved[ends] - stored["achieved_goal"][starts]).norm(dim=-1)
    stats = {"met": [], "met_so_far": [], "still": []}
    for lo in range(0, shares.numel(), window):
        hi = min(lo + window, shares.numel())
        in_window = (ends >= lo) & (ends < hi)
        stats["met"].append(float(shares[lo:hi].mean()))
        stats["met_so_far"].append(float(shares[:hi].mean()))
        stats["still"].append(float((moved[in_window] < still).float().mean()))
    return stats


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", type=Path, nargs="+")
    parser.add_argument("--window", type=int, default=100_000, help="rows per window (rows ~ frames collected)")
    parser.add_argument("--still", type=float, default=0.01, help="metres: an episode's goal 'ended where it began'")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    print(
        "| run | checkpoint | stored rows | share of relabelled draws already met (reward 0): of each window's rows "
        "| of all rows stored by the window's end | share of episodes whose achieved goal ended within --still of "
        "its start, per window |"
    )
    print("|---|---|---|---|---|---|")
    for run_dir in args.run_dirs:
        cfg = OmegaConf.load(run_dir / "config.yaml")
        path = latest_checkpoint(checkpoint_rotation(run_dir, cfg.checkpoint.keep))
        stored = TensorDict.load_memmap(path / BUFFER_STORAGE)
        rows = json.loads((path / BUFFER_STORAGE / "storage_metadata.json").read_text())["len"]
        if rows == stored.shape[0]:
            raise SystemExit(f"{run_dir}: the buffer is full and has wrapped; its row order is not collection order.")
        keys = [("next", "achieved_goal"), "achieved_goal", STEPS_LEFT_KEY, STEP_KEY]
        stats = window_stats(stored.select(*keys)[:rows].clone(), goal_reward_fn(cfg.env), args.window, args.still)
        cells = [" / ".join(f"{value:.2f}" for value in stats[name]) for name in ("met", "met_so_far", "still")]
        print(f"| {run_dir.name} | {path.name} | {rows} | {' | '.join(cells)} |")


if __name__ == "__main__":
    main()
