"""benchmarks/repeat_check.py: which logged series two runs disagree on, against hand-made logs (wall-clock
rates left out, a series one run lacks, a step only one run logged)."""

from __future__ import annotations

import sys

from trainer_configs import ROOT, write_series

sys.path.insert(0, str(ROOT / "benchmarks"))
import repeat_check  # noqa: E402


def test_names_the_series_and_first_steps_that_differ(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for run, loss, extra in ((a, 0.5, True), (b, 0.25, False)):
        write_series(run, "train/loss_value", [(100, 1.0), (200, loss), (300, loss)])
        write_series(run, "eval/return", [(100, -3.0)])
        write_series(run, "perf/frames_per_s", [(100, 80.0 if extra else 60.0)])  # rates always differ: not compared
        if extra:
            write_series(run, "train/q_value", [(100, -1.0)])
    write_series(b, "eval/success_rate", [(100, 0.5)])
    write_series(a, "eval/success_rate", [(100, 0.5), (200, 0.5)])

    first, second = repeat_check.logged_series(a), repeat_check.logged_series(b)
    assert "perf/frames_per_s" not in first
    assert first["train/loss_value"] == {100: "1.0", 200: "0.5", 300: "0.5"}
    assert repeat_check.differences(first, second) == {
        "eval/success_rate": [200],
        "train/loss_value": [200, 300],
        "train/q_value": [100],
    }
    assert repeat_check.differences(first, first) == {}
