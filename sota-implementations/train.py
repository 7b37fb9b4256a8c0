"""Off-policy training with or without value target lower bounding, configured by Hydra.

    python sota-implementations/train.py env=mountaincar algo=dqn method=lb_dr seed=3
    python sota-implementations/train.py -m method=none,lb_dr seed=0,1,2
    python sota-implementations/train.py experiment=mountaincar_dqn --cfg job    # every setting, with defaults

One loop serves every algorithm (``algo=``: TorchRL's DQN, discrete SAC, DDPG, TD3, SAC, REDQ and CrossQ losses, built in
``torchrl_lb.trainer.algorithms``) and every method (``method=``: ``none`` is the baseline; ``lb_dr`` stores the
discounted return-to-go with each transition and bounds the loss's TD target by it; see
``torchrl_lb.trainer.methods``). Its config schema is ``torchrl_lb.trainer.config``.
"""

from __future__ import annotations

import time
from contextlib import ExitStack, closing
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.checkpoint import GlobalRNGState

from torchrl_lb import lower_bound
from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.builders import (
    make_collector,
    make_logger,
    make_optimizer,
    reset_envs,
    seed_everything,
    sync_policy_weights,
    trajectory_numbering,
)
from torchrl_lb.trainer.checkpoint import (
    VerifiedCheckpoint,
    checkpoint_rotation,
    latest_checkpoint,
    load_components,
    restore,
    run_config,
)
from torchrl_lb.trainer.registry import register_configs
from torchrl_lb.trainer.envs import env_factory
from torchrl_lb.trainer.evaluation import eval_policy, evaluate
from torchrl_lb.trainer.methods import make_storage, make_method
from torchrl_lb.trainer.progress import make_progress
from torchrl_lb.provenance import record_start, record_stop
from torchrl_lb.trainer.schedules import linear_lr, set_lr
from torchrl_lb.trainer.update import gradient_step, maybe_compile
from torchrl_lb.trainer.validation import check_config, check_outputs

register_configs()


@hydra.main(config_path="../configs", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> dict[str, float]:
    """Trains as ``cfg`` says, logging under ``cfg.run_dir`` (or, with ``cfg.resume``, continuing the run in that
    directory from its latest checkpoint); returns the last logged metrics."""
    # Refuse a config that cannot run as meant before anything is built.
    check_config(cfg)
    run_dir = Path(cfg.resume or cfg.run_dir)
    rotation = checkpoint_rotation(run_dir, cfg.checkpoint.keep)
    if cfg.resume:
        latest_checkpoint(rotation)  # a mistyped or empty resume= directory: refused before anything is written
    check_outputs(cfg, run_dir)
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    seed_everything(cfg.seed)

    # The algorithm: its networks, exploration policy and TorchRL loss (DQNLoss, DiscreteSACLoss, DDPGLoss, TD3Loss,
    # SACLoss, REDQLoss or CrossQLoss); then the method's TorchRL replay buffer (a TensorDictReplayBuffer, or for
    # hindsight relabelling a HindsightReplayBuffer, which extends it) with the method's transforms.
    method = make_method(cfg)
    spec_env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, spec_env)
    spec_env.close()
    loss = algo.loss
    rb = method.replay_buffer(
        make_storage(cfg.buffer, cfg.algo.buffer_size), cfg.algo.batch_size, cfg.algo.gamma, cfg.env
    )
    extra_losses = {**algo.extra_losses, **method.prepare_loss(algo, rb, cfg.algo.gamma, cfg.env)}
    # The two lines of value target lower bounding, for the methods that bound by the return (lb_dr, nstep_lb_dr,
    # lb_dr_gd; q_lb stores it for its penalty) and the target (the lb_* methods; lb_gd's goal bound is made by
    # its buffer):
    return_to_go = method.return_to_go(cfg.algo.gamma, cfg.env)
    if return_to_go is not None:
        return_to_go.attach(rb)  # the discounted return-to-go stored with every row, as the rows are written
    if method.bounds_target:
        lower_bound(loss, rb, alpha=method.alpha)  # the loss's TD target y becomes max(f, y)
    optimizer = make_optimizer(cfg.algo, loss.parameters())

    # Checkpoints: TorchRL's torchrl.checkpoint, every file digested; a resumed run loads the latest.
    counters = {
        "frames": 0,
        "updates": 0,
        "next_eval": cfg.eval.every_frames,
        "next_checkpoint": cfg.checkpoint.every_frames or cfg.total_frames + 1,
    }
    checkpoint = VerifiedCheckpoint(
        loss=loss, exploration=algo.exploration_policy, optimizer=optimizer, buffer=rb, counters=counters
    )  # the counters dict is restored in place
    if algo.target_updater is not None:  # (CrossQ has no target networks)
        checkpoint.register("target_updater", algo.target_updater)
    if algo.normalizer is not None:
        checkpoint.register("normalizer", algo.normalizer)
    resume_from = restore(cfg, rotation, checkpoint) if cfg.resume else None
    if resume_from is None:
        (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    record_start(run_dir, run_config(cfg), resumed=resume_from is not None)  # provenance.json: commit, versions

    # What starts processes or holds files (Ray actors, worker processes, envs, the logger) is closed on the way
    # out, whether the run ends or fails: a failed run leaves nothing running behind it.
    with ExitStack() as cleanup:
        eval_env = cleanup.enter_context(closing(env_factory(cfg.env, evaluation=True)()))
        policy = eval_policy(cfg.eval, algo, eval_env)
        traj_ids = trajectory_numbering(cfg.collector)  # worker processes: ids in arrival order, not the workers' race
        collector = make_collector(
            cfg.collector,
            cfg.env,
            algo,
            frames_per_batch=cfg.algo.frames_per_batch,
            total_frames=cfg.total_frames,
            init_random_frames=cfg.algo.init_random_frames,
            seed=cfg.seed,
            frames_done=counters["frames"],
            postproc=traj_ids,
        )
        cleanup.callback(collector.shutdown)
        checkpoint.register("collector", collector).register("rng", GlobalRNGState())
        if traj_ids is not None:
            checkpoint.register("traj_ids", traj_ids)
        if resume_from is not None:
            # its frame counters and trajectory-id pool (and their numbering): new trajectories get ids no row has
            load_components(checkpoint, resume_from, ["collector"] + (["traj_ids"] if traj_ids is not None else []))
        logger = make_logger(cfg.logger, run_dir)
        cleanup.callback(logger.close)  # flushes; finishes a W&B run
        if resume_from is not None:
            load_components(checkpoint, resume_from, ["rng"])  # last: building the collector and logger draws numbers
            # The saved run's envs are gone (make_collector started new episodes): close what the buffer holds of
            # their episodes, and give the new ones new trajectory ids.
            method.before_reset(rb)
            if traj_ids is not None:
                traj_ids.forget_open()

        # One gradient step (loss with its bounded target, backward, clipping, Adam), compiled if compile.enabled.
        optimize = maybe_compile(gradient_step(algo, optimizer, extra_losses, cfg.algo.max_grad_norm), cfg.compile)

        def update(batch, *, report: bool) -> dict[str, float]:
            """One gradient step on ``batch`` (and a target update when due); with ``report``, the metrics of this
            update (done once per batch, since only the last update's are logged and the Q readout costs a pass)."""
            # every term, but the actor's only on its turn (algo.policy_delay; Adam skips what has no gradient)
            losses = optimize(batch, (counters["updates"] + 1) % cfg.algo.policy_delay == 0)
            counters["updates"] += 1
            if algo.target_updater is not None and counters["updates"] % cfg.algo.target_update_every == 0:
                algo.target_updater.step()
            if not report:
                return {}
            metrics = {f"train/{key}": float(value.detach()) for key, value in losses.items() if key.startswith("loss")}
            metrics["train/q_value"] = float(algo.q_value(batch).mean())
            estimator = loss.value_estimator  # the bound's diagnostics: how often, and how much, it raised y
            prefix = getattr(estimator, "diagnostics_prefix", "lower_bound")
            for key, value in getattr(estimator, "diagnostics", {}).items():
                metrics[f"{prefix}/{key}"] = float(value)
            if metrics.get(f"{prefix}/frac_invalid_bound", 0.0) > 0:  # compiled: dropped in the graph, refused here
                raise ValueError("The sampled batch carried NaN or +inf bounds: check what writes them.")
            return metrics

        # The loop: collect, store (the bound is made as rows are written), update, evaluate, log, checkpoint.
        metrics = {}
        start, start_frames, start_updates = time.perf_counter(), counters["frames"], counters["updates"]
        # a bar, or with parallel sweep jobs one line per tenth of the run (bars of two jobs would interleave)
        progress = make_progress(
            cfg.total_frames,
            counters["frames"],
            f"{cfg.env.name} {cfg.algo.name}/{cfg.method.name} seed {cfg.seed}",
            cfg.progress_bar,
        )
        for data in collector:
            algo.observe(data)  # observation statistics, if normalised
            method.write(rb, data)
            frames = counters["frames"] = counters["frames"] + data.numel()
            algo.anneal(data.numel())
            metrics = {"frames": frames}
            ended = data["next", "done"].squeeze(-1)
            if ended.any():
                metrics["train/return"] = float(data["next", "episode_reward"][ended].mean())
            if cfg.algo.lr_end is not None:  # the linear schedule, from the frames alone (a resume follows it exactly)
                metrics["train/lr"] = linear_lr(cfg.algo.lr, cfg.algo.lr_end, frames, cfg.total_frames)
                set_lr(optimizer, metrics["train/lr"])
            if frames >= cfg.algo.init_random_frames and len(rb):  # (a hindsight buffer holds unfinished episodes)
                for step in range(cfg.algo.updates_per_batch):
                    metrics.update(update(rb.sample(), report=step == cfg.algo.updates_per_batch - 1))
                sync_policy_weights(collector, algo.exploration_policy)
            elapsed = time.perf_counter() - start
            metrics["perf/frames_per_s"] = (frames - start_frames) / elapsed
            metrics["perf/updates_per_s"] = (counters["updates"] - start_updates) / elapsed
            if frames >= counters["next_eval"] or frames >= cfg.total_frames:
                eval_env.set_seed(cfg.seed + 10_000 + frames)  # evaluation episodes depend on nothing but the step
                metrics.update(evaluate(policy, eval_env, cfg.eval.episodes, cfg.eval.max_steps))
                counters["next_eval"] += cfg.eval.every_frames
            for key, value in metrics.items():
                if key != "frames":
                    logger.log_scalar(key, value, step=frames)
            progress.update(data.numel())
            progress.set_postfix({k: f"{v:.3g}" for k, v in metrics.items() if k.startswith("eval/")})
            if counters["next_checkpoint"] <= frames < cfg.total_frames:
                counters["next_checkpoint"] += cfg.checkpoint.every_frames
                if cfg.checkpoint.reset_envs:  # new episodes here too, as a resume from this checkpoint starts
                    method.before_reset(rb)
                    reset_envs(collector, cfg.seed + frames, traj_ids)
                rotation.save(checkpoint, step=frames, metadata={"frames": frames, "config": run_config(cfg)})
        progress.close()
    record_stop(run_dir)
    return metrics


if __name__ == "__main__":
    main()
