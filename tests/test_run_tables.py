"""benchmarks/run_tables.py: its cells against values worked out by hand from small logged CSVs, including a step
logged twice (a resumed run), a run that stopped early, and a diagnostic the run did not log."""

from __future__ import annotations

import sys

from trainer_configs import ROOT, write_series

sys.path.insert(0, str(ROOT / "benchmarks"))
import run_tables  # noqa: E402


def test_cells_match_the_logged_values(tmp_path):
    full, short = tmp_path / "full", tmp_path / "short"
    write_series(full, "eval/success_rate", [(100, 0.1), (200, 0.2), (200, 0.4), (300, 0.5)])  # 200 logged twice
    write_series(full, "lower_bound/frac_goal_bound_higher", [(50, 0.01), (100, 0.03), (150, 0.02), (300, 0.04)])
    write_series(full, "train/q_value", [(90, -1.0), (190, -2.0), (300, -3.0)])
    write_series(short, "eval/success_rate", [(100, 0.3)])
    write_series(short, "train/q_value", [(100, -5.0)])

    assert run_tables.read_scalar(full, "eval/success_rate") == {100: 0.1, 200: 0.4, 300: 0.5}
    assert run_tables.read_scalar(full, "not/logged") == {}
    series = run_tables.read_scalar(full, "train/q_value")
    assert run_tables.at_or_before(series, 200) == -2.0  # the last value at or before 200
    assert run_tables.at_or_before(series, 400) is None  # past the run's end (its last row is at 300)
    goal = run_tables.read_scalar(full, "lower_bound/frac_goal_bound_higher")
    assert abs(run_tables.window_mean(goal, 0, 100) - 0.02) < 1e-12  # (0, 100]: 0.01 and 0.03
    assert run_tables.window_mean(goal, 150, 200) is None

    text = run_tables.tables(
        [full, short],
        [100, 200, 300],
        metric="eval/success_rate",
        diagnostics=["lower_bound/frac_goal_bound_higher"],
        window=100,
    )
    lines = text.splitlines()
    assert "| full | 0.10 | 0.40 | 0.50 | 0.333 (3) |" in lines
    assert "| short | 0.30 |  |  | 0.300 (1) |" in lines  # stopped at 100: no later cells
    assert "| full | 2.00 | 2.00 | 4.00 |" in lines  # window means in percent: (0.01+0.03)/2, 0.02, 0.04
    assert not any(line.startswith("| short | ") and line.count("|") == 4 for line in lines)  # no diagnostic row
    assert "| full | -1.0 | -2.0 | -3.0 |" in lines
    assert "| short | -5.0 |  |  |" in lines


def test_values_are_window_means_as_logged_and_frames_before_the_first_log_are_blank(tmp_path):
    from run_tables import tables

    run = tmp_path / "run"
    (run / "logs" / "scalars" / "train").mkdir(parents=True)
    (run / "logs" / "scalars" / "eval").mkdir(parents=True)
    (run / "logs" / "scalars" / "train" / "return.csv").write_text("10,2.0\n20,4.0\n30,9.0\n")
    (run / "logs" / "scalars" / "eval" / "return.csv").write_text("16,5.0\n32,7.0\n")
    out = tables([run], [10, 32], metric="eval/return", diagnostics=[], window=20, values=("train/return",))
    assert "| run |  | 7.00 | 6.000 (2) |" in out  # nothing logged at or before frame 10: blank, not an error
    assert "| train/return, mean per 0k frames |" in out and "| run | 3.00 |" in out  # (2 + 4) / 2, as logged
