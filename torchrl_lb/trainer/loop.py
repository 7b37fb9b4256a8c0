"""The training loop: collect, write to the lower-bounded replay buffer, update, evaluate, log.

One loop serves every algorithm (see :mod:`torchrl_lb.trainer.algorithms`) and every method (see
:mod:`torchrl_lb.trainer.methods`: ``none`` is the baseline; ``lb_dr`` adds
:class:`~torchrl_lb.DiscountedReturnToGo` to the buffer and :func:`~torchrl_lb.lower_bound` to the loss).
"""
from __future__ import annotations

import os
import random
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModuleBase
from torchrl.checkpoint import CheckpointError, CheckpointRotation, GlobalRNGState
from torchrl.collectors import Collector, MultiAsyncCollector, MultiSyncCollector
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type
from torchrl.modules import EGreedyModule
from torchrl.record.loggers import Logger, get_logger
from tqdm import tqdm

from torchrl_lb.collectors import ray_collector
from torchrl_lb.trainer.algorithms import Algorithm, build_algorithm
from torchrl_lb.trainer.checkpoint import (
    VerifiedCheckpoint,
    check_resumable,
    checkpoint_rotation,
    latest_checkpoint,
    remove_partial_writes,
)
from torchrl_lb.trainer.envs import env_factory
from torchrl_lb.trainer.methods import (
    METHODS,
    cut_episodes,
    fill_behaviour_log_prob,
    install_method,
    replay_buffer,
)
from torchrl_lb.trainer.validation import check_config, check_outputs

__all__ = ["train", "check_config"]

def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _collector(cfg: DictConfig, algo: Algorithm, frames_done: int):
    """The collector, its envs reset with the seed of step ``frames_done``.

    A resumed run then loads the collector's state (``load_state_dict``), frame counters included, so it is
    built for the whole run; but TorchRL's RayCollector does not restore its own count (only its workers'),
    so it is given the frames still to come.
    """
    kwargs = dict(
        policy=algo.exploration_policy,
        frames_per_batch=cfg.algo.frames_per_batch,
        total_frames=cfg.total_frames - (frames_done if cfg.collector.kind == "ray" else 0),
        init_random_frames=cfg.algo.init_random_frames,
        device="cpu",
    )
    if cfg.collector.kind == "single":
        collector = Collector(env_factory(cfg.env, cfg.collector.num_envs), **kwargs)
    elif cfg.collector.kind in ("multi_sync", "multi_async"):
        kind = MultiSyncCollector if cfg.collector.kind == "multi_sync" else MultiAsyncCollector
        collector = kind([env_factory(cfg.env, cfg.collector.num_envs)] * cfg.collector.num_workers, **kwargs)
    elif cfg.collector.kind == "ray":
        collector = ray_collector(
            env_factory(cfg.env, cfg.collector.num_envs), num_collectors=cfg.collector.num_workers,
            sync=cfg.collector.sync, ray_init_config=dict(cfg.collector.get("ray_init") or {}), **kwargs,
        )
    else:
        raise ValueError(f"Unknown collector kind {cfg.collector.kind!r}: single, multi_sync, multi_async or ray.")
    _reset_envs(collector, cfg.seed + frames_done)
    return collector


def _reset_envs(collector, seed: int) -> None:
    """Reseeds and resets the collector's envs: how a run starts, and what every checkpoint does, so that a
    resumed run goes on exactly as an uninterrupted one (gym envs' internal state is not checkpointed).

    TorchRL's RayCollector has neither: its remote envs keep running (Ray runs are not reproducible anyway).
    The bounds stay valid: episodes closed early at a checkpoint only lose their bound, and a later
    termination bounds the rows that follow with their own return."""
    if hasattr(collector, "reset"):
        collector.set_seed(seed)
        collector.reset()


def _use_end_of_life(algo: Algorithm, env_cfg: DictConfig, sequences: bool) -> None:
    """Trains with ``env.terminated_key`` (Atari: end-of-life) as the termination of the TD target. Multi-step
    targets on sub-trajectories keep ``done`` too, where the sampler marks the end of each slice."""
    key = env_cfg.get("terminated_key")
    if key and sequences:
        algo.loss.set_keys(terminated=key)
    elif key:
        algo.loss.set_keys(done=key, terminated=key)


def _logger(cfg: DictConfig, run_dir: Path) -> Logger:
    kwargs = cfg.logger.get("kwargs")
    kwargs = OmegaConf.to_container(kwargs, resolve=True) if kwargs is not None else {}
    if cfg.logger.kind == "mlflow":
        return _mlflow_logger(cfg.logger, run_dir, kwargs.get("mlflow_kwargs", {}))
    return get_logger(cfg.logger.kind, logger_name=str(run_dir), experiment_name=cfg.logger.experiment, **kwargs)


def _mlflow_logger(logger_cfg: DictConfig, run_dir: Path, mlflow_kwargs: dict) -> Logger:
    """TorchRL's MLFlowLogger, tracking to ``logger.tracking_uri`` (a server or database), or by default to a
    file store in the run directory, which MLflow 3 only opens when ``MLFLOW_ALLOW_FILE_STORE`` is set."""
    from torchrl.record.loggers.mlflow import MLFlowLogger

    uri = logger_cfg.get("tracking_uri")
    if uri is None:
        os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
        uri = run_dir.resolve().as_uri()
    return MLFlowLogger(exp_name=logger_cfg.experiment, tracking_uri=uri, **mlflow_kwargs)


def _eval_policy(eval_cfg: DictConfig, algo: Algorithm, env: EnvBase):
    """The deterministic policy, or it with a fixed share ``epsilon`` of random actions (Atari's 5%)."""
    if eval_cfg.policy == "deterministic":
        return algo.policy
    if eval_cfg.policy == "epsilon":
        return EpsilonRandomActions(algo.policy, env.action_spec, eval_cfg.epsilon)
    raise ValueError(f"eval.policy must be 'deterministic' or 'epsilon', got {eval_cfg.policy!r}.")


class EpsilonRandomActions(TensorDictModuleBase):
    """The deterministic action of ``policy``, replaced by a uniformly random one with probability ``epsilon``.

    TorchRL's ``EGreedyModule`` acts only under ``ExplorationType.RANDOM``, which would also make a stochastic
    actor sample; evaluation wants the actor's deterministic action and the random share on top.
    """

    def __init__(self, policy: TensorDictModuleBase, action_spec, epsilon: float) -> None:
        super().__init__()
        self.policy = policy
        self.greedy = EGreedyModule(action_spec, eps_init=epsilon, eps_end=epsilon)
        self.in_keys, self.out_keys = list(policy.in_keys), list(policy.out_keys)

    def forward(self, tensordict):
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            tensordict = self.policy(tensordict)
        with set_exploration_type(ExplorationType.RANDOM):
            return self.greedy(tensordict)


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


def _update(algo: Algorithm, optimizer: torch.optim.Optimizer, batch, extra_losses: dict, *, report: bool,
            update_target: bool, max_grad_norm: float | None = None):
    """One gradient step (and a target update if ``update_target``); with ``report``, also the metrics of this
    update (done once per iteration, since only the last update's are logged and the learned-Q readout costs a
    forward pass)."""
    losses = algo.loss(batch)
    extra = algo.extra_loss(batch)
    if extra is not None:
        losses["loss_action_l2"] = extra
    for name, term in extra_losses.items():  # the method's (optimality tightening, q_lb)
        losses[name] = term(batch)
    total = sum(value for key, value in losses.items() if key.startswith("loss_") or key == "loss")
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    if max_grad_norm is not None:
        torch.nn.utils.clip_grad_norm_(algo.loss.parameters(), max_grad_norm)
    optimizer.step()
    if update_target:
        algo.target_updater.step()
    if not report:
        return {}
    metrics = {f"train/{key}": float(value.detach()) for key, value in losses.items() if key.startswith("loss")}
    metrics["train/q_value"] = float(algo.q_value(batch).mean())
    estimator = algo.loss.value_estimator
    prefix = getattr(estimator, "diagnostics_prefix", "lower_bound")
    for key, value in getattr(estimator, "diagnostics", {}).items():
        metrics[f"{prefix}/{key}"] = float(value)
    return metrics


def _run_config(cfg: DictConfig) -> dict:
    """What must match between a run and its resumption (everything but how it is watched, resumed, or how
    many checkpoints are kept)."""
    config = OmegaConf.to_container(cfg, resolve=True)
    for key in ("resume", "progress_bar", "num_threads"):
        config.pop(key, None)
    config.get("checkpoint", {}).pop("keep", None)
    return config


def train(cfg: DictConfig, run_dir: str | Path = ".") -> dict[str, float]:
    """Runs one experiment described by ``cfg``; logs under ``run_dir`` and returns the last metrics.

    With ``cfg.resume`` set, ``run_dir`` is that earlier run's directory and training continues from its
    latest checkpoint.
    """
    check_config(cfg)
    run_dir = Path(cfg.resume) if cfg.get("resume") else Path(run_dir)
    check_outputs(cfg, run_dir)
    if cfg.get("num_threads"):
        torch.set_num_threads(int(cfg.num_threads))
    _seed_everything(cfg.seed)

    method = METHODS[cfg.method.name]
    spec_env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, spec_env, record_behaviour=method.behaviour)
    spec_env.close()
    _use_end_of_life(algo, cfg.env, method.sequences)
    rb = replay_buffer(cfg)
    extra_losses = install_method(cfg, algo, rb)
    optimizer = torch.optim.Adam(algo.loss.parameters(), lr=cfg.algo.lr, eps=cfg.algo.adam_eps)
    counters = {"frames": 0, "updates": 0, "next_eval": cfg.eval.every_frames,
                "next_checkpoint": cfg.checkpoint.every_frames or cfg.total_frames + 1}
    checkpoint = VerifiedCheckpoint(loss=algo.loss, exploration=algo.exploration_policy,
                                    target_updater=algo.target_updater, optimizer=optimizer, buffer=rb,
                                    counters=counters)  # the counters dict is restored in place
    if algo.normalizer is not None:
        checkpoint.register("normalizer", algo.normalizer)
    rotation = checkpoint_rotation(run_dir, cfg.checkpoint.get("keep", 2))
    resume_from = _restore(cfg, rotation, checkpoint) if cfg.get("resume") else None
    if resume_from is None:
        (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    eval_env = env_factory(cfg.env, evaluation=True)()
    eval_policy = _eval_policy(cfg.eval, algo, eval_env)
    collector = _collector(cfg, algo, counters["frames"])
    checkpoint.register("collector", collector).register("rng", GlobalRNGState())
    if resume_from is not None:
        # its frame counters and trajectory-id pool: new trajectories get ids that no stored row has
        _load(checkpoint, resume_from, ["collector"])
    logger = _logger(cfg, run_dir)
    if resume_from is not None:
        _load(checkpoint, resume_from, ["rng"])  # last: building the collector and logger draws random numbers

    metrics = {}
    start, start_frames, start_updates = time.perf_counter(), counters["frames"], counters["updates"]
    progress = tqdm(
        total=cfg.total_frames, initial=counters["frames"], disable=not cfg.progress_bar,
        desc=f"{cfg.algo.name}/{cfg.method.name}",
    )
    target_every = cfg.algo.get("target_update_every", 1)
    for data in collector:
        algo.observe(data)
        if method.behaviour:
            fill_behaviour_log_prob(algo, data)
        rb.extend(data if method.multi_step else data.reshape(-1))  # MultiStepTransform needs the time dim
        frames = counters["frames"] = counters["frames"] + data.numel()
        algo.anneal(data.numel())
        metrics = {"frames": frames}
        ended = data["next", "done"].squeeze(-1)
        if ended.any():
            metrics["train/return"] = float(data["next", "episode_reward"][ended].mean())
        if frames >= cfg.algo.init_random_frames and len(rb):  # (a hindsight buffer holds unfinished episodes)
            for update in range(cfg.algo.updates_per_batch):
                last = update == cfg.algo.updates_per_batch - 1
                counters["updates"] += 1
                metrics.update(_update(algo, optimizer, rb.sample(), extra_losses, report=last,
                                       update_target=counters["updates"] % target_every == 0,
                                       max_grad_norm=cfg.algo.max_grad_norm))
            collector.update_policy_weights_()
        elapsed = time.perf_counter() - start
        metrics["perf/frames_per_s"] = (frames - start_frames) / elapsed
        metrics["perf/updates_per_s"] = (counters["updates"] - start_updates) / elapsed
        if frames >= counters["next_eval"] or frames >= cfg.total_frames:
            eval_env.set_seed(cfg.seed + 10_000 + frames)  # evaluation episodes depend on nothing but the step
            metrics.update(evaluate(eval_policy, eval_env, cfg.eval.episodes, cfg.eval.max_steps))
            counters["next_eval"] += cfg.eval.every_frames
        for key, value in metrics.items():
            if key != "frames":
                logger.log_scalar(key, value, step=frames)
        progress.update(data.numel())
        progress.set_postfix({k: f"{v:.3g}" for k, v in metrics.items() if k.startswith("eval/")})
        if frames >= counters["next_checkpoint"] and frames < cfg.total_frames:
            counters["next_checkpoint"] += cfg.checkpoint.every_frames
            cut_episodes(rb)  # the reset below cuts every episode: store or close what the buffer holds back
            _reset_envs(collector, cfg.seed + frames)
            rotation.save(checkpoint, step=frames, metadata={"frames": frames, "config": _run_config(cfg)})
    progress.close()
    logger.close()  # flushes; finishes a W&B run
    collector.shutdown()
    eval_env.close()
    return metrics


def _restore(cfg: DictConfig, rotation: CheckpointRotation, checkpoint: VerifiedCheckpoint) -> Path:
    """Checks the latest checkpoint (the config first, from its manifest; then the size and digest of every
    file) and loads all it holds but the collector and the RNG states, which come once the collector is built.
    Returns its path."""
    remove_partial_writes(rotation)
    path = latest_checkpoint(rotation)
    check_resumable(path, _run_config(cfg))
    try:
        checkpoint.verify(path)
    except CheckpointError as error:
        raise CheckpointError(f"Checkpoint {path} is corrupt or incomplete and cannot be resumed: {error}") from error
    _load(checkpoint, path, list(checkpoint.components))
    return path


def _load(checkpoint: VerifiedCheckpoint, path: Path, components: list[str]) -> None:
    """Loads ``components`` (verified already); a clear error if they cannot be."""
    try:
        checkpoint.load(path, components=components, verify=False)
    except Exception as error:  # noqa: BLE001 - any failure here means the checkpoint cannot be used
        raise CheckpointError(f"Checkpoint {path} is corrupt or incomplete and cannot be resumed: {error}") from error
