"""The training loop: collect, write to the lower-bounded replay buffer, update, evaluate, log.

One loop serves every algorithm (see :mod:`torchrl_lb.trainer.algorithms`) and every method (``none`` is the
baseline; ``lb_dr`` adds :class:`~torchrl_lb.DiscountedReturnToGo` to the buffer and
:func:`~torchrl_lb.lower_bound` to the loss).
"""
from __future__ import annotations

import random
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type
from torchrl.record.loggers import Logger, get_logger
from tqdm import tqdm

from torchrl_lb import DiscountedReturnToGo, lower_bound
from torchrl_lb.trainer.algorithms import Algorithm, build_algorithm
from torchrl_lb.trainer.envs import env_factory

__all__ = ["train", "check_config"]

#: Methods at this stage, and whether they need a goal-conditioned env.
METHODS = {"none": False, "lb_dr": False}


def check_config(cfg: DictConfig) -> None:
    """Refuses impossible combinations before anything is built or trained."""
    if cfg.method.name not in METHODS:
        raise ValueError(f"Unknown method {cfg.method.name!r}; known: {sorted(METHODS)}.")
    if METHODS[cfg.method.name] and not cfg.env.get("goal_env", False):
        raise ValueError(f"method={cfg.method.name} needs a goal-conditioned env; {cfg.env.name} is not one.")
    if cfg.method.name != "none" and not 0.0 <= cfg.method.alpha <= 1.0:
        raise ValueError(f"method.alpha must be in [0, 1], got {cfg.method.alpha}.")


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _collector(cfg: DictConfig, algo: Algorithm) -> Collector | MultiSyncCollector:
    kwargs = dict(
        policy=algo.exploration_policy,
        frames_per_batch=cfg.algo.frames_per_batch,
        total_frames=cfg.total_frames,
        init_random_frames=cfg.algo.init_random_frames,
        device="cpu",
    )
    if cfg.collector.kind == "single":
        collector = Collector(env_factory(cfg.env, cfg.collector.num_envs), **kwargs)
    elif cfg.collector.kind == "multi_sync":
        collector = MultiSyncCollector(
            [env_factory(cfg.env, cfg.collector.num_envs)] * cfg.collector.num_workers, **kwargs
        )
    else:
        raise ValueError(f"Unknown collector kind {cfg.collector.kind!r}: single or multi_sync.")
    collector.set_seed(cfg.seed)
    collector.reset()  # the envs were first reset unseeded, when the collector was built
    return collector


def _replay_buffer(cfg: DictConfig) -> TensorDictReplayBuffer:
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.algo.buffer_size), batch_size=cfg.algo.batch_size)
    if cfg.method.name == "lb_dr":
        rb.append_transform(DiscountedReturnToGo(cfg.algo.gamma, reward_floor=cfg.method.get("reward_floor")))
    return rb


def _logger(cfg: DictConfig, run_dir: Path) -> Logger:
    return get_logger(
        cfg.logger.kind, logger_name=str(run_dir), experiment_name=cfg.logger.experiment, **cfg.logger.get("kwargs", {})
    )


@torch.no_grad()
def evaluate(policy, env: EnvBase, episodes: int, max_steps: int) -> dict[str, float]:
    """Average return (and success rate, if the env reports it) over ``episodes`` deterministic episodes."""
    returns, successes = [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(episodes):
            rollout = env.rollout(max_steps, policy, break_when_any_done=True)
            returns.append(float(rollout["next", "reward"].sum()))
            if ("next", "is_success") in rollout.keys(True):
                successes.append(float(rollout["next", "is_success"][-1].any()))
    metrics = {"eval/return": float(np.mean(returns))}
    if successes:
        metrics["eval/success_rate"] = float(np.mean(successes))
    return metrics


def _update(algo: Algorithm, optimizer: torch.optim.Optimizer, batch) -> dict[str, float]:
    losses = algo.loss(batch)
    total = sum(value for key, value in losses.items() if key.startswith("loss_") or key == "loss")
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    optimizer.step()
    algo.target_updater.step()
    metrics = {f"train/{key}": float(value.detach()) for key, value in losses.items() if key.startswith("loss")}
    for key, value in getattr(algo.loss.value_estimator, "diagnostics", {}).items():
        metrics[f"lower_bound/{key}"] = float(value)
    return metrics


def train(cfg: DictConfig, run_dir: str | Path = ".") -> dict[str, float]:
    """Runs one experiment described by ``cfg``; logs under ``run_dir`` and returns the last metrics."""
    check_config(cfg)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    _seed_everything(cfg.seed)

    spec_env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, spec_env)
    spec_env.close()
    rb = _replay_buffer(cfg)
    if cfg.method.name == "lb_dr":
        lower_bound(algo.loss, rb, alpha=cfg.method.alpha)
    optimizer = torch.optim.Adam(algo.loss.parameters(), lr=cfg.algo.lr, eps=cfg.algo.adam_eps)
    eval_env = env_factory(cfg.env)()
    eval_env.set_seed(cfg.seed + 10_000)
    collector = _collector(cfg, algo)
    logger = _logger(cfg, run_dir)

    frames, updates, metrics = 0, 0, {}
    next_eval = cfg.eval.every_frames
    start = time.perf_counter()
    progress = tqdm(total=cfg.total_frames, disable=not cfg.progress_bar, desc=f"{cfg.algo.name}/{cfg.method.name}")
    for data in collector:
        rb.extend(data.reshape(-1))
        frames += data.numel()
        algo.anneal(data.numel())
        metrics = {"frames": frames}
        ended = data["next", "done"].squeeze(-1)
        if ended.any():
            metrics["train/return"] = float(data["next", "episode_reward"][ended].mean())
        if frames >= cfg.algo.init_random_frames:
            for _ in range(cfg.algo.updates_per_batch):
                metrics.update(_update(algo, optimizer, rb.sample()))
                updates += 1
            collector.update_policy_weights_()
        elapsed = time.perf_counter() - start
        metrics.update({"perf/frames_per_s": frames / elapsed, "perf/updates_per_s": updates / elapsed})
        if frames >= next_eval or frames >= cfg.total_frames:
            metrics.update(evaluate(algo.policy, eval_env, cfg.eval.episodes, cfg.eval.max_steps))
            next_eval += cfg.eval.every_frames
        for key, value in metrics.items():
            if key != "frames":
                logger.log_scalar(key, value, step=frames)
        progress.update(data.numel())
        progress.set_postfix({k: f"{v:.3g}" for k, v in metrics.items() if k.startswith("eval/")})
    progress.close()
    collector.shutdown()
    eval_env.close()
    return metrics
