"""Config checks that run before anything is built or trained: every key declared by the schema, every numeric
knob in its range, every impossible combination refused, the determinism that lb-DR needs, and writable output
directories.

A run that would train with NaN losses, log NaN, never update, or fail at its first checkpoint after an hour of
training is refused here instead, with the knob named.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tempfile
import typing
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from torchrl_lb.trainer.choices import Exploration, Network
from torchrl_lb.trainer.config import ALGORITHM_CONFIGS, TrainConfig, algorithm_type
from torchrl_lb.trainer.determinism import env_stochasticity
from torchrl_lb.trainer.methods import METHODS, make_method
from torchrl_lb.trainer.ranges import Range, declared_range

__all__ = ["check_config", "check_keys", "knob_ranges", "unknown_keys", "check_outputs", "env_stochasticity"]


_MISSING = object()


def check_keys(cfg: DictConfig) -> None:
    """Refuses a key that no field of the schema declares (:func:`unknown_keys`), naming each with its dotted
    path and the closest declared key.

    Hydra refuses a misspelt ``algo.batchsize=32``, but a key added with ``+`` (``+algo.batchsize=32``) goes into
    the structured config unchecked, and nothing would read it."""
    unknown = unknown_keys(cfg)
    if unknown:
        raise ValueError(
            f"Unknown config key{'s' if len(unknown) > 1 else ''}: {'; '.join(unknown)}. Every key is "
            "declared in torchrl_lb/trainer/config.py and torchrl_lb/trainer/methods/ (`--cfg job` "
            "prints them); only env.make_kwargs, collector.ray_init and logger.kwargs take new keys."
        )


def unknown_keys(cfg: DictConfig) -> list[str]:
    """Every key of ``cfg`` that is not a field of its dataclass (:class:`~torchrl_lb.trainer.config.TrainConfig`,
    recursively; ``algo`` and ``method`` by their ``name``), as ``"dotted.path"`` or ``"dotted.path (did you
    mean dotted.other?)"``. A dict field (``Dict[str, Any]``: ``env.make_kwargs``, ``collector.ray_init``,
    ``logger.kwargs``) takes any key: it is passed on as it is."""
    tree = OmegaConf.to_container(cfg, resolve=False)  # interpolations are not resolved: only keys matter here
    return _unknown_keys(tree, TrainConfig, "")


def _unknown_keys(tree: dict, schema: type, prefix: str) -> list[str]:
    names = [field.name for field in dataclasses.fields(schema)]
    hints = typing.get_type_hints(schema)
    unknown = []
    for key, value in tree.items():
        path = f"{prefix}{key}"
        if key not in names:
            if not prefix and key == "hydra":  # Hydra's own node (a config composed with return_hydra_config)
                continue
            close = difflib.get_close_matches(str(key), names, n=1)
            unknown.append(f"{path} (did you mean {prefix}{close[0]}?)" if close else path)
            continue
        if not isinstance(value, dict):
            continue
        if schema is TrainConfig and key in ("algo", "method"):  # the group entry's dataclass, by its name
            node = (ALGORITHM_CONFIGS if key == "algo" else METHODS).get(value.get("name"))
        else:
            node = _dataclass_of(hints[key])
        if node is not None:  # (an unknown algo or method name is refused by name elsewhere)
            unknown += _unknown_keys(value, node, f"{path}.")
    return unknown


def _dataclass_of(hint: Any) -> type | None:
    """The dataclass a field holds (``X`` or ``Optional[X]``); None for a leaf, a list, or an open dict."""
    if typing.get_origin(hint) is typing.Union:
        hint = next((arg for arg in typing.get_args(hint) if arg is not type(None)), None)
    return hint if isinstance(hint, type) and dataclasses.is_dataclass(hint) else None


def check_config(cfg: DictConfig) -> None:
    """Refuses, before anything is built or trained, a config that cannot run as meant: a key the schema does not
    declare (:func:`check_keys`), a knob out of its range, an impossible combination, or lb-DR on a stochastic
    env."""
    check_keys(cfg)
    _check_ranges(cfg)
    make_method(cfg).check(cfg)
    _check_combinations(cfg)


def knob_ranges(cfg: DictConfig) -> dict[str, Range]:
    """Every numeric knob of ``cfg`` and its range, as declared with its field (:func:`~torchrl_lb.trainer.ranges.knob`):
    the schema's (:class:`~torchrl_lb.trainer.config.TrainConfig`, recursively; ``algo`` and ``method`` by their
    ``name``), by dotted path. A field a subclass redeclares keeps the range of the class it extends."""
    return _knob_ranges(cfg, TrainConfig, "")


def _knob_ranges(cfg: DictConfig, schema: type, prefix: str) -> dict[str, Range]:
    ranges = {}
    hints = typing.get_type_hints(schema)
    for field in dataclasses.fields(schema):
        allowed = declared_range(schema, field.name)
        if allowed is not None:
            ranges[f"{prefix}{field.name}"] = allowed
            continue
        if schema is TrainConfig and field.name in ("algo", "method"):  # the group entry's dataclass, by its name
            sub = (ALGORITHM_CONFIGS if field.name == "algo" else METHODS).get(
                OmegaConf.select(cfg, f"{field.name}.name", default=None)
            )
        else:
            sub = _dataclass_of(hints[field.name])
        if sub is not None:
            ranges.update(_knob_ranges(cfg, sub, f"{prefix}{field.name}."))
    return ranges


def _check_ranges(cfg: DictConfig) -> None:
    for key, allowed in knob_ranges(cfg).items():
        value = OmegaConf.select(cfg, key, default=_MISSING)
        if value is _MISSING:
            continue
        problem = allowed.error(value)
        if problem:
            raise ValueError(f"{key} {problem}, got {value!r}.")
    hidden = OmegaConf.select(cfg, "algo.hidden", default=[])
    if any(isinstance(width, bool) or not isinstance(width, int) or width < 1 for width in hidden):
        raise ValueError(f"algo.hidden must be a list of layer widths >= 1, got {list(hidden)!r}.")


def _check_combinations(cfg: DictConfig) -> None:
    from torchrl_lb.trainer.update import COMPILE_MODES

    if cfg.compile.mode not in COMPILE_MODES:
        raise ValueError(f"compile.mode must be one of {COMPILE_MODES}, got {cfg.compile.mode!r}.")
    algo = cfg.algo
    capable = algorithm_type(algo)
    if "sub_sample_len" in algo and algo.sub_sample_len >= algo.num_qvalue_nets:
        raise ValueError(
            f"algo.sub_sample_len ({algo.sub_sample_len}) must be below algo.num_qvalue_nets "
            f"({algo.num_qvalue_nets}): REDQ's target is the min over a random subset of its critics."
        )
    if not capable.has_actor and algo.policy_delay != 1:
        raise ValueError(
            f"algo.policy_delay ({algo.policy_delay}) delays an actor's updates; algo={algo.name} has no actor."
        )
    exploration = OmegaConf.select(cfg, "algo.exploration", default=None)
    if exploration == Exploration.gsde and cfg.method.name == "retrace":
        raise ValueError(
            "method=retrace needs the behaviour policy's log-probability of each stored action; gSDE's "
            "actions are correlated over time, so a per-step density is not theirs: use "
            "algo.exploration=independent."
        )
    if cfg.total_frames < algo.frames_per_batch:
        raise ValueError(
            f"total_frames ({cfg.total_frames}) is less than one batch (algo.frames_per_batch="
            f"{algo.frames_per_batch}): nothing would be collected."
        )
    if cfg.total_frames <= algo.init_random_frames:
        raise ValueError(
            f"total_frames ({cfg.total_frames}) must exceed algo.init_random_frames "
            f"({algo.init_random_frames}): no update would ever run."
        )
    target_range = OmegaConf.select(cfg, "algo.target_range", default=None)
    if target_range is not None:
        low_high = list(target_range)
        if (
            len(low_high) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in low_high)
            or not low_high[0] < low_high[1]
        ):
            raise ValueError(
                f"algo.target_range must be [low, high], two finite numbers with low < high, or null; got {low_high!r}."
            )
    if algo.network in (Network.nature_cnn, Network.minatar_cnn) and not capable.discrete_actions:
        raise ValueError(
            f"algo.network={algo.network} is built for discrete actions: algo=dqn or discrete_sac, not {algo.name}."
        )


def check_outputs(cfg: DictConfig, run_dir: Path) -> None:
    """Refuses, before training, output places that would fail later: the run directory, its checkpoint
    directory (when checkpoints are on) and the memmap scratch directory must be writable directories."""
    places = {"the run directory": run_dir}
    if cfg.checkpoint.every_frames:
        places["the checkpoint directory"] = run_dir / "checkpoints"
    if cfg.buffer.storage == "memmap" and cfg.buffer.scratch_dir:
        places["buffer.scratch_dir"] = Path(cfg.buffer.scratch_dir)
    for what, path in places.items():
        if path.exists() and not path.is_dir():
            raise ValueError(f"{what} {path} is a file, not a directory.")
        try:
            path.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=path):
                pass
        except OSError as error:
            raise ValueError(f"{what} {path} is not writable: {error}") from error
