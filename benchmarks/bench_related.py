"""Cost of one update (sample, loss, the method's extra terms, backward, step) of each method against the
plain TD(0) baseline, as the trainer builds them, measured side by side in one process.

    python benchmarks/bench_related.py [--rounds R] [--updates K]

For each task, every method gets the same collected frames (random actions) through its own buffer. Each round
times K updates of every method, in a rotated order; the ratio of a method is its time over the baseline's in
the same round, and the table gives the median over rounds (and the range). Ratio > 1: slower than ``none``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import RandomPolicy

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from trainer_configs import config, replay_buffer  # noqa: E402

from torchrl_lb.trainer.algorithms import build_algorithm  # noqa: E402
from torchrl_lb.trainer.envs import env_factory  # noqa: E402
from torchrl_lb.trainer.methods import attach_bounds, make_method  # noqa: E402

METHODS_COMPARED = ["none", "lb_dr", "nstep", "nstep_lb_dr", "td_lambda", "retrace", "opt_tight", "q_lb"]
TASKS = {"CartPole-v1 / dqn": ("env=cartpole", "algo=dqn"), "Pendulum-v1 / sac": ("env=pendulum", "algo=sac")}


def build(overrides: tuple[str, ...], method: str, frames: int):
    cfg = config(*overrides, f"method={method}", "progress_bar=false")
    torch.manual_seed(0)
    make = env_factory(cfg.env)
    algo = build_algorithm(cfg.algo, make())
    method_ = make_method(cfg)
    rb = replay_buffer(cfg)
    extra = {**algo.extra_losses, **method_.prepare_loss(algo, rb, cfg.algo.gamma, cfg.env)}
    attach_bounds(method_, algo.loss, rb, cfg.algo.gamma, cfg.env)  # train.py's two lines
    collector = Collector(make, RandomPolicy(make().action_spec), frames_per_batch=200, total_frames=frames)
    collector.set_seed(0)
    for data in collector:
        method_.write(rb, data)
    collector.shutdown()
    optimizer = torch.optim.Adam(algo.loss.parameters(), lr=cfg.algo.lr)
    return algo, rb, extra, optimizer


def update(algo, optimizer, batch, extra) -> None:
    """One gradient step as the trainer's ``main()`` takes it: the loss and the extra terms, then a target update."""
    losses = algo.loss(batch)
    for name, term in extra.items():
        losses[name] = term(batch)
    total = sum(value for key, value in losses.items() if key.startswith("loss_") or key == "loss")
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    optimizer.step()
    if algo.target_updater is not None:  # (CrossQ has no target networks)
        algo.target_updater.step()


def time_updates(setup, updates: int) -> float:
    algo, rb, extra, optimizer = setup
    start = time.perf_counter()
    for _ in range(updates):
        update(algo, optimizer, rb.sample(), extra)
    return time.perf_counter() - start


def time_samples(setup, samples: int) -> float:
    rb = setup[1]
    start = time.perf_counter()
    for _ in range(samples):
        rb.sample()
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--updates", type=int, default=200)
    parser.add_argument("--frames", type=int, default=4000)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    for task, overrides in TASKS.items():
        methods = list(METHODS_COMPARED)
        setups = {m: build(overrides, m, args.frames) for m in methods}
        for m in methods:
            time_updates(setups[m], 20)  # warm-up
        ratios = {m: [] for m in methods}
        sample_ratios = {m: [] for m in methods}
        for rnd in range(args.rounds):
            order = methods[rnd % len(methods) :] + methods[: rnd % len(methods)]
            seconds = {m: time_updates(setups[m], args.updates) for m in order}
            sampling = {m: time_samples(setups[m], args.updates) for m in order}
            for m in methods:
                ratios[m].append(seconds[m] / seconds["none"])
                sample_ratios[m].append(sampling[m] / sampling["none"])
        print(f"\n{task}: time relative to none (median of {args.rounds} rounds of {args.updates} each)\n")
        print("| method | update (sample + loss + step) | range | sampling alone |")
        print("|---|---|---|---|")
        for m in methods:
            r = ratios[m]
            print(
                f"| {m} | {statistics.median(r):.2f} | {min(r):.2f}-{max(r):.2f} | "
                f"{statistics.median(sample_ratios[m]):.2f} |"
            )


if __name__ == "__main__":
    main()
