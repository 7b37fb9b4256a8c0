"""examples/two_lines.py runs on a tiny budget, and its two lines really bound the DQN targets."""

from example_runs import FINAL_LINE, bound_summary, run_example

GAMMA = 0.99


def test_two_lines_example_runs_and_bounds_targets():
    # 750 frames (3 batches of 250), the first batch random: 2 x 125 updates.
    lines = run_example("two_lines.py", "--frames", "750", "--random-frames", "250", "--seed", "0")
    estimator, finite, stored, max_bound, raised = bound_summary(lines[-2])
    # Without line 2 the loss keeps TorchRL's TD0Estimator; without line 1 the buffer stores no bound at all.
    assert estimator == "LowerBoundedTDEstimator"
    assert stored == 750
    # CartPole episodes of random and early policies terminate within a few dozen steps: most rows are bounded,
    # with the return-to-go of a reward-1 task, at least 1 and below 1 / (1 - gamma).
    assert finite > stored // 2
    assert 1.0 <= max_bound < 1.0 / (1.0 - GAMMA)
    # An untrained Q' is near 0, so the bound lifts a good share of the targets r + gamma * Q'(s', a').
    assert raised > 0.0

    final = FINAL_LINE.fullmatch(lines[-1])
    assert final, lines
    assert 1.0 <= float(final.group(1)) <= 500.0  # a CartPole-v1 episode lasts 1 to 500 steps
