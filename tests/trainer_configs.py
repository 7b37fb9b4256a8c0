"""Composing the Hydra config tree in tests, as the entry point does."""
from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

CONFIG_DIR = str(Path(__file__).resolve().parents[1] / "configs")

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
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))
