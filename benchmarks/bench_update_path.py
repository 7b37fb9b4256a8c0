"""Faster update paths for ``experiment=pioneer_td3_cpu`` (TD3 + lb-DR+GD on PioneerPush, [256, 256], batch 256), tried:
TorchRL's ``TD3Loss`` as the trainer builds it ("stock"), the same loss with ``deactivate_vmap=True``
(a plain loop over the two critics instead of ``torch.vmap``), the stock loss's forward under ``torch.compile``
("compiled"), and the whole update but the sampling (loss, extra terms, backward, Adam step) under ``torch.compile``
as TorchRL's sota scripts compile theirs ("compiled_update"). Each case is 40 updates (one collector batch's worth:
sample, loss, backward, Adam step) on its own copy of the networks and buffer; the cases alternate in one process,
one thread; ratio = case / stock per round, median.

    python benchmarks/bench_update_path.py [--repeats N] [--cases stock,no_vmap,compiled,compiled_update]
    python benchmarks/bench_update_path.py --profile   # where the stock update's time goes (PyTorch's profiler)
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import torch
from common import fill_randomly, interleaved_times, paired_ratio, update_steps
from torchrl.objectives import SoftUpdate, TD3Loss

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from trainer_configs import config  # noqa: E402

from torchrl_lb.trainer.algorithms import build_algorithm  # noqa: E402
from torchrl_lb.trainer.envs import env_factory  # noqa: E402
from torchrl_lb.trainer.methods import attach_bounds, make_method, make_storage  # noqa: E402

UPDATES = 40
OVERRIDES = ("experiment=pioneer_td3_cpu", "env=pioneer_push", "method=lb_dr_gd", "collector=single")


def without_vmap(algo, cfg, env):
    """The algorithm with its TD3Loss rebuilt, through TorchRL's constructor, with ``deactivate_vmap=True``."""
    stock = algo.loss
    loss = TD3Loss(
        stock.actor_network,
        stock.qvalue_network,
        action_spec=env.action_spec,
        num_qvalue_nets=2,
        policy_noise=cfg.algo.policy_noise,
        noise_clip=cfg.algo.noise_clip,
        loss_function=cfg.algo.loss_function,
        deactivate_vmap=True,
    )
    loss.make_value_estimator(gamma=cfg.algo.gamma)
    return dataclasses.replace(algo, loss=loss, target_updater=SoftUpdate(loss, tau=cfg.algo.tau))


def make_case(name: str):
    """An update closure over its own algorithm, buffer and optimiser, as the trainer's loop has them."""
    torch.manual_seed(0)
    cfg = config(*OVERRIDES)
    make = env_factory(cfg.env)
    env = make()
    algo = build_algorithm(cfg.algo, env)
    if name == "no_vmap":
        algo = without_vmap(algo, cfg, env)
    method = make_method(cfg)
    rb = method.replay_buffer(
        make_storage(cfg.buffer, cfg.algo.buffer_size), cfg.algo.batch_size, cfg.algo.gamma, cfg.env
    )
    extra = {**algo.extra_losses, **method.prepare_loss(algo, rb, cfg.algo.gamma, cfg.env)}
    attach_bounds(method, algo.loss, rb, cfg.algo.gamma, cfg.env)  # train.py's two lines
    fill_randomly(make, algo, method, rb)
    optimizer = torch.optim.Adam(algo.loss.parameters(), lr=cfg.algo.lr, eps=cfg.algo.adam_eps)
    loss = torch.compile(algo.loss) if name == "compiled" else algo.loss
    return update_steps(loss, algo, rb, extra, optimizer, UPDATES, compile_update=name == "compiled_update")


def profile_stock() -> None:
    """Prints the operators of 40 stock updates (after two warm-up rounds) by their own CPU time."""
    from torch.profiler import ProfilerActivity, profile

    updates = make_case("stock")
    updates(), updates()
    with profile(activities=[ProfilerActivity.CPU]) as profiler:
        updates()
    print(profiler.key_averages().table(sort_by="self_cpu_time_total", row_limit=25))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=8)
    parser.add_argument("--cases", default="stock,no_vmap,compiled")
    parser.add_argument("--profile", action="store_true", help="profile 40 stock updates instead, by operator")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.profile:
        profile_stock()
        return
    names = args.cases.split(",")
    if names[0] != "stock":
        raise SystemExit("--cases must start with stock, the reference of the ratios")
    cases = {}
    for name in names:
        start = time.perf_counter()
        cases[name] = make_case(name)
        cases[name]()  # a first call: torch.compile compiles here
        print(f"{name}: set-up and first {UPDATES} updates {time.perf_counter() - start:.1f} s", flush=True)
    times = interleaved_times(cases, args.repeats)
    per_update = {name: round(1000 * min(values) / UPDATES, 2) for name, values in times.items()}
    print(f"{args.repeats} rounds of {UPDATES} updates: fastest ms/update {per_update}")
    for name in names[1:]:
        print(f"{name} / stock (median per round): {paired_ratio(times, name, 'stock'):.3f}")


if __name__ == "__main__":
    main()
