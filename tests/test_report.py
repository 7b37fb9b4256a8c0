"""The report tool on small synthetic logs, its table checked against a hand computation."""

from pathlib import Path

import pytest

import numpy as np

from torchrl_lb.report import (
    baseline_table,
    export_runs,
    interval_means,
    interval_table,
    load_diagnostics,
    load_runs,
    main,
    mean_curve,
    summary_table,
)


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
    assert steps.tolist() == [100, 200] and mean.tolist() == [6.0, 32.0]
    assert std.tolist() == pytest.approx([2**0.5, 8**0.5])  # ddof=1: [5, 7] and [30, 34]
    table = summary_table(runs, threshold=12.0)
    # lb_dr: mean 6 at 100, 32 at 200; seeds reach 12 at 200 and 200. none: mean 1, 12, 22; seeds at 300, 200.
    assert "| lb_dr | 2 | 200 | 32.00 +- 2.83 | 200 | 200 (2/2 seeds reach it) |" in table
    assert "| none | 2 | 300 | 22.00 +- 2.83 | 200 | 250 (2/2 seeds reach it) |" in table
    assert "not reached (0/2 seeds reach it)" in summary_table(runs, threshold=100.0)
    assert "lb_dr | 2 | 200 | 32.00 +- 2.83 | 200 | 200 (2/2" in summary_table(runs, threshold=30.0)
    assert "none | 2 | 300 | 22.00 +- 2.83 | not reached | not reached (0/2" in summary_table(runs, threshold=30.0)


def test_main_writes_plot_and_table(sweep, capsys):
    main([str(sweep), "--threshold", "12"])
    assert (sweep / "learning_curves.png").stat().st_size > 0
    assert (sweep / "learning_curves.pdf").stat().st_size > 0
    assert "lb_dr" in (sweep / "summary.md").read_text()
    assert "frames to threshold" in capsys.readouterr().out


def _task_run(root: Path, task: str, method: str, seed: int, scalars: dict[str, list[tuple[int, float]]]) -> None:
    run = root / f"{task}_{method}_seed{seed}"
    (run / "config.yaml").parent.mkdir(parents=True)
    (run / "config.yaml").write_text(f"seed: {seed}\nmethod:\n  name: {method}\nenv:\n  name: {task}\n")
    for name, rows in scalars.items():
        path = run / "logs" / "scalars" / f"{name}.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("".join(f"{s},{v}\n" for s, v in rows))


def test_baseline_table_against_hand_computation(sweep):
    table = baseline_table(load_runs(sweep), "none")
    # none: mean 1, 12, 22 -> final 22, first reached at 300. lb_dr: mean 6, 32 (cut at 200) -> 22 at 200.
    assert "| none | 2 | 300 | 22.00 +- 2.83 | 300 | 1.00 |" in table
    assert "| lb_dr | 2 | 200 | 32.00 +- 2.83 | 200 | 0.67 |" in table
    assert "lb_dr: 1 of 2 runs still in progress or stopped early; its curve is cut at 200 frames" in table
    assert "unequal" not in table


def test_tasks_get_their_own_tables_panels_and_diagnostic_figures(tmp_path, capsys):
    ret = "eval/success_rate"
    _task_run(tmp_path, "Push", "her", 0, {ret: [(10, 0.0), (20, 0.2), (30, 0.4)], "train/q_value": [(10, -3.0)]})
    _task_run(tmp_path, "Push", "her", 1, {ret: [(10, 0.0), (20, 0.4), (30, 0.6)]})
    _task_run(
        tmp_path,
        "Push",
        "lb_gd",
        0,
        {ret: [(10, 0.2), (20, 0.6), (30, 0.8)], "lower_bound/frac_goal_bound_higher": [(10, 0.1), (20, 0.05)]},
    )
    _task_run(tmp_path, "Slide", "her", 0, {ret: [(10, 0.1), (20, 0.1)]})
    _task_run(tmp_path, "Slide", "lb_gd", 0, {ret: [(10, 0.0), (20, 0.05)]})
    runs = load_runs(tmp_path, ret)
    assert {run.task for run in runs} == {"Push", "Slide"}
    table = baseline_table(runs, "her")
    push, slide = table.split("### Slide")
    # Push: her mean 0, 0.3, 0.5 -> final 0.5 at 30; lb_gd 0.2, 0.6, 0.8 -> reaches 0.5 at 20: ratio 0.67.
    # One seed has no sample std (ddof=1): the table says so rather than print 0.
    assert "| her | 2 | 30 | 0.50 +- 0.14 | 30 | 1.00 |" in push
    assert "| lb_gd | 1 | 30 | 0.80 +- n/a (1 seed) | 20 | 0.67 |" in push
    assert "unequal numbers of seeds: her 2, lb_gd 1" in push
    # Slide: her ends at 0.1, where it started: no "ratio 1.00" but a plain statement and the final values.
    assert "her's mean curve ends at 0.10, no better than at its first evaluation (0.10 at 10 frames)" in slide
    assert "ratio" not in slide and "1.00" not in slide
    assert "| her | 1 | 20 | 0.10 +- n/a (1 seed) |" in slide
    assert "| lb_gd | 1 | 20 | 0.05 +- n/a (1 seed) |" in slide
    main([str(tmp_path), "--metric", ret])  # her is found and used as the baseline
    assert "ratio to her" in capsys.readouterr().out
    for name in ("learning_curves_by_task", "learning_curves_iqm", "bound_fraction_goal", "learned_value"):
        assert (tmp_path / f"{name}.png").stat().st_size > 0 and (tmp_path / f"{name}.pdf").stat().st_size > 0
    assert not (tmp_path / "bound_fraction_return.png").exists()  # nothing logged it


def test_interval_table_against_hand_computation(tmp_path):
    for seed, (base, bounded) in enumerate([(-200.0, -120.0), (-200.0, -110.0), (-150.0, -200.0), (-200.0, -100.0)]):
        _task_run(tmp_path, "MountainCar-v0", "none", seed, {"eval/return": [(10, -200.0), (20, base)]})
        _task_run(tmp_path, "MountainCar-v0", "lb_dr", seed, {"eval/return": [(10, -200.0), (20, bounded)]})
    table = interval_table(load_runs(tmp_path), "none", reps=300).split("mean over all evaluations")[0]
    # lb_dr finals -120, -110, -200, -100: mean -132.5, std (ddof=1) 45.73, IQM (drop -200 and -100) -115.
    # P(lb_dr > none): none's finals -200 x3, -150; lb_dr beats -200 three times out of four, ties once
    # (+0.5), and beats -150 three times: (3 + 0.5) * 3 / 16 + 3 / 16 = 0.84375.
    row = next(line for line in table.splitlines() if line.startswith("| lb_dr |"))
    assert row.startswith("| lb_dr | 4 | -132.50 +- 45.73 | -115.00 [")
    assert "| 0.84 [" in row
    # none: finals -200, -200, -150, -200 -> IQM of the middle two: -200.
    assert next(line for line in table.splitlines() if line.startswith("| none |")).startswith(
        "| none | 4 | -187.50 +- 25.00 | -200.00 ["
    )


def test_interval_table_on_the_mean_over_evaluations(tmp_path):
    _task_run(tmp_path, "T", "none", 0, {"eval/return": [(10, 0.0), (20, 10.0)]})
    _task_run(tmp_path, "T", "none", 1, {"eval/return": [(10, 2.0), (20, 10.0)]})
    _task_run(tmp_path, "T", "lb_dr", 0, {"eval/return": [(10, 10.0), (20, 10.0)]})
    _task_run(tmp_path, "T", "lb_dr", 1, {"eval/return": [(10, 6.0), (20, 10.0)]})
    final, area = interval_table(load_runs(tmp_path), "none", reps=200).split("### T: mean over all evaluations")
    # Equal finals (10 everywhere): P = 0.5 and no spread; means over evaluations 5, 6 vs 10, 8: P = 1.
    assert "| lb_dr | 2 | 10.00 +- 0.00 | 10.00 [10.00, 10.00] | 0.50 [0.50, 0.50] |" in final
    assert "| lb_dr | 2 | 9.00 +- 1.41 | 9.00 [" in area and "| 1.00 [1.00, 1.00] |" in area
    assert "| none | 2 | 5.50 +- 0.71 | 5.50 [" in area


def test_exported_runs_rebuild_the_same_tables(tmp_path, capsys):
    sweep, export = tmp_path / "sweep", tmp_path / "export"
    for seed in (0, 1):
        for method, shift in (("none", 0.0), ("lb_dr", 5.0)):
            _task_run(
                sweep,
                "Acrobot-v1",
                method,
                seed,
                {
                    "eval/return": [(10, -200.0 + shift), (20, -100.0 + shift + seed)],
                    "eval/length": [(10, 200.0), (20, 100.0)],
                    "train/q_value": [(5, -1.0), (10, -2.0), (15, -3.0), (20, -4.0 - seed)],
                    "train/loss": [(5, 1.0), (10, 0.5)],
                    "lower_bound/frac_bound_higher": [(5, 0.0), (10, 0.1), (15, 0.2), (20, 0.3)],
                },
            )
    main([str(sweep), "--threshold", "-150", "--export-runs", str(export)])
    table = (sweep / "summary.md").read_text()
    assert "runs exported: 4" in capsys.readouterr().out
    run = export / "Acrobot-v1_lb_dr_seed1"
    assert sorted(p.relative_to(run).as_posix() for p in run.rglob("*.csv")) == [
        "logs/scalars/eval/length.csv",
        "logs/scalars/eval/return.csv",
        "logs/scalars/lower_bound/frac_bound_higher.csv",
        "logs/scalars/train/q_value.csv",
    ]  # train/loss is no diagnostic the report draws
    # Whole eval curves; the diagnostics as their means over each interval up to an evaluation: (-1 - 2) / 2 at
    # 10, (-3 - 5) / 2 at 20.
    assert (run / "logs/scalars/eval/return.csv").read_text() == "10,-195.0\n20,-94.0\n"
    assert (run / "logs/scalars/train/q_value.csv").read_text() == "10,-1.5\n20,-4.0\n"
    assert (run / "logs/scalars/lower_bound/frac_bound_higher.csv").read_text() == "10,0.05\n20,0.25\n"

    # The figures draw what was exported, so a report rebuilt from the export draws the same diagnostics.
    def drawn(root):
        return {
            (r.task, r.method, r.seed, tuple(r.steps), tuple(r.values)) for r in load_diagnostics(root, "train/q_value")
        }

    assert drawn(export) == drawn(sweep) and len(drawn(sweep)) == 4
    reread = {(r.task, r.method, r.seed, tuple(r.steps), tuple(r.values)) for r in load_runs(export)}
    assert reread == {(r.task, r.method, r.seed, tuple(r.steps), tuple(r.values)) for r in load_runs(sweep)}
    main([str(export), "--threshold", "-150"])
    assert (export / "summary.md").read_text() == table
    assert (export / "learned_value.png").stat().st_size > 0
    with pytest.raises(ValueError, match="would be read again"):  # below the sweep: counted twice next time
        export_runs(sweep, sweep / "runs")


def test_interval_means_against_hand_computation():
    steps = np.array([100, 200, 300, 400, 500, 600, 700])
    values = np.array([1.0, 3.0, 5.0, 7.0, 9.0, 11.0, 13.0])
    # (0, 200]: 1, 3; (200, 300]: 5; (300, 600]: 7, 9, 11; 700 is after the last evaluation and left out.
    ends, means = interval_means(steps, values, np.array([200, 300, 600]))
    assert ends.tolist() == [200, 300, 600] and means.tolist() == [2.0, 5.0, 9.0]
    # An interval with no sample is left out, not drawn as 0; a series logged at the ends comes back as it is.
    ends, means = interval_means(np.array([50, 250]), np.array([1.0, 2.0]), np.array([100, 200, 300]))
    assert ends.tolist() == [100, 300] and means.tolist() == [1.0, 2.0]
    ends, means = interval_means(np.array([100, 200]), np.array([0.5, 0.25]), np.array([100, 200]))
    assert ends.tolist() == [100, 200] and means.tolist() == [0.5, 0.25]


def test_the_std_band_never_leaves_the_range_the_seeds_span(tmp_path):
    """Two seeds at 500 and 0 (CartPole's bounds): mean 250, std 353.6, so mean +- std would span -104 to 604;
    the band stops at 0 and 500, what the seeds reached. Where the seeds agree, the band is the mean."""
    from torchrl_lb.report import std_band

    _run(tmp_path, "none", 0, [(100, 500.0), (200, 40.0)])
    _run(tmp_path, "none", 1, [(100, 0.0), (200, 40.0)])
    steps, mean, low, high = std_band(load_runs(tmp_path))
    assert steps.tolist() == [100, 200] and mean.tolist() == [250.0, 40.0]
    assert low.tolist() == [0.0, 40.0] and high.tolist() == [500.0, 40.0]
    _run(tmp_path, "none", 2, [(100, 250.0), (200, 40.0)])  # three seeds: the +-1 std band lies inside the range
    steps, mean, low, high = std_band(load_runs(tmp_path))
    assert low[0] == pytest.approx(0.0) and high[0] == pytest.approx(500.0)


def test_provenance_is_recorded_and_tabled_and_differing_training_code_is_flagged(tmp_path):
    """A run's provenance.json (written by the trainer at start, resume and stop) comes out as a table row per
    run; runs made at commits whose training code differs are flagged, runs at one commit are not."""
    import json

    from torchrl_lb.report import provenance_table
    from torchrl_lb.provenance import FILE, record_start, record_stop, source_state

    for seed in (0, 1):
        _run(tmp_path, "none", seed, [(100, 1.0)])
    runs = sorted(p for p in tmp_path.iterdir() if p.is_dir())
    for run in runs:
        record_start(run, {"seed": 0}, resumed=False)
    record_stop(runs[0])
    record = json.loads((runs[0] / FILE).read_text())
    assert record["commit"] == source_state()["commit"] and record["stopped"] is not None
    assert record["versions"]["torch"] and record["cpu"]["cores"] >= 1 and len(record["config_hash"]) == 64
    record_start(runs[0], {"seed": 0}, resumed=True)  # a resume is appended, the start is kept
    resumed = json.loads((runs[0] / FILE).read_text())
    assert resumed["started"] == record["started"] and len(resumed["resumes"]) == 1 and resumed["stopped"] is None
    table = provenance_table(runs)
    assert table.count("| none_seed") == 2 and "Flag" not in table
    assert record["commit"] is not None  # the suite runs from a git checkout
    # the other run was made at the first commit that added the trainer's provenance: training code differs
    other = json.loads((runs[1] / FILE).read_text())
    other["commit"] = "f0835ea"
    (runs[1] / FILE).write_text(json.dumps(other))
    assert "**Flag: these runs were not all made with the same training code**" in provenance_table(runs)


def test_provenance_records_the_command_line_without_this_machines_paths(tmp_path, monkeypatch):
    """A sweep directory given as an absolute path inside the checkout is recorded relative to it, and one under
    the home directory with ``~``: a committed provenance file names no path of the machine that made it."""
    import json
    import sys
    from pathlib import Path

    from torchrl_lb.provenance import FILE, ROOT, record_start

    inside = f"hydra.sweep.dir={ROOT / 'docs' / 'results' / 'x'}"
    home = f"resume={Path.home() / 'runs' / 'y'}"
    monkeypatch.setattr(sys, "argv", ["train.py", inside, home, "seed=3"])
    record_start(tmp_path, {"seed": 3}, resumed=False)
    argv = json.loads((tmp_path / FILE).read_text())["argv"]
    assert argv == ["hydra.sweep.dir=docs/results/x", "resume=~/runs/y", "seed=3"]
