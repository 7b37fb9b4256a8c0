"""The same seed and config on CPU give identical logged metrics."""
from trainer_configs import SMOKE, config

from torchrl_lb.trainer import train


def _logged(run_dir):
    scalars = run_dir / "logs" / "scalars"
    return {
        str(path.relative_to(scalars)): path.read_text()
        for path in sorted(scalars.rglob("*.csv"))
        if not str(path.relative_to(scalars)).startswith("perf")  # wall-clock rates differ by nature
    }


def test_same_seed_same_metrics(tmp_path):
    overrides = ["algo=dqn", "env=mountaincar", "method=lb_dr", "total_frames=600", *SMOKE[1:]]
    runs = []
    for name in ("a", "b"):
        train(config(*overrides), run_dir=tmp_path / name)
        runs.append(_logged(tmp_path / name))
    assert runs[0] and runs[0] == runs[1]
    other = tmp_path / "other_seed"
    train(config(*overrides, "seed=1"), run_dir=other)
    assert _logged(other) != runs[0]
