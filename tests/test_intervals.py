"""Interval estimates against hand computations (and the definitions rliable implements)."""

import math

import numpy as np
import pytest

from torchrl_lb.intervals import (
    improvement_interval,
    interval,
    iqm,
    iqm_curve,
    mean_std,
    probability_of_improvement,
    stratified_bootstrap,
)


def test_iqm_by_hand():
    assert iqm(np.array([1.0, 2.0, 3.0, 4.0])) == 2.5  # drops 1 and 4
    assert iqm(np.array([0.0, 10.0, 20.0, 30.0, 1000.0])) == 20.0  # floor(5/4) = 1 from each end
    assert iqm(np.array([5.0, 7.0, 9.0])) == 7.0  # floor(3/4) = 0: the plain mean
    assert iqm(np.array([[1.0, 100.0], [2.0, 3.0]])) == 2.5  # pooled over runs and tasks
    with pytest.raises(ValueError):
        iqm(np.array([]))


def test_mean_std_uses_ddof_1():
    mean, std = mean_std(np.array([1.0, 3.0]))
    assert mean == 2.0 and std == pytest.approx(math.sqrt(2.0))  # ddof=0 would give 1.0
    assert math.isnan(mean_std(np.array([4.0]))[1])


def test_probability_of_improvement_by_hand():
    # pairs (x, y): 3 > 1, 3 > 2, 1 = 1, 1 < 2 -> (1 + 1 + 0.5 + 0) / 4
    assert probability_of_improvement({"a": np.array([3.0, 1.0])}, {"a": np.array([1.0, 2.0])}) == 0.625
    # averaged over tasks: 1.0 on "a", 0.0 on "b"
    x = {"a": np.array([5.0]), "b": np.array([0.0])}
    y = {"a": np.array([1.0]), "b": np.array([1.0])}
    assert probability_of_improvement(x, y) == 0.5
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement({"a": np.ones(1)}, {"b": np.ones(1)})


def test_stratified_bootstrap_redraws_runs_within_each_task():
    scores = {"a": np.array([0.0, 1.0]), "b": np.array([10.0, 11.0, 12.0])}
    seen = []
    stratified_bootstrap(scores, lambda sample: seen.append(sample) or 0.0, reps=50, seed=1)
    for sample in seen:
        assert set(sample["a"]) <= {0.0, 1.0} and len(sample["a"]) == 2
        assert set(sample["b"]) <= {10.0, 11.0, 12.0} and len(sample["b"]) == 3
    assert len({tuple(s["b"]) for s in seen}) > 5  # really resampled


def test_interval_brackets_the_estimate_and_is_degenerate_without_spread():
    rng = np.random.default_rng(0)
    scores = {"a": rng.normal(size=10)}
    point, low, high = interval(scores, lambda s: iqm(np.concatenate(list(s.values()))), reps=500)
    assert low <= point <= high and low < high
    assert interval({"a": np.full(5, 500.0)}, lambda s: iqm(s["a"]), reps=100) == (500.0, 500.0, 500.0)


def test_improvement_interval():
    better = {"a": np.array([10.0, 11.0, 12.0, 13.0, 14.0])}
    worse = {"a": np.array([0.0, 1.0, 2.0, 3.0, 4.0])}
    assert improvement_interval(better, worse, reps=200) == (1.0, 1.0, 1.0)
    point, low, high = improvement_interval(
        {"a": np.array([1.0, 3.0, 5.0])}, {"a": np.array([2.0, 4.0, 6.0])}, reps=500
    )
    assert point == pytest.approx(3 / 9) and 0.0 <= low <= point <= high <= 1.0 and low < high


def test_iqm_curve_is_the_per_step_interval():
    # Each step's IQM and band are what interval() gives for that step's runs alone, on the same draws.
    curves = np.random.default_rng(3).normal(size=(5, 7))
    middle, low, high = iqm_curve(curves, reps=300, seed=4)
    for step in range(curves.shape[1]):
        assert (middle[step], low[step], high[step]) == interval(
            {"a": curves[:, step]}, lambda sample: iqm(sample["a"]), reps=300, seed=4
        )
    # By hand: runs [0, 1, 2, 100] and [10, 20, 30, 1000] at two steps -> IQMs 1.5 and 25 (means 25.75, 265).
    by_hand = np.array([[0.0, 10.0], [1.0, 20.0], [2.0, 30.0], [100.0, 1000.0]])
    assert iqm_curve(by_hand, reps=50)[0].tolist() == [1.5, 25.0]
    # One run: no spread, a degenerate band.
    one = iqm_curve(np.array([[0.1, 0.4]]), reps=20)
    assert all(part.tolist() == [0.1, 0.4] for part in one)
    with pytest.raises(ValueError, match="runs, steps"):
        iqm_curve(np.zeros(3))
