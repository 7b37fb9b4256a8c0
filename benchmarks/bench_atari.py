"""Collection plus training throughput of discrete SAC vs discrete SAC + lb-DR on Atari (Breakout), runs
alternated in one process, and the bytes each stored transition takes.

Both runs do the same work (same collector, batch, updates; lb-DR adds the return-to-go transform and the
bounded target), so the ratio is the method's overhead. Ratio = lb_dr / none frames/s, median of pairs.

    python benchmarks/bench_atari.py [--repeats N] [--frames F] [overrides ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from trainer_configs import config, train  # noqa: E402

from torchrl_lb import DiscountedReturnToGo  # noqa: E402
from torchrl_lb.envs.atari import END_OF_LIFE_KEY, make_atari_env  # noqa: E402
from torchrl_lb.transforms.frames import StoreNextFrameOnly  # noqa: E402


def bytes_per_transition() -> dict[str, int]:
    """Bytes of one stored transition, by key, as the trainer stores it (lb-DR buffer)."""
    env = make_atari_env("BreakoutNoFrameskip-v4")
    env.set_seed(0)
    rollout = env.rollout(64, break_when_any_done=False)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(64))
    rb.append_transform(StoreNextFrameOnly())
    DiscountedReturnToGo(0.99, terminated_key=("next", END_OF_LIFE_KEY)).attach(rb)
    rb.extend(rollout)
    stored = rb.storage[:]
    return {str(key): stored.get(key)[0].numel() * stored.get(key).element_size() for key in stored.keys(True, True)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--frames", type=int, default=1600)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    sizes = bytes_per_transition()
    total = sum(sizes.values())
    print(f"bytes per stored transition: {total} ({', '.join(f'{k}: {v}' for k, v in sorted(sizes.items()))})")
    print(
        f"1M transitions: {total * 1e6 / 2**30:.1f} GiB (a plain buffer storing both stacks: "
        f"{(total + 4 * 84 * 84 - 84 * 84) * 1e6 / 2**30:.1f} GiB)"
    )
    common = [
        "experiment=atari_sac_cpu",
        "env=atari_breakout",
        "collector=single",
        "collector.num_envs=2",
        f"total_frames={args.frames}",
        f"eval.every_frames={10 * args.frames}",
        "checkpoint.every_frames=0",
        "progress_bar=false",
        "algo.init_random_frames=320",
        "env.clip_rewards=false",
        "eval.episodes=1",
        "eval.max_steps=100",
        *args.overrides,
    ]
    rates: dict[str, list[float]] = {"none": [], "lb_dr": []}
    for rep in range(args.repeats):
        for method in ["none", "lb_dr"] if rep % 2 == 0 else ["lb_dr", "none"]:
            torch.manual_seed(rep)
            with tempfile.TemporaryDirectory() as run_dir:
                metrics = train(config(*common, f"method={method}", f"seed={rep}"), run_dir=run_dir)
            rates[method].append(metrics["perf/frames_per_s"])
            print(f"repeat {rep} {method}: {metrics['perf/frames_per_s']:.1f} frames/s", flush=True)
    ratio = statistics.median(b / a for a, b in zip(rates["none"], rates["lb_dr"]))
    print("| method | frames/s (median) | ratio lb_dr / none (median of pairs) |")
    print("|---|---|---|")
    print(f"| none | {statistics.median(rates['none']):.1f} | |")
    print(f"| lb_dr | {statistics.median(rates['lb_dr']):.1f} | **{ratio:.3f}** |")


if __name__ == "__main__":
    main()
