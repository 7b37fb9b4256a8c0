"""Progress output: a tqdm bar for one run, one line per tenth of the run when sweep jobs run in parallel."""

from tqdm import tqdm

from torchrl_lb.trainer.progress import ProgressLines, make_progress, parallel_jobs


def test_parallel_jobs_print_one_whole_line_per_tenth(capsys):
    progress = make_progress(1000, 0, "CartPole-v1 dqn/lb_dr seed 1", True, jobs=2)
    assert isinstance(progress, ProgressLines)
    for _ in range(40):  # 25 frames a batch
        progress.update(25)
        progress.set_postfix({"eval/return": "412"})
    progress.close()
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 10  # 10%, 20%, ..., 100%: no line per batch, and close adds none at 100%
    assert lines[3] == "CartPole-v1 dqn/lb_dr seed 1: 40% (400/1000 frames) eval/return=412"
    assert lines[-1].startswith("CartPole-v1 dqn/lb_dr seed 1: 100% (1000/1000 frames)")


def test_a_resumed_run_counts_from_where_it_was_and_closes_with_a_line(capsys):
    progress = ProgressLines(1000, initial=450, desc="run")
    progress.update(30)  # 48%: still in the fifth tenth
    progress.close()  # stopped early: a last line says where
    assert capsys.readouterr().out.splitlines() == ["run: 48% (480/1000 frames)"]


def test_one_run_gets_a_bar_and_no_bar_when_disabled():
    assert isinstance(make_progress(100, 0, "run", True, jobs=1), tqdm)
    assert make_progress(100, 0, "run", False, jobs=2).disable
    assert parallel_jobs() == 1  # outside a Hydra sweep
