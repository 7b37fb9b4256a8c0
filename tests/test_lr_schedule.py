"""``algo.lr_end``: the learning rate annealed linearly over the run, as SB3's linear schedule, set from the frame
count alone; without it the learning rate is constant and the run logs exactly as before."""

import pytest
from trainer_configs import SMOKE, config, run_logs, train

from torchrl_lb.trainer.schedules import linear_lr

RUN = ["algo=dqn", "env=cartpole", "method=none", *SMOKE, "total_frames=600", "eval.every_frames=600"]


def test_linear_lr_by_hand():
    assert linear_lr(4e-3, 0.0, 0, 120_000) == 4e-3
    assert linear_lr(4e-3, 0.0, 30_000, 120_000) == pytest.approx(3e-3)
    assert linear_lr(1e-3, 5e-4, 60_000, 120_000) == pytest.approx(7.5e-4)
    assert linear_lr(4e-3, 0.0, 120_000, 120_000) == 0.0
    assert linear_lr(4e-3, 1e-4, 150_000, 120_000) == pytest.approx(1e-4)  # held at the end


def test_logged_lr_follows_the_schedule_and_is_applied(tmp_path):
    scheduled = run_logs(
        train(config(*RUN, "algo.lr=1e-3", "algo.lr_end=1e-4"), run_dir=tmp_path / "s") and tmp_path / "s"
    )
    assert scheduled["train/lr"] == [
        (step, pytest.approx(1e-3 - 9e-4 * step / 600)) for step in (100, 200, 300, 400, 500, 600)
    ]
    constant = run_logs(train(config(*RUN, "algo.lr=1e-3"), run_dir=tmp_path / "c") and tmp_path / "c")
    assert "train/lr" not in constant
    # The schedule reaches the optimiser: the losses differ from a constant rate's.
    assert [step for step, _ in scheduled["train/loss"]] == [step for step, _ in constant["train/loss"]]
    assert scheduled["train/loss"] != constant["train/loss"]


def test_a_flat_schedule_logs_as_a_constant_rate(tmp_path):
    """lr_end == lr changes nothing but the added ``train/lr`` series."""
    flat = run_logs(train(config(*RUN, "algo.lr=1e-3", "algo.lr_end=1e-3"), run_dir=tmp_path / "f") and tmp_path / "f")
    constant = run_logs(train(config(*RUN, "algo.lr=1e-3"), run_dir=tmp_path / "c") and tmp_path / "c")
    assert flat.pop("train/lr") == [(step, 1e-3) for step in (100, 200, 300, 400, 500, 600)]
    assert flat == constant


def test_negative_lr_end_is_refused():
    from torchrl_lb.trainer.validation import check_config

    with pytest.raises(ValueError, match="lr_end"):
        check_config(config(*RUN, "algo.lr_end=-1e-4"))
