"""The report tool on small synthetic logs, its table checked against a hand computation."""
from pathlib import Path

import pytest

from torchrl_lb.report import load_runs, main, mean_curve, summary_table


def _run(root: Path, method: str, seed: int, rows: list[tuple[int, float]]) -> None:
    run = root / f"{method}_seed{seed}"
    (run / "logs" / "scalars" / "eval").mkdir(parents=True)
    (run / "config.yaml").write_text(f"seed: {seed}\nmethod:\n  name: {method}\n")
    (run / "logs" / "scalars" / "eval" / "return.csv").write_text("".join(f"{s},{v}\n" for s, v in rows))


@pytest.fixture
def sweep(tmp_path):
    _run(tmp_path, "none", 0, [(100, 0.0), (200, 10.0), (300, 20.0)])
    _run(tmp_path, "none", 1, [(100, 2.0), (200, 14.0), (300, 24.0)])
    _run(tmp_path, "lb_dr", 0, [(100, 5.0), (200, 30.0), (300, 40.0)])
    # Still running, and a step logged twice by a resume: the last value wins, the curve stops at 200.
    _run(tmp_path, "lb_dr", 1, [(100, 7.0), (200, 1.0), (200, 34.0)])
    return tmp_path


def test_table_against_hand_computation(sweep):
    runs = load_runs(sweep)
    assert len(runs) == 4
    steps, mean, std = mean_curve([r for r in runs if r.method == "lb_dr"])
    assert steps.tolist() == [100, 200] and mean.tolist() == [6.0, 32.0] and std.tolist() == [1.0, 2.0]
    table = summary_table(runs, threshold=12.0)
    # lb_dr: mean 6 at 100, 32 at 200; seeds reach 12 at 200 and 200. none: mean 1, 12, 22; seeds at 300, 200.
    assert "| lb_dr | 2 | 200 | 32.00 +- 2.00 | 200 | 200 (2/2 seeds reach it) |" in table
    assert "| none | 2 | 300 | 22.00 +- 2.00 | 200 | 250 (2/2 seeds reach it) |" in table
    assert "not reached (0/2 seeds reach it)" in summary_table(runs, threshold=100.0)
    assert "lb_dr | 2 | 200 | 32.00 +- 2.00 | 200 | 200 (2/2" in summary_table(runs, threshold=30.0)
    assert "none | 2 | 300 | 22.00 +- 2.00 | not reached | not reached (0/2" in summary_table(runs, threshold=30.0)


def test_main_writes_plot_and_table(sweep, capsys):
    main([str(sweep), "--threshold", "12"])
    assert (sweep / "learning_curves.png").stat().st_size > 0
    assert (sweep / "learning_curves.pdf").stat().st_size > 0
    assert "lb_dr" in (sweep / "summary.md").read_text()
    assert "frames to threshold" in capsys.readouterr().out
