"""The run's plumbing, from TorchRL parts: seeding, the collector and its env resets, the logger."""

from __future__ import annotations

import os
import random
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.collectors import Collector, MultiAsyncCollector, MultiSyncCollector
from torchrl.record.loggers import Logger, get_logger

from torchrl_lb.collectors import ArrivalOrderTrajIds, ray_collector
from torchrl_lb.trainer.algorithms import Algorithm
from torchrl_lb.trainer.choices import CollectorKind, LoggerKind, Optimizer
from torchrl_lb.trainer.config import AlgoConfig, CollectorConfig, EnvConfig, LoggerConfig
from torchrl_lb.trainer.envs import env_factory

__all__ = [
    "seed_everything",
    "trajectory_numbering",
    "make_collector",
    "make_optimizer",
    "sync_policy_weights",
    "reset_envs",
    "make_logger",
]


_MULTI_PROCESS = {CollectorKind.multi_sync: MultiSyncCollector, CollectorKind.multi_async: MultiAsyncCollector}


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def trajectory_numbering(cfg: CollectorConfig) -> ArrivalOrderTrajIds | None:
    """The renumbering of trajectory ids in arrival order that the multi-process collectors need (their
    workers draw ids from a shared pool in racy order), as their ``postproc``; None for the others (one process
    numbers its trajectories in a fixed order, and Ray runs do not repeat themselves anyway)."""
    return ArrivalOrderTrajIds() if CollectorKind(cfg.kind) in _MULTI_PROCESS else None


def make_optimizer(cfg: AlgoConfig, parameters) -> torch.optim.Optimizer:
    """The optimiser of every term's parameters: Adam (``adam_eps``, ``adam_beta1``), or RMSprop as MinAtar's
    reference DQN runs it (``rmsprop_alpha``, ``rmsprop_eps``, ``rmsprop_momentum``, ``rmsprop_centered``)."""
    if Optimizer(cfg.optimizer) is Optimizer.adam:
        return torch.optim.Adam(parameters, lr=cfg.lr, eps=cfg.adam_eps, betas=(cfg.adam_beta1, 0.999))
    return torch.optim.RMSprop(
        parameters,
        lr=cfg.lr,
        alpha=cfg.rmsprop_alpha,
        eps=cfg.rmsprop_eps,
        momentum=cfg.rmsprop_momentum,
        centered=cfg.rmsprop_centered,
    )


def make_collector(
    cfg: CollectorConfig,
    env: EnvConfig,
    algo: Algorithm,
    *,
    frames_per_batch: int,
    total_frames: int,
    init_random_frames: int,
    seed: int,
    frames_done: int = 0,
    postproc: ArrivalOrderTrajIds | None = None,
):
    """TorchRL's collector of kind ``cfg.kind``, its envs reset with the seed of step ``frames_done``.

    A resumed run then loads the collector's state (``load_state_dict``), frame counters included, so it is
    built for the whole run; but TorchRL's RayCollector does not restore its own count (only its workers'),
    so it is given the frames still to come. ``postproc`` (:func:`trajectory_numbering`) goes to the
    multi-process collectors, which apply it in this process to each gathered batch.

    Ray workers get the policy's weights from :func:`sync_policy_weights`, through Ray's object store, not from
    TorchRL's default ``RayWeightSyncScheme`` (so no weight sync scheme is given: ``weight_sync_schemes={}``): at
    the first update that one starts a Ray actor process and joins a torch.distributed (Gloo) group of this
    process and every worker, within a fixed 60 s that TorchRL offers no setting for, and which a loaded machine
    overruns (``DistStoreError: wait timeout after 60000ms``; 4 s idle, 40 to over 60 s with two busy processes
    on 2 cores).
    """
    kind = CollectorKind(cfg.kind)
    kwargs = dict(
        policy=algo.exploration_policy,
        frames_per_batch=frames_per_batch,
        total_frames=total_frames - (frames_done if kind is CollectorKind.ray else 0),
        init_random_frames=init_random_frames,
        device="cpu",
    )
    if postproc is not None and kind not in _MULTI_PROCESS:
        raise ValueError(f"A postproc is for the multi-process collectors, not collector.kind={kind}.")
    if kind is CollectorKind.single:
        collector = Collector(env_factory(env, cfg.num_envs), **kwargs)
    elif kind in _MULTI_PROCESS:
        collector = _MULTI_PROCESS[kind](
            [env_factory(env, cfg.num_envs)] * cfg.num_workers, postproc=postproc, **kwargs
        )
    else:
        collector = ray_collector(
            env_factory(env, cfg.num_envs),
            num_collectors=cfg.num_workers,
            sync=cfg.sync,
            ray_init_config=dict(cfg.ray_init),
            weight_sync_schemes={},
            **kwargs,
        )
    reset_envs(collector, seed + frames_done, postproc)
    return collector


def sync_policy_weights(collector, policy: torch.nn.Module) -> None:
    """Gives the collector's workers the current weights of ``policy`` (the one the collector was built with),
    once they are applied: TorchRL's ``update_policy_weights_`` for the local and multi-process collectors; for
    Ray's, one copy of the weights in Ray's object store, loaded by each remote collector's own
    ``update_policy_weights_`` (a Ray call, queued after the batch it is collecting, so its next batch uses them)
    and waited for, so that a worker's failure is raised here. Nothing to join and no timeout (see
    :func:`make_collector`)."""
    from torchrl.collectors.distributed import RayCollector

    if not isinstance(collector, RayCollector):
        collector.update_policy_weights_()
        return
    import ray

    weights = ray.put(TensorDict.from_module(policy).data.cpu())
    ray.get([worker.update_policy_weights_.remote(weights) for worker in collector.remote_collectors])


def reset_envs(collector, seed: int, numbering: ArrivalOrderTrajIds | None = None) -> None:
    """Reseeds and resets the collector's envs: how a run starts and resumes (gym envs' internal state is not
    checkpointed), and, with ``checkpoint.reset_envs``, what every save does, so that a resumed run goes on
    exactly as an uninterrupted one. Every trajectory is cut there, so the ``numbering`` of the collector's ids
    forgets the open ones.

    TorchRL's RayCollector has neither: its remote envs keep running (Ray runs are not reproducible anyway).
    The bounds stay valid: episodes closed early at a resume (or a resetting save) only lose their bound, and a later
    termination bounds the rows that follow with their own return."""
    if hasattr(collector, "reset"):
        collector.set_seed(seed)
        collector.reset()
        if numbering is not None:
            numbering.forget_open()


def make_logger(cfg: LoggerConfig, run_dir: Path) -> Logger:
    """TorchRL's logger of kind ``cfg.kind``, writing under ``run_dir``."""
    kwargs = OmegaConf.to_container(cfg.kwargs, resolve=True)
    if cfg.kind == LoggerKind.mlflow:
        return _mlflow_logger(cfg, run_dir, kwargs.get("mlflow_kwargs", {}))
    return get_logger(str(cfg.kind), logger_name=str(run_dir), experiment_name=cfg.experiment, **kwargs)


def _mlflow_logger(cfg: LoggerConfig, run_dir: Path, mlflow_kwargs: dict) -> Logger:
    """TorchRL's MLFlowLogger, tracking to ``logger.tracking_uri`` (a server or database), or by default to a
    file store in the run directory, which MLflow 3 only opens when ``MLFLOW_ALLOW_FILE_STORE`` is set."""
    from torchrl.record.loggers.mlflow import MLFlowLogger

    uri = cfg.tracking_uri
    if uri is None:
        os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
        uri = run_dir.resolve().as_uri()
    return MLFlowLogger(exp_name=cfg.experiment, tracking_uri=uri, **mlflow_kwargs)
