"""Does a config repeat itself? Runs ``sota-implementations/train.py`` twice with the same overrides and names
every logged series (wall-clock rates aside) whose values differ, with the first frames where they do. With
``--trees A B`` it runs once in each of two source trees (checkouts of two commits) instead: does a change
leave a config's logs as they were?

    python benchmarks/repeat_check.py experiment=fetch_ddpg_cpu env=fetch_push method=td_lambda
    python benchmarks/repeat_check.py experiment=fetch_ddpg_cpu env=fetch_push method=td_lambda \\
        collector=single collector.num_envs=2
    python benchmarks/repeat_check.py --trees ../old-checkout . experiment=pioneer_td3_cpu env=pioneer_push \\
        method=lb_dr_gd

The overrides come after a short default budget (``SHORT``), so any of its keys can be overridden. Exit status 1
when the two runs differ.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import record_runs  # (benchmarks/, the script's own directory)

ROOT = Path(__file__).resolve().parents[1]

#: 1.5k frames: collect, store, update (3 per batch) and evaluate a few times, with two checkpoints.
SHORT = [
    "total_frames=1500",
    "algo.frames_per_batch=100",
    "algo.init_random_frames=200",
    "algo.updates_per_batch=3",
    "algo.batch_size=32",
    "eval.every_frames=500",
    "eval.episodes=1",
    "eval.max_steps=50",
    "checkpoint.every_frames=500",
    "progress_bar=false",
    "num_threads=1",
]


def logged_series(run_dir: Path) -> dict[str, dict[int, str]]:
    """Every CSV series a run logged but ``perf/`` (``record_runs.logged_series``), as ``{name: {step: value as
    written}}``."""
    return {
        name[: -len(".csv")]: dict((int(step), value) for step, value in (line.split(",") for line in text.split()))
        for name, text in record_runs.logged_series(run_dir).items()
    }


def differences(first: dict[str, dict[int, str]], second: dict[str, dict[int, str]]) -> dict[str, list[int]]:
    """The series that differ (or exist in one run only), with the first steps where they do."""
    out = {}
    for name in sorted(set(first) | set(second)):
        a, b = first.get(name, {}), second.get(name, {})
        steps = sorted(step for step in set(a) | set(b) if a.get(step) != b.get(step))
        if steps:
            out[name] = steps[:5]
    return out


def main(args: list[str]) -> int:
    trees = [ROOT, ROOT]
    if args[:1] == ["--trees"]:
        trees, args = [Path(tree).resolve() for tree in args[1:3]], args[3:]
    with tempfile.TemporaryDirectory() as tmp:
        logs = []
        for k, tree in enumerate(trees):
            run_dir = Path(tmp) / str(k)
            env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tree), os.environ.get("PYTHONPATH", "")])}
            subprocess.run(
                [
                    sys.executable,
                    str(tree / "sota-implementations" / "train.py"),
                    *SHORT,
                    *args,
                    f"hydra.run.dir={run_dir}",
                ],
                check=True,
                cwd=tree,
                env=env,
                stdout=subprocess.DEVNULL,
            )
            logs.append(logged_series(run_dir))
    diff = differences(*logs)
    for name, steps in diff.items():
        print(f"differs: {name} (first at steps {steps})")
    print(f"{len(logs[0])} series compared; {'identical' if not diff else f'{len(diff)} differ'}")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
