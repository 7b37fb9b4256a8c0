"""Learning curves and a summary table from the runs of a sweep (the logs TorchRL's CSVLogger writes).

    python -m torchrl_lb.report multirun/<sweep dir> --threshold 475

Each run directory holds ``config.yaml`` and ``logs/scalars/<name>.csv`` (``step,value`` rows). Runs are
grouped by method; the plot shows the mean across seeds with a shaded +-1 std, and the table gives, per
method, the final value and the frames at which the mean curve first reaches the threshold.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

__all__ = ["Run", "load_runs", "mean_curve", "summary_table", "plot_curves", "main"]


@dataclass
class Run:
    method: str
    seed: int
    steps: np.ndarray
    values: np.ndarray


def _read_scalar(path: Path) -> tuple[np.ndarray, np.ndarray]:
    rows: dict[int, float] = {}
    for line in path.read_text().split():
        step, value = line.split(",")
        rows[int(step)] = float(value)  # a resumed run may log a step twice: the last value wins
    steps = np.array(sorted(rows), dtype=np.int64)
    return steps, np.array([rows[s] for s in steps])


def load_runs(sweep_dir: Path, metric: str = "eval/return") -> list[Run]:
    """Every run below ``sweep_dir`` that has logged ``metric``."""
    runs = []
    for config_path in sorted(Path(sweep_dir).rglob("config.yaml")):
        scalar = config_path.parent / "logs" / "scalars" / f"{metric}.csv"
        if config_path.parent.name == ".hydra" or not scalar.exists():
            continue
        config = OmegaConf.load(config_path)
        steps, values = _read_scalar(scalar)
        runs.append(Run(config.method.name, int(config.seed), steps, values))
    return runs


def mean_curve(runs: list[Run]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and std across runs at the steps all of them reached (runs still in progress are cut there)."""
    common = sorted(set.intersection(*(set(run.steps.tolist()) for run in runs)))
    steps = np.array(common, dtype=np.int64)
    values = np.stack([run.values[np.searchsorted(run.steps, steps)] for run in runs])
    return steps, values.mean(0), values.std(0)


def _by_method(runs: list[Run]) -> dict[str, list[Run]]:
    methods: dict[str, list[Run]] = {}
    for run in runs:
        methods.setdefault(run.method, []).append(run)
    return methods


def frames_to_threshold(run: Run, threshold: float) -> float:
    """The first logged step where the run reaches ``threshold`` (``inf`` if it never does)."""
    hits = np.flatnonzero(run.values >= threshold)
    return float(run.steps[hits[0]]) if hits.size else math.inf


def summary_table(runs: list[Run], threshold: float | None) -> str:
    """Markdown: per method, the seeds, the final mean +- std, the first frames where the mean curve
    reaches ``threshold``, and the median over seeds of each seed's frames to reach it."""
    lines = [
        "| method | seeds | frames | final (mean +- std) | mean curve reaches threshold at | "
        "median frames to threshold (per seed) |",
        "|---|---|---|---|---|---|",
    ]
    for method, group in sorted(_by_method(runs).items()):
        steps, mean, std = mean_curve(group)
        reach = median = "n/a"
        if threshold is not None:
            hits = np.flatnonzero(mean >= threshold)
            reach = f"{int(steps[hits[0]])}" if hits.size else "not reached"
            per_seed = [frames_to_threshold(run, threshold) for run in group]
            reached = sum(math.isfinite(f) for f in per_seed)
            middle = float(np.median(per_seed))
            median = f"{middle:.0f}" if math.isfinite(middle) else "not reached"
            median += f" ({reached}/{len(group)} seeds reach it)"
        lines.append(
            f"| {method} | {len(group)} | {int(steps[-1])} | {mean[-1]:.2f} +- {std[-1]:.2f} | {reach} | {median} |"
        )
    return "\n".join(lines)


def plot_curves(runs: list[Run], metric: str, out: Path, title: str = "") -> None:
    """Mean +- std per method against frames, saved as PNG and PDF."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for method, group in sorted(_by_method(runs).items()):
        steps, mean, std = mean_curve(group)
        ax.plot(steps, mean, label=f"{method} ({len(group)} seeds)")
        ax.fill_between(steps, mean - std, mean + std, alpha=0.25)
    ax.set_xlabel("frames")
    ax.set_ylabel(metric)
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    for suffix in (".png", ".pdf"):
        fig.savefig(out.with_suffix(suffix))
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_dir", type=Path)
    parser.add_argument("--metric", default="eval/return")
    parser.add_argument("--threshold", type=float, default=None)
    args = parser.parse_args(argv)
    runs = load_runs(args.sweep_dir, args.metric)
    if not runs:
        raise SystemExit(f"No run under {args.sweep_dir} has logged {args.metric}.")
    table = summary_table(runs, args.threshold)
    out = args.sweep_dir / "learning_curves"
    plot_curves(runs, args.metric, out, title=str(args.sweep_dir.resolve().name))
    (args.sweep_dir / "summary.md").write_text(table + "\n")
    print(table)
    print(f"\nplot: {out.with_suffix('.png')}, table: {args.sweep_dir / 'summary.md'}")


if __name__ == "__main__":
    main()
