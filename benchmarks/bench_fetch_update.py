"""One update of ``experiment=fetch_ddpg_cpu`` on FetchPush with HER (DDPG, [256, 256], batch 256, HER's action
penalty): the penalty reusing the actor loss's actions against running the actor again, side by side (interleaved)
in one process; each case is 40 updates (one collector batch's worth), ratio = reused / recomputed per round.

    python benchmarks/bench_fetch_update.py [--repeats N] [--hidden 256,256]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
from common import fill_randomly, interleaved_times, paired_ratio, update_steps

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from trainer_configs import config  # noqa: E402

from torchrl_lb.trainer.algorithms import ActionPenalty, build_algorithm  # noqa: E402
from torchrl_lb.trainer.envs import env_factory  # noqa: E402
from torchrl_lb.trainer.methods import attach_bounds, make_method, make_storage  # noqa: E402

UPDATES = 40


def make_case(hidden: str, reuse: bool):
    """An update closure over its own algorithm, buffer and optimiser, as the trainer's loop has them."""
    torch.manual_seed(0)
    cfg = config(
        "experiment=fetch_ddpg_cpu", "env=fetch_push", "method=her", "collector=single", f"algo.hidden=[{hidden}]"
    )
    make = env_factory(cfg.env)
    algo = build_algorithm(cfg.algo, make())
    method = make_method(cfg)
    rb = method.replay_buffer(
        make_storage(cfg.buffer, cfg.algo.buffer_size), cfg.algo.batch_size, cfg.algo.gamma, cfg.env
    )
    extra = {**algo.extra_losses, **method.prepare_loss(algo, rb, cfg.algo.gamma, cfg.env)}
    attach_bounds(method, algo.loss, rb, cfg.algo.gamma, cfg.env)  # train.py's two lines
    penalty = extra["loss_action_l2"]
    extra["loss_action_l2"] = ActionPenalty(penalty.actor, penalty.weight, penalty.scale, reuse=reuse)
    fill_randomly(make, algo, method, rb)
    optimizer = torch.optim.Adam(algo.loss.parameters(), lr=cfg.algo.lr, eps=cfg.algo.adam_eps)
    return update_steps(algo.loss, algo, rb, extra, optimizer, UPDATES)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--hidden", default="256,256")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cases = {"recomputed": make_case(args.hidden, reuse=False), "reused": make_case(args.hidden, reuse=True)}
    times = interleaved_times(cases, args.repeats)
    per_update = {name: 1000 * min(values) / UPDATES for name, values in times.items()}
    print(
        f"hidden [{args.hidden}], {args.repeats} rounds of {UPDATES} updates: fastest ms/update "
        f"{per_update}; reused / recomputed (median per round) {paired_ratio(times, 'reused', 'recomputed'):.3f}"
    )


if __name__ == "__main__":
    main()
