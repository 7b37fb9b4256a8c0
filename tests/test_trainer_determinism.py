"""The same seed and config on CPU give identical logged metrics."""

from trainer_configs import SMOKE, config, run_logs, train


def test_same_seed_same_metrics(tmp_path):
    overrides = ["algo=dqn", "env=mountaincar", "method=lb_dr", "total_frames=600", *SMOKE[1:]]
    runs = []
    for name in ("a", "b"):
        train(config(*overrides), run_dir=tmp_path / name)
        runs.append(run_logs(tmp_path / name))
    assert runs[0] and runs[0] == runs[1]
    other = tmp_path / "other_seed"
    train(config(*overrides, "seed=1"), run_dir=other)
    assert run_logs(other) != runs[0]
