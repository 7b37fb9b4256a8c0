"""Throughput of the Hydra trainer against a minimal loop written from plain TorchRL parts doing the same
work (same env, collector, buffer, DQN loss, updates and evaluation schedule), runs alternated in one process.

    python benchmarks/bench_trainer.py [--repeats N] [--frames F]

Both report frames/s and updates/s over their training loop (set-up excluded). Ratio = trainer / minimal.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch
from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, DoubleToFloat, GymEnv, InitTracker, RewardSum, StepCounter, TransformedEnv
from torchrl.modules import MLP, EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate
from torchrl.record.loggers import CSVLogger

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from trainer_configs import config, train  # noqa: E402

from torchrl_lb import DiscountedReturnToGo, lower_bound  # noqa: E402
from torchrl_lb.trainer.evaluation import evaluate  # noqa: E402


def make_env():
    return TransformedEnv(
        GymEnv("MountainCar-v0", device="cpu"), Compose(DoubleToFloat(), InitTracker(), StepCounter(), RewardSum())
    )


def minimal_loop(cfg, method: str, log_dir: str) -> tuple[float, float]:
    """TorchRL's sota-style DQN loop, with the same settings as the trainer's config."""
    algo = cfg.algo
    torch.manual_seed(cfg.seed)
    env = make_env()
    actor = QValueActor(
        MLP(in_features=2, out_features=3, num_cells=list(algo.hidden), activation_class=nn.ReLU),
        in_keys=["observation"],
        spec=env.action_spec,
    )
    greedy = EGreedyModule(
        env.action_spec, eps_init=algo.eps_init, eps_end=algo.eps_end, annealing_num_steps=algo.eps_anneal_frames
    )
    loss = DQNLoss(actor, action_space=env.action_spec, delay_value=True, double_dqn=algo.double_dqn)
    loss.make_value_estimator(gamma=algo.gamma)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(algo.buffer_size), batch_size=algo.batch_size)
    if method == "lb_dr":
        DiscountedReturnToGo(algo.gamma).attach(rb)
        lower_bound(loss, rb)
    updater = HardUpdate(loss, value_network_update_interval=algo.target_update_interval)
    optim = torch.optim.Adam(loss.parameters(), lr=algo.lr, eps=algo.adam_eps)
    collector = Collector(
        make_env,
        TensorDictSequential(actor, greedy),
        frames_per_batch=algo.frames_per_batch,
        total_frames=cfg.total_frames,
        init_random_frames=algo.init_random_frames,
        device="cpu",
    )
    collector.set_seed(cfg.seed)
    collector.reset()
    logger = CSVLogger("logs", log_dir=log_dir)
    eval_env = make_env()
    frames = updates = 0
    next_eval = cfg.eval.every_frames
    start = time.perf_counter()
    for data in collector:
        rb.extend(data.reshape(-1))
        frames += data.numel()
        greedy.step(data.numel())
        if frames >= algo.init_random_frames:
            for _ in range(algo.updates_per_batch):
                out = loss(rb.sample())
                optim.zero_grad()
                out["loss"].backward()
                optim.step()
                updater.step()
                updates += 1
            collector.update_policy_weights_()
            logger.log_scalar("train/loss", float(out["loss"].detach()), step=frames)
        ended = data["next", "done"].squeeze(-1)
        if ended.any():
            logger.log_scalar("train/return", float(data["next", "episode_reward"][ended].mean()), step=frames)
        if frames >= next_eval:
            eval_env.set_seed(cfg.seed + frames)
            returns = evaluate(actor, eval_env, cfg.eval.episodes, cfg.eval.max_steps)["eval/return"]
            logger.log_scalar("eval/return", returns, step=frames)
            next_eval += cfg.eval.every_frames
    elapsed = time.perf_counter() - start
    collector.shutdown()
    return frames / elapsed, updates / elapsed


def trainer_run(cfg, run_dir: str) -> tuple[float, float]:
    metrics = train(cfg, run_dir=run_dir)
    return metrics["perf/frames_per_s"], metrics["perf/updates_per_s"]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--frames", type=int, default=6000)
    args = parser.parse_args(argv)
    print("| method | trainer frames/s | minimal frames/s | ratio (frames/s) | ratio (updates/s) |")
    print("|---|---|---|---|---|")
    for method in ("none", "lb_dr"):
        cfg = config(
            "env=mountaincar",
            "algo=dqn",
            f"method={method}",
            f"total_frames={args.frames}",
            "eval.every_frames=2000",
            "eval.episodes=2",
            "eval.max_steps=200",
            "checkpoint.every_frames=0",
            "progress_bar=false",
        )
        results = {"trainer": [], "minimal": []}
        with tempfile.TemporaryDirectory() as tmp:
            for rep in range(args.repeats):
                order = ("trainer", "minimal") if rep % 2 == 0 else ("minimal", "trainer")
                for name in order:
                    run_dir = f"{tmp}/{name}{rep}"
                    run = trainer_run(cfg, run_dir) if name == "trainer" else minimal_loop(cfg, method, run_dir)
                    results[name].append(run)
        ratio_f = statistics.median(t[0] / m[0] for t, m in zip(results["trainer"], results["minimal"]))
        ratio_u = statistics.median(t[1] / m[1] for t, m in zip(results["trainer"], results["minimal"]))
        print(
            f"| {method} | {statistics.median(r[0] for r in results['trainer']):.0f} | "
            f"{statistics.median(r[0] for r in results['minimal']):.0f} | {ratio_f:.3f} | {ratio_u:.3f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
