"""Interval estimates that hold up with a handful of seeds (Agarwal et al., 2021, "Deep RL at the Edge of the
Statistical Precipice"): the interquartile mean, stratified-bootstrap confidence intervals and the probability
of improvement, as the ``rliable`` library defines them.

``rliable`` itself is not a dependency: its ``arch`` dependency fails to import next to the pandas this stack
resolves to. These are the same estimators in a few lines of NumPy, tested against hand computations.

Scores are given per task, as ``{task: 1-D array of per-run scores}``; runs of one task are exchangeable, tasks
are not (hence the stratification: each bootstrap sample redraws runs within every task).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

__all__ = [
    "iqm",
    "iqm_curve",
    "improvement_interval",
    "interval",
    "mean_std",
    "probability_of_improvement",
    "stratified_bootstrap",
]

Scores = Mapping[str, np.ndarray]


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean: the mean of the runs left after dropping ``floor(n / 4)`` of the lowest and as many
    of the highest (``scipy.stats.trim_mean(scores, 0.25, axis=None)``, rliable's ``aggregate_iqm``)."""
    values = np.asarray(scores, dtype=np.float64).reshape(-1, 1)
    if values.size == 0:
        raise ValueError("iqm of no scores.")
    return float(_iqm_over_runs(values)[0])


def _iqm_over_runs(values: np.ndarray) -> np.ndarray:
    """:func:`iqm` over the second-to-last axis (runs) of ``[..., runs, steps]``."""
    ordered = np.sort(values, axis=-2)
    cut = int(0.25 * values.shape[-2])
    return ordered[..., cut : values.shape[-2] - cut, :].mean(axis=-2)


def iqm_curve(
    curves: np.ndarray, *, confidence: float = 0.95, reps: int = 2000, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The IQM across runs at every step of ``curves`` (``[runs, steps]``, one task) and its percentile bootstrap
    interval: each of ``reps`` resamples redraws the runs with replacement, whole curves at a time (one task, so
    the stratified bootstrap of :func:`interval` at each step). Returns ``(iqm, low, high)``, each ``[steps]``."""
    values = np.asarray(curves, dtype=np.float64)
    if values.ndim != 2 or values.shape[0] == 0:
        raise ValueError(f"iqm_curve needs [runs, steps] curves of at least one run, got shape {values.shape}.")
    runs = values.shape[0]
    draws = np.random.default_rng(seed).integers(0, runs, (reps, runs))
    samples = _iqm_over_runs(values[draws])  # [reps, steps]
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(samples, [tail, 1.0 - tail], axis=0)
    return _iqm_over_runs(values), low, high


def mean_std(scores: np.ndarray) -> tuple[float, float]:
    """Mean and sample standard deviation (``ddof=1``; NaN for a single run)."""
    values = np.asarray(scores, dtype=np.float64).reshape(-1)
    return float(values.mean()), float(values.std(ddof=1)) if values.size > 1 else float("nan")


def stratified_bootstrap(
    scores: Scores, statistic: Callable[[Scores], float], *, reps: int = 2000, seed: int = 0
) -> np.ndarray:
    """``statistic`` of ``reps`` resamples of ``scores``, each task's runs drawn with replacement within it."""
    rng = np.random.default_rng(seed)
    out = np.empty(reps)
    arrays = {task: np.asarray(values, dtype=np.float64).reshape(-1) for task, values in scores.items()}
    for rep in range(reps):  # a loop over bootstrap repetitions (a report, not a hot path)
        out[rep] = statistic(
            {task: values[rng.integers(0, values.size, values.size)] for task, values in arrays.items()}
        )
    return out


def interval(
    scores: Scores, statistic: Callable[[Scores], float], *, confidence: float = 0.95, reps: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """The point estimate and the percentile stratified-bootstrap confidence interval of ``statistic``."""
    samples = stratified_bootstrap(scores, statistic, reps=reps, seed=seed)
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(samples, [tail, 1.0 - tail])
    return float(statistic(scores)), float(low), float(high)


def probability_of_improvement(x: Scores, y: Scores) -> float:
    """``P(X > Y) + P(X = Y) / 2`` for a run ``X`` of ``x`` and a run ``Y`` of ``y`` of the same task, averaged
    over tasks (the Mann-Whitney U statistic over ``n m``, rliable's ``probability_of_improvement``)."""
    if set(x) != set(y):
        raise ValueError(f"probability_of_improvement needs the same tasks, got {sorted(x)} and {sorted(y)}.")
    per_task = []
    for task in x:
        a = np.asarray(x[task], dtype=np.float64).reshape(-1, 1)
        b = np.asarray(y[task], dtype=np.float64).reshape(1, -1)
        per_task.append(float(((a > b) + 0.5 * (a == b)).mean()))
    return float(np.mean(per_task))


def improvement_interval(
    x: Scores, y: Scores, *, confidence: float = 0.95, reps: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """:func:`probability_of_improvement` of ``x`` over ``y`` with its stratified-bootstrap interval (runs of
    ``x`` and of ``y`` redrawn independently within each task)."""
    joint = {("x", task): values for task, values in x.items()} | {("y", task): values for task, values in y.items()}

    def statistic(sample: Scores) -> float:
        return probability_of_improvement(
            {t: v for (side, t), v in sample.items() if side == "x"},
            {t: v for (side, t), v in sample.items() if side == "y"},
        )

    return interval(joint, statistic, confidence=confidence, reps=reps, seed=seed)
