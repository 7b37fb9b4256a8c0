"""Checkpoints a run can resume from: networks, targets, optimiser, replay buffer (with the transforms'
pending episodes), exploration schedules, RNG states and counters.

A checkpoint is a directory ``checkpoints/frames_<n>/`` holding ``state.pt`` (loadable with
``torch.load(weights_only=True)``: tensors, numbers and strings only) and ``buffer/`` (TorchRL's
``ReplayBuffer.dumps``). It is written under a temporary name and renamed when complete, so a run killed
while writing leaves the previous checkpoint intact.
"""
from __future__ import annotations

import random
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["save_checkpoint", "load_checkpoint", "latest_checkpoint", "rng_state", "set_rng_state"]


def rng_state() -> dict[str, Any]:
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    return {
        "torch": torch.get_rng_state(),
        "numpy": {"keys": torch.from_numpy(keys.astype(np.int64)), "pos": pos, "has_gauss": has_gauss,
                  "cached": cached, "kind": kind},
        "python": list(random.getstate()[1]),
        "python_version": random.getstate()[0],
    }


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    numpy = state["numpy"]
    np.random.set_state(
        (numpy["kind"], numpy["keys"].numpy().astype(np.uint32), numpy["pos"], numpy["has_gauss"], numpy["cached"])
    )
    random.setstate((state["python_version"], tuple(state["python"]), None))


def save_checkpoint(run_dir: Path, frames: int, state: dict[str, Any], replay_buffer) -> Path:
    """Writes ``state`` and the buffer under ``run_dir/checkpoints/frames_<frames>`` atomically."""
    root = run_dir / "checkpoints"
    final = root / f"frames_{frames:012d}"
    partial = root / f".partial_{frames:012d}"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    replay_buffer.dumps(partial / "buffer")
    torch.save(state, partial / "state.pt")
    shutil.rmtree(final, ignore_errors=True)
    partial.rename(final)
    return final


def latest_checkpoint(run_dir: Path) -> Path:
    checkpoints = sorted((run_dir / "checkpoints").glob("frames_*"))
    if not checkpoints:
        raise FileNotFoundError(f"No checkpoint to resume from under {run_dir / 'checkpoints'}.")
    return checkpoints[-1]


def load_checkpoint(path: Path, replay_buffer) -> dict[str, Any]:
    """The saved state (and the buffer, restored in place); a clear error if it is unreadable."""
    try:
        state = torch.load(path / "state.pt", weights_only=True)
        replay_buffer.loads(path / "buffer")
    except Exception as error:  # noqa: BLE001 - any failure here means the checkpoint cannot be used
        raise RuntimeError(f"Checkpoint {path} is corrupt or incomplete and cannot be resumed: {error}") from error
    return state
