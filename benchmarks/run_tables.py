"""The per-run tables of docs/results.md, from the runs' logged scalars: the eval metric at chosen frames and its
mean over all evaluations, a diagnostic's mean over frame windows, and the learned value at chosen frames.

The report (``torchrl-lb-report``) pools runs by method; these tables show each run, so that one seed's take-off or
one diagnostic's drift can be read beside the others. Every number comes from the CSVs as logged (a step logged
twice by a resumed run: the last value wins), from full run directories or from the report's ``--export-runs``
copies (which keep each diagnostic as its mean over each interval between evaluations, so their window means
are means of those interval means).

    python benchmarks/run_tables.py docs/results/pioneer_push_cpu/runs/PioneerPush_her_seed1 \\
        multirun/i15_pioneer/PioneerPush_lb_gd_seed2 --frames 100000,200000,300000,400000,500000,600000
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def read_scalar(run_dir: Path, name: str) -> dict[int, float]:
    """``logs/scalars/<name>.csv`` of ``run_dir`` as {step: value}; empty if the run did not log it."""
    path = Path(run_dir) / "logs" / "scalars" / f"{name}.csv"
    if not path.exists():
        return {}
    with path.open() as rows:
        return {int(step): float(value) for step, value in csv.reader(rows)}


def at_or_before(series: dict[int, float], frame: int) -> float | None:
    """The last value logged at or before ``frame`` (None if none was, or the run stopped before ``frame``)."""
    earlier = [step for step in series if step <= frame]
    if not earlier or max(series) < frame:
        return None
    return series[max(earlier)]


def window_mean(series: dict[int, float], start: int, end: int) -> float | None:
    """Mean of the values logged in ``(start, end]``; None if there are none."""
    values = [value for step, value in series.items() if start < step <= end]
    return sum(values) / len(values) if values else None


def _cell(value: float | None, fmt: str) -> str:
    return "" if value is None else format(value, fmt)


def tables(
    run_dirs: list[Path],
    frames: list[int],
    *,
    metric: str,
    diagnostics: list[str],
    window: int,
    values: tuple[str, ...] = (),
) -> str:
    """The markdown tables, one row per run (named by its directory): the metric at ``frames``, each diagnostic
    (a share, in %) and each of ``values`` (as logged, e.g. ``train/return``) as window means, the learned value."""
    head = lambda first, cols: f"| {first} | " + " | ".join(cols) + " |\n|" + "---|" * (len(cols) + 1) + "\n"
    names = [f"{k // 1000}k" for k in frames]
    out = head(metric, names + ["mean over all evals"])
    for run in run_dirs:
        series = read_scalar(run, metric)
        mean = sum(series.values()) / len(series) if series else None
        out += (
            f"| {run.name} | "
            + " | ".join(_cell(at_or_before(series, k), ".2f") for k in frames)
            + f" | {_cell(mean, '.3f')} ({len(series)}) |\n"
        )
    last = max(frames)
    edges = list(range(0, last + 1, window))
    for name in diagnostics:
        out += "\n" + head(
            f"{name}, mean per {window // 1000}k frames (%)",
            [f"{a // 1000}-{b // 1000}k" for a, b in zip(edges, edges[1:])],
        )
        for run in run_dirs:
            series = read_scalar(run, name)
            if series:
                cells = (window_mean(series, a, b) for a, b in zip(edges, edges[1:]))
                out += (
                    f"| {run.name} | " + " | ".join(_cell(c if c is None else 100 * c, ".2f") for c in cells) + " |\n"
                )
    for name in values:
        out += "\n" + head(
            f"{name}, mean per {window // 1000}k frames",
            [f"{a // 1000}-{b // 1000}k" for a, b in zip(edges, edges[1:])],
        )
        for run in run_dirs:
            series = read_scalar(run, name)
            if series:
                out += (
                    f"| {run.name} | "
                    + " | ".join(_cell(window_mean(series, a, b), ".2f") for a, b in zip(edges, edges[1:]))
                    + " |\n"
                )
    out += "\n" + head("learned value (train/q_value)", names)
    for run in run_dirs:
        series = read_scalar(run, "train/q_value")
        out += f"| {run.name} | " + " | ".join(_cell(at_or_before(series, k), ".1f") for k in frames) + " |\n"
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dirs", type=Path, nargs="+")
    parser.add_argument(
        "--frames",
        default="100000,200000,300000,400000,500000,600000",
        help="comma-separated frames for the eval and learned-value columns",
    )
    parser.add_argument("--metric", default="eval/success_rate")
    parser.add_argument(
        "--diagnostics", default="lower_bound/frac_goal_bound_higher,lower_bound/frac_return_bound_higher"
    )
    parser.add_argument("--window", type=int, default=100000, help="frames per diagnostic window")
    parser.add_argument(
        "--values",
        default="",
        help="comma-separated series shown as logged (not as %%), as window "
        "means: e.g. train/return,lower_bound/mean_bound",
    )
    args = parser.parse_args(argv)
    frames = [int(k) for k in args.frames.split(",")]
    print(
        tables(
            args.run_dirs,
            frames,
            metric=args.metric,
            diagnostics=args.diagnostics.split(","),
            window=args.window,
            values=tuple(v for v in args.values.split(",") if v),
        ),
        end="",
    )


if __name__ == "__main__":
    main()
