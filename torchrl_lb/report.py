"""Learning curves, diagnostics and tables from the runs of one or more sweeps (the logs TorchRL's CSVLogger
writes).

    torchrl-lb-report multirun/<sweep dir> [more sweep dirs] [--metric eval/success_rate] [--threshold 475]
    python -m torchrl_lb.report ...   # the same

Each run directory holds ``config.yaml`` and ``logs/scalars/<name>.csv`` (``step,value`` rows). Runs are grouped
by task (``env.name``) and method; curves are the mean across seeds with a shaded +-1 std (never beyond the range
the seeds span), cut to the frames all
runs of a method reached. Written to the first sweep dir (or ``--out``): ``learning_curves`` (all runs) and
``learning_curves_by_task`` (a panel per task), ``learning_curves_iqm`` (the same panels as IQM across seeds
with 95% bootstrap bands), the per-kind fractions of a higher value target
(``bound_fraction_*``) and the learned value (``learned_value``) where logged, each as PNG and PDF (a diagnostic
logged per update is drawn as its mean over each evaluation interval, at the evaluation's frame: one batch's
share is too noisy to read); and
``summary.md``: per method the final value and frames to ``--threshold``; per task the frames each method
takes to reach the baseline's final performance as a ratio to the baseline's (``--baseline``: her, else none),
with notes on unequal seed counts and runs still in progress (and a plain statement instead when the baseline
did not learn); and per task interval estimates of the final values and of the mean over all evaluations (IQM and
probability of improvement over the baseline, with 95% stratified-bootstrap intervals; ``torchrl_lb.intervals``). Every std is ``ddof=1``.

``--export-runs DIR`` also writes each run's evaluation curves, and its diagnostics as those interval means, to
``DIR/<run name>/`` in the same layout (a ``config.yaml`` of task, algorithm, method and seed, and
``logs/scalars``): a few kB a run, small enough to commit, from which this tool rebuilds the same tables and
figures without the runs (``torchrl-lb-report DIR``).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from torchrl_lb._extras import require

from torchrl_lb.intervals import improvement_interval, interval, iqm, iqm_curve, mean_std

__all__ = [
    "Run",
    "load_runs",
    "load_diagnostics",
    "interval_means",
    "export_runs",
    "aligned",
    "mean_curve",
    "summary_table",
    "baseline_table",
    "interval_table",
    "plot_curves",
    "plot_panels",
    "plot_iqm_panels",
    "provenance_table",
    "main",
]


@dataclass
class Run:
    method: str
    seed: int
    steps: np.ndarray
    values: np.ndarray
    task: str = "task"


def _read_scalar(path: Path) -> tuple[np.ndarray, np.ndarray]:
    rows: dict[int, float] = {}
    for line in path.read_text().split():
        step, value = line.split(",")
        rows[int(step)] = float(value)  # a resumed run may log a step twice: the last value wins
    steps = np.array(sorted(rows), dtype=np.int64)
    return steps, np.array([rows[s] for s in steps])


def _run_dirs(sweep_dir: Path, metric: str) -> list[Path]:
    """The run directories below ``sweep_dir`` (a ``config.yaml`` beside ``logs/``, not Hydra's own copy) that
    have logged ``metric``."""
    return [
        path.parent
        for path in sorted(Path(sweep_dir).rglob("config.yaml"))
        if path.parent.name != ".hydra" and (path.parent / "logs" / "scalars" / f"{metric}.csv").exists()
    ]


def _run(run_dir: Path, steps: np.ndarray, values: np.ndarray) -> Run:
    """A series of ``run_dir``, labelled with its config's method, seed and task."""
    omegaconf = require("omegaconf", "report")
    config = omegaconf.OmegaConf.load(run_dir / "config.yaml")
    task = omegaconf.OmegaConf.select(config, "env.name", default="task")
    return Run(config.method.name, int(config.seed), steps, values, task)


def load_runs(sweep_dir: Path, metric: str = "eval/return") -> list[Run]:
    """Every run below ``sweep_dir`` that has logged ``metric``."""
    return [
        _run(run_dir, *_read_scalar(run_dir / "logs" / "scalars" / f"{metric}.csv"))
        for run_dir in _run_dirs(sweep_dir, metric)
    ]


def interval_means(steps: np.ndarray, values: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mean of ``values`` over each interval ``(ends[k - 1], ends[k]]`` (the first from the start), at
    ``ends[k]``. Intervals with no sample are left out, and so are samples after the last end. A series logged
    only at ``ends`` comes back as it is."""
    ends = np.asarray(ends, dtype=np.int64)
    which = np.searchsorted(ends, steps, side="left")  # steps[i] lies in (ends[which - 1], ends[which]]
    inside = which < ends.size
    counts = np.bincount(which[inside], minlength=ends.size)
    sums = np.bincount(which[inside], weights=np.asarray(values, dtype=np.float64)[inside], minlength=ends.size)
    filled = counts > 0
    return ends[filled], sums[filled] / counts[filled]


def _diagnostic_at_evaluations(scalars: Path, diagnostic: str, metric: str) -> tuple[np.ndarray, np.ndarray]:
    steps, values = _read_scalar(scalars / f"{diagnostic}.csv")
    return interval_means(steps, values, _read_scalar(scalars / f"{metric}.csv")[0])


def load_diagnostics(sweep_dir: Path, diagnostic: str, metric: str = "eval/return") -> list[Run]:
    """Every run below ``sweep_dir`` that has logged both ``metric`` and ``diagnostic``, with the diagnostic as
    its mean over each interval between two evaluations of ``metric`` (:func:`interval_means`): what the
    diagnostic figures draw, and what ``export_runs`` keeps, so the two agree."""
    return [
        _run(run_dir, *_diagnostic_at_evaluations(run_dir / "logs" / "scalars", diagnostic, metric))
        for run_dir in _run_dirs(sweep_dir, metric)
        if (run_dir / "logs" / "scalars" / f"{diagnostic}.csv").exists()
    ]


def provenance_table(run_dirs: list[Path]) -> str:
    """Markdown: each run's ``provenance.json`` (commit, uncommitted training code, start, stop, resumes, config
    hash, torch and torchrl versions, CPU), and a flag when runs were made at commits whose training code differs
    (or git cannot tell)."""
    from torchrl_lb.provenance import FILE, training_code_differs

    lines = [
        "Provenance (`provenance.json` of each run):",
        "",
        "| run | commit | uncommitted training code | started | stopped | resumes | config | torch, torchrl | CPU |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    commits: dict[str, list[str]] = {}
    missing = []
    for run_dir in run_dirs:
        path = run_dir / FILE
        if not path.exists():
            missing.append(run_dir.name)
            continue
        record = json.loads(path.read_text())
        commit = record.get("commit") or "unknown"
        commits.setdefault(commit, []).append(run_dir.name)
        for resume in record.get("resumes", []):
            commits.setdefault(resume.get("commit") or "unknown", []).append(f"{run_dir.name} (resumed)")
        versions = record.get("versions", {})
        lines.append(
            f"| {run_dir.name} | {commit[:7]} | {record.get('dirty')} | {record.get('started')} | "
            f"{record.get('stopped') or 'not stopped (running, or failed)'} | {len(record.get('resumes', []))} | "
            f"{str(record.get('config_hash'))[:8]} | {versions.get('torch')}, {versions.get('torchrl')} | "
            f"{(record.get('cpu') or {}).get('model')} |"
        )
    if missing:
        if len(missing) == len(run_dirs):  # no row: no table
            lines = lines[:1]
        lines += ["", f"No provenance file (made before runs recorded one): {', '.join(missing)}."]
    known = sorted(c for c in commits if c != "unknown")
    differing = [c for c in known[1:] if training_code_differs(known[0], c) is not False]
    if differing or "unknown" in commits:
        lines += [
            "",
            f"**Flag: these runs were not all made with the same training code** (commits {', '.join(known)}"
            f"{'; some unknown' if 'unknown' in commits else ''}; the training code of "
            f"{', '.join(c[:7] for c in differing) or 'some'} differs from {known[0][:7] if known else '?'}, "
            "or git cannot tell).",
        ]
    return "\n".join(lines)


def export_runs(sweep_dir: Path, out: Path, metric: str = "eval/return") -> list[Path]:
    """Copies each run below ``sweep_dir`` that has logged ``metric`` to ``out/<run name>``: its config's task,
    algorithm, method and seed, every ``eval/`` scalar whole, and the diagnostics of ``DIAGNOSTIC_FIGURES`` as
    their means over the intervals between evaluations of ``metric`` (:func:`load_diagnostics`). ``load_runs(out)``
    and ``load_diagnostics(out)`` read them back as they read the runs."""
    omegaconf = require("omegaconf", "report")
    if Path(out).resolve().is_relative_to(Path(sweep_dir).resolve()):
        raise ValueError(f"export to {out}, below the sweep {sweep_dir}: its runs would be read again as new runs")
    written = []
    select = omegaconf.OmegaConf.select
    for run in _run_dirs(sweep_dir, metric):
        scalars = run / "logs" / "scalars"
        config = omegaconf.OmegaConf.load(run / "config.yaml")
        dest = Path(out) / run.name
        (dest / "logs" / "scalars").mkdir(parents=True, exist_ok=True)
        kept = {
            "env": {"name": select(config, "env.name", default="task")},
            "algo": {"name": select(config, "algo.name", default="unknown")},
            "method": {"name": config.method.name},
            "seed": int(config.seed),
        }
        omegaconf.OmegaConf.save(omegaconf.OmegaConf.create(kept), dest / "config.yaml")
        if (run / "provenance.json").exists():
            shutil.copyfile(run / "provenance.json", dest / "provenance.json")
        names = [p.relative_to(scalars).with_suffix("").as_posix() for p in sorted(scalars.glob("eval/*.csv"))]
        for name in names + [m for m in DIAGNOSTIC_FIGURES.values() if (scalars / f"{m}.csv").exists()]:
            if name.startswith("eval/"):
                steps, values = _read_scalar(scalars / f"{name}.csv")
            else:
                steps, values = _diagnostic_at_evaluations(scalars, name, metric)
            target = dest / "logs" / "scalars" / f"{name}.csv"
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text("".join(f"{s},{v!r}\n" for s, v in zip(steps.tolist(), values.tolist())))
        written.append(dest)
    return written


def aligned(runs: list[Run]) -> tuple[np.ndarray, np.ndarray]:
    """The steps all runs reached (runs still in progress are cut there) and each run's values there."""
    common = sorted(set.intersection(*(set(run.steps.tolist()) for run in runs)))
    steps = np.array(common, dtype=np.int64)
    return steps, np.stack([run.values[np.searchsorted(run.steps, steps)] for run in runs])


def mean_curve(runs: list[Run]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and sample std (``ddof=1``; 0 for a single run) across runs at the steps all of them reached."""
    steps, values = aligned(runs)
    std = values.std(0, ddof=1) if len(runs) > 1 else np.zeros(values.shape[1])
    return steps, values.mean(0), std


def _mean_pm_std(mean: float, std: float, runs: int) -> str:
    """``"mean +- std"`` for a table; one run has no sample std (``ddof=1``), so it says so instead of 0."""
    return f"{mean:.2f} +- {std:.2f}" if runs > 1 else f"{mean:.2f} +- n/a (1 seed)"


def _group(runs: list[Run], attribute: str) -> dict[str, list[Run]]:
    """Runs by ``attribute`` (``"method"`` or ``"task"``), sorted by its value."""
    groups: dict[str, list[Run]] = {}
    for run in runs:
        groups.setdefault(getattr(run, attribute), []).append(run)
    return dict(sorted(groups.items()))


def _by_method(runs: list[Run]) -> dict[str, list[Run]]:
    return _group(runs, "method")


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
        final = _mean_pm_std(mean[-1], std[-1], len(group))
        lines.append(f"| {method} | {len(group)} | {int(steps[-1])} | {final} | {reach} | {median} |")
    return "\n".join(lines)


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend (matplotlib is the ``report`` extra)."""
    require("matplotlib", "report").use("Agg")
    return require("matplotlib.pyplot", "report")


def std_band(runs: list[Run]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(steps, mean, low, high)``: the mean across runs and its +-1 std band (``ddof=1``), the band cut to the
    range the runs span at each step, so that it never shows a value no run reached (below 0 or above 500 on
    CartPole, say, where a band of two seeds' std would)."""
    steps, values = aligned(runs)
    mean = values.mean(0)
    std = values.std(0, ddof=1) if len(runs) > 1 else np.zeros(values.shape[1])
    return steps, mean, np.maximum(mean - std, values.min(0)), np.minimum(mean + std, values.max(0))


def plot_curves(runs: list[Run], metric: str, out: Path, title: str = "") -> None:
    """Mean per method against frames, with its +-1 std band cut to the runs' range (:func:`std_band`), saved
    as PNG and PDF."""
    plt = _pyplot()

    fig, ax = plt.subplots(figsize=(6, 4))
    for method, group in sorted(_by_method(runs).items()):
        steps, mean, low, high = std_band(group)
        ax.plot(steps, mean, label=f"{method} ({len(group)} seeds)")
        ax.fill_between(steps, low, high, alpha=0.25)
    ax.set_xlabel("frames")
    ax.set_ylabel(metric)
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    for suffix in (".png", ".pdf"):
        fig.savefig(out.with_suffix(suffix))
    plt.close(fig)


def _by_task(runs: list[Run]) -> dict[str, list[Run]]:
    return _group(runs, "task")


def _first_reach(steps: np.ndarray, values: np.ndarray, target: float) -> float:
    hits = np.flatnonzero(values >= target)
    return float(steps[hits[0]]) if hits.size else math.inf


def baseline_table(runs: list[Run], baseline: str) -> str:
    """Markdown, one table per task: each method's final mean +- std, the frames its mean curve takes to reach
    the baseline's final mean, and that as a ratio to the frames the baseline itself took (below 1: faster).
    Unequal seed counts and runs still in progress (curves cut to the frames all runs reached) are said."""
    sections = []
    for task, task_runs in _by_task(runs).items():
        methods = _by_method(task_runs)
        lines = [f"### {task}", ""]
        if baseline not in methods:
            lines.append(f"(no {baseline!r} runs: no baseline to compare with)")
            sections.append("\n".join(lines))
            continue
        base_steps, base_mean, _ = mean_curve(methods[baseline])
        target = float(base_mean[-1])
        base_frames = _first_reach(base_steps, base_mean, target)
        if base_frames == float(base_steps[0]):
            # Reached at its first evaluation: the baseline ended no better than it started (e.g. it never left
            # the task's minimum), so "frames to the baseline's final value" measures nothing.
            lines.append(
                f"{baseline}'s mean curve ends at {target:.2f}, no better than at its first evaluation "
                f"({float(base_mean[0]):.2f} at {int(base_steps[0])} frames): the baseline did not learn, so frames "
                f"to its final value are no measure of speed. Final values, as mean +- std (ddof=1):"
            )
            lines += ["", "| method | seeds | frames | final (mean +- std) |", "|---|---|---|---|"]
            for method, group in sorted(methods.items()):
                steps, mean, std = mean_curve(group)
                final = _mean_pm_std(mean[-1], std[-1], len(group))
                lines.append(f"| {method} | {len(group)} | {int(steps[-1])} | {final} |")
            sections.append("\n".join(lines))
            continue
        lines += [
            f"| method | seeds | frames | final (mean +- std) | frames to {baseline}'s final ({target:.2f}) | "
            f"ratio to {baseline} |",
            "|---|---|---|---|---|---|",
        ]
        notes = []
        for method, group in sorted(methods.items()):
            steps, mean, std = mean_curve(group)
            frames = _first_reach(steps, mean, target)
            reached = f"{frames:.0f}" if math.isfinite(frames) else "not reached"
            ratio = f"{frames / base_frames:.2f}" if math.isfinite(frames) else "n/a"
            final = _mean_pm_std(mean[-1], std[-1], len(group))
            lines.append(f"| {method} | {len(group)} | {int(steps[-1])} | {final} | {reached} | {ratio} |")
            longest = max(int(run.steps[-1]) for run in group)
            behind = [run for run in group if int(run.steps[-1]) < longest]
            if behind:
                notes.append(
                    f"{method}: {len(behind)} of {len(group)} runs still in progress or stopped early; "
                    f"its curve is cut at {int(steps[-1])} frames, where all its runs are."
                )
        counts = {method: len(group) for method, group in methods.items()}
        if len(set(counts.values())) > 1:
            notes.append("unequal numbers of seeds: " + ", ".join(f"{m} {n}" for m, n in sorted(counts.items())))
        lines += [""] + [f"- {note}" for note in notes]
        sections.append("\n".join(lines).rstrip())
    return "\n\n".join(sections)


def interval_table(runs: list[Run], baseline: str, *, reps: int = 2000) -> str:
    """Markdown, one table per task and score: each run's final value, and its mean over all evaluations (the
    area under its learning curve, a sample-efficiency score). Per method: mean +- std (``ddof=1``), the
    interquartile mean with its 95% stratified-bootstrap interval, and the probability that a run of the method
    beats a run of the baseline (``P(X > Y) + P(X = Y) / 2``) with its interval. Seeds are not paired: runs are
    compared as exchangeable draws, as rliable does."""
    sections = []
    for task, task_runs in _by_task(runs).items():
        curves = {method: aligned(group)[1] for method, group in _by_method(task_runs).items()}
        for score, of in (("final value", lambda v: v[:, -1]), ("mean over all evaluations", lambda v: v.mean(1))):
            scores = {method: of(values) for method, values in curves.items()}
            lines = [
                f"### {task}: {score}, interval estimates",
                "",
                f"| method | seeds | {score} (mean +- std) | IQM [95% CI] | P(improvement over {baseline}) [95% CI] |",
                "|---|---|---|---|---|",
            ]
            for method, values in sorted(scores.items()):
                mean, std = mean_std(values)
                point, low, high = interval({task: values}, lambda sample: iqm(sample[task]), reps=reps)
                improvement = "n/a"
                if baseline in scores and method != baseline:
                    p, p_low, p_high = improvement_interval({task: values}, {task: scores[baseline]}, reps=reps)
                    improvement = f"{p:.2f} [{p_low:.2f}, {p_high:.2f}]"
                lines.append(
                    f"| {method} | {len(values)} | {_mean_pm_std(mean, std, len(values))} "
                    f"| {point:.2f} [{low:.2f}, {high:.2f}] "
                    f"| {improvement} |"
                )
            sections.append("\n".join(lines))
    return "\n\n".join(sections)


def _panels(runs: list[Run], metric: str, out: Path, band, title: str) -> None:
    """One panel per task (titled ``title.format(task=...)``), one curve per method: ``band(runs of the method)``
    gives its ``(steps, middle, low, high)``; PNG and PDF."""
    plt = _pyplot()

    tasks = _by_task(runs)
    fig, axes = plt.subplots(1, len(tasks), figsize=(5 * len(tasks), 3.8), squeeze=False)
    for ax, (task, task_runs) in zip(axes[0], tasks.items()):
        for method, group in sorted(_by_method(task_runs).items()):
            steps, middle, low, high = band(group)
            ax.plot(steps, middle, label=f"{method} ({len(group)})")
            ax.fill_between(steps, low, high, alpha=0.25)
        ax.set_title(title.format(task=task))
        ax.set_xlabel("frames")
        ax.set_ylabel(metric)
        ax.legend(fontsize="small")
    fig.tight_layout()
    for suffix in (".png", ".pdf"):
        fig.savefig(out.with_suffix(suffix))
    plt.close(fig)


def plot_panels(runs: list[Run], metric: str, out: Path) -> None:
    """One panel per task, one curve (mean +- std across seeds) per method; PNG and PDF."""
    _panels(runs, metric, out, std_band, "{task}")


def plot_iqm_panels(runs: list[Run], metric: str, out: Path, *, reps: int = 2000) -> None:
    """One panel per task, one curve per method: the IQM across seeds at each evaluation, with its 95% bootstrap
    band (:func:`torchrl_lb.intervals.iqm_curve`; cut to the frames all the method's runs reached); PNG and PDF."""

    def band(group: list[Run]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        steps, values = aligned(group)
        return (steps, *iqm_curve(values, reps=reps))

    _panels(runs, metric, out, band, "{task}: IQM, 95% bootstrap CI")


#: Diagnostics drawn when logged: the fractions with a higher value target per bound kind, the learned value.
DIAGNOSTIC_FIGURES = {
    "bound_fraction_return": "lower_bound/frac_return_bound_higher",
    "bound_fraction_goal": "lower_bound/frac_goal_bound_higher",
    "bound_fraction_any": "lower_bound/frac_bound_higher",
    "learned_value": "train/q_value",
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_dir", type=Path, nargs="+", help="one or more sweep directories")
    parser.add_argument("--metric", default="eval/return", help="e.g. eval/success_rate on goal tasks")
    parser.add_argument("--threshold", type=float, default=None)
    parser.add_argument("--baseline", default=None, help="the method to compare with (default: her, else none)")
    parser.add_argument("--out", type=Path, default=None, help="where to write (default: the first sweep dir)")
    parser.add_argument(
        "--export-runs",
        type=Path,
        default=None,
        help="also copy each run's eval curves, and its diagnostics as means over each "
        "interval between evaluations, here, to commit",
    )
    args = parser.parse_args(argv)
    runs = [run for sweep in args.sweep_dir for run in load_runs(sweep, args.metric)]
    if not runs:
        raise SystemExit(f"No run under {', '.join(map(str, args.sweep_dir))} has logged {args.metric}.")
    out_dir = args.out or args.sweep_dir[0]
    out_dir.mkdir(parents=True, exist_ok=True)
    methods = {run.method for run in runs}
    baseline = args.baseline or ("her" if "her" in methods else "none")
    run_dirs = [run_dir for sweep in args.sweep_dir for run_dir in _run_dirs(sweep, args.metric)]
    table = "\n\n".join(
        [
            summary_table(runs, args.threshold),
            baseline_table(runs, baseline),
            interval_table(runs, baseline),
            provenance_table(run_dirs),
        ]
    )
    out = out_dir / "learning_curves"
    plot_curves(runs, args.metric, out, title=str(args.sweep_dir[0].resolve().name))
    plot_panels(runs, args.metric, out_dir / "learning_curves_by_task")
    plot_iqm_panels(runs, args.metric, out_dir / "learning_curves_iqm")
    figures = [out.with_suffix(".png")] + [
        (out_dir / name).with_suffix(".png") for name in ("learning_curves_by_task", "learning_curves_iqm")
    ]
    for name, metric in DIAGNOSTIC_FIGURES.items():
        logged = [run for sweep in args.sweep_dir for run in load_diagnostics(sweep, metric, args.metric)]
        if logged:
            plot_panels(logged, metric, out_dir / name)
            figures.append((out_dir / name).with_suffix(".png"))
    (out_dir / "summary.md").write_text(table + "\n")
    print(table)
    print(f"\nfigures: {', '.join(map(str, figures))}; table: {out_dir / 'summary.md'}")
    if args.export_runs is not None:
        exported = [path for sweep in args.sweep_dir for path in export_runs(sweep, args.export_runs, args.metric)]
        print(f"runs exported: {len(exported)} to {args.export_runs}")


if __name__ == "__main__":
    main()
