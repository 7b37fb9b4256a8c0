"""Does a config repeat itself? Runs ``sota-implementations/train.py`` twice with the same overrides and names
every logged series (wall-clock rates aside) whose values differ, with the first frames where they do.

    python benchmarks/repeat_check.py experiment=fetch_ddpg_cpu env=fetch_push method=td_lambda
    python benchmarks/repeat_check.py experiment=fetch_ddpg_cpu env=fetch_push method=td_lambda \\
        collector=single collector.num_envs=2

The overrides come after a short default budget (``SHORT``), so any of its keys can be overridden. Exit status 1
when the two runs differ.
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: 1.5k frames: collect, store, update (3 per batch) and evaluate a few times, with two checkpoints.
SHORT = ["total_frames=1500", "algo.frames_per_batch=100", "algo.init_random_frames=200", "algo.updates_per_batch=3",
         "algo.batch_size=32", "eval.every_frames=500", "eval.episodes=1", "eval.max_steps=50",
         "checkpoint.every_frames=500", "progress_bar=false", "num_threads=1"]


def logged_series(run_dir: Path) -> dict[str, dict[int, str]]:
    """Every CSV series a run logged but ``perf/``, as ``{name: {step: value as written}}``."""
    scalars = run_dir / "logs" / "scalars"
    return {str(path.relative_to(scalars))[:-len(".csv")]:
            dict((int(step), value) for step, value in (line.split(",") for line in path.read_text().split()))
            for path in sorted(scalars.rglob("*.csv")) if not str(path.relative_to(scalars)).startswith("perf")}


def differences(first: dict[str, dict[int, str]], second: dict[str, dict[int, str]]) -> dict[str, list[int]]:
    """The series that differ (or exist in one run only), with the first steps where they do."""
    out = {}
    for name in sorted(set(first) | set(second)):
        a, b = first.get(name, {}), second.get(name, {})
        steps = sorted(step for step in set(a) | set(b) if a.get(step) != b.get(step))
        if steps:
            out[name] = steps[:5]
    return out


def main(overrides: list[str]) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        logs = []
        for k in range(2):
            run_dir = Path(tmp) / str(k)
            subprocess.run([sys.executable, str(ROOT / "sota-implementations" / "train.py"), *SHORT, *overrides,
                            f"hydra.run.dir={run_dir}"], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
            logs.append(logged_series(run_dir))
    diff = differences(*logs)
    for name, steps in diff.items():
        print(f"differs: {name} (first at steps {steps})")
    print(f"{len(logs[0])} series compared; {'identical' if not diff else f'{len(diff)} differ'}")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
