"""Where a training iteration's time goes, per bundle: collection, writing, sampling, the loss's forward pass, the
backward pass, the optimiser (clipping and Adam), the target update and the metrics, in microseconds per frame.

    python benchmarks/iteration_breakdown.py cartpole_dqn [overrides ...] [--compile] [--batches N]

The parts are built as ``sota-implementations/train.py`` builds them (same config, buffer, loss, collector) and
timed one at a time, each over its own repetitions, on one thread; per frame, each part counts as often as the
bundle runs it (``updates_per_batch`` updates per ``frames_per_batch`` frames, one metrics readout per batch).
With ``--compile`` the gradient step runs as ``compile.enabled=true`` runs it (forward, backward and optimiser
are one graph then, so they are timed together), and the time it took to compile is printed apart.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from trainer_configs import config  # noqa: E402

from torchrl_lb.trainer.algorithms import build_algorithm  # noqa: E402
from torchrl_lb.trainer.builders import make_collector  # noqa: E402
from torchrl_lb.trainer.envs import env_factory  # noqa: E402
from torchrl_lb.trainer.methods import attach_bounds, make_method, make_storage  # noqa: E402
from torchrl_lb.trainer.update import gradient_step, maybe_compile  # noqa: E402


def per_call(fn, repeats: int, warmup: int = 10) -> float:
    """Seconds per call of ``fn`` (after ``warmup`` calls)."""
    for _ in range(warmup):
        fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def breakdown(overrides: list[str], *, compiled: bool, batches: int, repeats: int) -> dict[str, float]:
    """Microseconds per frame of each part of an iteration of the run ``overrides`` configure."""
    torch.set_num_threads(1)
    cfg = config(*overrides, f"compile.enabled={str(compiled).lower()}")
    torch.manual_seed(cfg.seed)
    method = make_method(cfg)
    spec_env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, spec_env)
    spec_env.close()
    rb = method.replay_buffer(
        make_storage(cfg.buffer, cfg.algo.buffer_size), cfg.algo.batch_size, cfg.algo.gamma, cfg.env
    )
    extra_losses = {**algo.extra_losses, **method.prepare_loss(algo, rb, cfg.algo.gamma, cfg.env)}
    attach_bounds(method, algo.loss, rb, cfg.algo.gamma, cfg.env)  # train.py's two lines
    optimizer = torch.optim.Adam(algo.loss.parameters(), lr=cfg.algo.lr, eps=cfg.algo.adam_eps)
    frames_per_batch = cfg.algo.frames_per_batch
    # The policy acts from the first frame (no random warm-up), as it does for most of a run.
    collector = make_collector(
        cfg.collector,
        cfg.env,
        algo,
        frames_per_batch=frames_per_batch,
        total_frames=frames_per_batch * (batches + 4),
        init_random_frames=0,
        seed=cfg.seed,
    )
    times = {"collection": 0.0, "writing": 0.0}
    batch_iter = iter(collector)
    try:
        for index in range(batches + 2):  # two batches to warm up
            start = time.perf_counter()
            data = next(batch_iter)
            collected = time.perf_counter()
            method.write(rb, data)
            if index >= 2:
                times["collection"] += collected - start
                times["writing"] += time.perf_counter() - collected
    finally:
        collector.shutdown()
    frames = batches * frames_per_batch
    out = {key: 1e6 * value / frames for key, value in times.items()}
    updates_per_frame = cfg.algo.updates_per_batch / frames_per_batch
    batch = rb.sample()
    parameters = list(algo.loss.parameters())
    out["sampling"] = 1e6 * updates_per_frame * per_call(rb.sample, repeats)
    if compiled:
        step = maybe_compile(gradient_step(algo, optimizer, extra_losses, cfg.algo.max_grad_norm), cfg.compile)
        start = time.perf_counter()
        step(batch, True)
        step(batch, False)
        out["compilation, s (once)"] = time.perf_counter() - start
        out["gradient step (one graph)"] = 1e6 * updates_per_frame * per_call(lambda: step(batch, True), repeats)
    else:

        def forward():
            losses = algo.loss(batch)
            for name, term in extra_losses.items():
                losses[name] = term(batch)
            return losses

        def forward_backward():
            optimizer.zero_grad(set_to_none=True)
            algo.backward(forward())

        def optimise():
            if cfg.algo.max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(parameters, cfg.algo.max_grad_norm)
            optimizer.step()

        forward_time = per_call(forward, repeats)
        out["forward"] = 1e6 * updates_per_frame * forward_time
        out["backward"] = 1e6 * updates_per_frame * (per_call(forward_backward, repeats) - forward_time)
        forward_backward()
        out["optimiser"] = 1e6 * updates_per_frame * per_call(optimise, repeats)
    if algo.target_updater is not None:
        out["target update"] = (
            1e6
            * updates_per_frame
            / cfg.algo.target_update_every
            * per_call(algo.target_updater.step, max(10, repeats // 10))
        )

    def readout():  # the once-per-batch metrics of train.py's update(report=True)
        float(algo.q_value(batch).mean())
        for value in getattr(algo.loss.value_estimator, "diagnostics", {}).values():
            float(value)

    out["metrics"] = 1e6 / frames_per_batch * per_call(readout, max(10, repeats // 10))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("experiment")
    parser.add_argument("overrides", nargs="*", help="more config overrides, e.g. method=lb_dr")
    parser.add_argument("--compile", action="store_true", help="time the compiled gradient step")
    parser.add_argument("--batches", type=int, default=8, help="collector batches to time")
    parser.add_argument("--repeats", type=int, default=200, help="calls per timed part")
    args = parser.parse_args()
    parts = breakdown(
        [f"experiment={args.experiment}", *args.overrides],
        compiled=args.compile,
        batches=args.batches,
        repeats=args.repeats,
    )
    total = sum(value for key, value in parts.items() if not key.endswith("(once)"))
    label = "compiled" if args.compile else "eager"
    print(f"| {args.experiment} {' '.join(args.overrides)} ({label}) | us per frame | share |")
    print("|---|---|---|")
    for key, value in parts.items():
        if key.endswith("(once)"):
            print(f"| {key} | {value:.1f} | |")
        else:
            print(f"| {key} | {value:.0f} | {value / total:.0%} |")
    print(f"| total | {total:.0f} (= {1e6 / total:.0f} frames/s) | |")


if __name__ == "__main__":
    main()
