"""Composing the Hydra config tree in tests, as the entry point does, and running the entry point's ``main()``
on it (the training loop lives in ``sota-implementations/train.py``, nowhere else)."""

from __future__ import annotations

import importlib.util
from functools import lru_cache
from pathlib import Path
from types import ModuleType

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, open_dict

from torchrl_lb import lower_bound
from torchrl_lb.trainer.registry import register_configs
from torchrl_lb.trainer.methods import make_storage, make_method

ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = str(ROOT / "configs")
TRAIN_SCRIPT = ROOT / "sota-implementations" / "train.py"

#: A few hundred frames: enough to collect, fill the buffer, update and evaluate once.
SMOKE = [
    "total_frames=400",
    "algo.frames_per_batch=100",
    "algo.init_random_frames=200",
    "algo.updates_per_batch=2",
    "algo.batch_size=32",
    "eval.every_frames=400",
    "eval.episodes=1",
    "eval.max_steps=50",
    "progress_bar=false",
]


def config(*overrides: str) -> DictConfig:
    register_configs()
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


@lru_cache(maxsize=1)
def train_script() -> ModuleType:
    """``sota-implementations/train.py`` as a module (it is a script, not part of the package)."""
    spec = importlib.util.spec_from_file_location("train_script", TRAIN_SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def train(cfg: DictConfig, run_dir: str | Path | None = None) -> dict[str, float]:
    """Runs the entry point's ``main(cfg)`` (Hydra passes a given config straight through), writing under
    ``run_dir`` (or, with ``cfg.resume`` set, continuing that run)."""
    if run_dir is not None:
        with open_dict(cfg):
            cfg.run_dir = str(run_dir)
    return train_script().main(cfg)


def replay_buffer(cfg: DictConfig):
    """The buffer of ``cfg``'s method, as the entry point builds it (with the return-to-go, if the method has it)."""
    method = make_method(cfg)
    rb = method.replay_buffer(
        make_storage(cfg.buffer, cfg.algo.buffer_size), cfg.algo.batch_size, cfg.algo.gamma, cfg.env
    )
    return_to_go = method.return_to_go(cfg.algo.gamma, cfg.env)
    if return_to_go is not None:
        return_to_go.attach(rb)
    return rb


def install_method(cfg: DictConfig, algo, rb):
    """Installs ``cfg``'s method into ``algo``'s loss, as the entry point does (with the bounded target, if the
    method has it); returns its extra loss terms."""
    method = make_method(cfg)
    extra = method.prepare_loss(algo, rb, cfg.algo.gamma, cfg.env)
    if method.bounds_target:
        lower_bound(algo.loss, rb, alpha=method.alpha)
    return extra


def parse_series(text: str) -> list[tuple[int, float]]:
    """The ``step,value`` rows of one logged CSV series."""
    return [(int(step), float(value)) for step, value in (line.split(",") for line in text.split())]


def write_series(run_dir: str | Path, name: str, rows: list[tuple[int, float]]) -> None:
    """Writes one logged series (``logs/scalars/<name>.csv``) as a run would: hand-made logs for the tests of
    the tools that read them."""
    path = Path(run_dir) / "logs" / "scalars" / f"{name}.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{step},{value}\n" for step, value in rows))


def run_logs(run_dir: str | Path, *, rates: bool = False) -> dict[str, list[tuple[int, float]]]:
    """Every scalar series a run logged (``logs/scalars/<name>.csv``), by name (``"eval/return"``), as
    ``(step, value)`` rows; the wall-clock rates (``perf/``), which differ between identical runs, only with
    ``rates``. The one reader of run logs for every test."""
    scalars = Path(run_dir) / "logs" / "scalars"
    series = {
        str(path.relative_to(scalars))[: -len(".csv")]: parse_series(path.read_text())
        for path in sorted(scalars.rglob("*.csv"))
    }
    return {name: rows for name, rows in series.items() if rates or not name.startswith("perf/")}
