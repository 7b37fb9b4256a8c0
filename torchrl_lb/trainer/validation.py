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
from dataclasses import dataclass
from numbers import Integral, Real
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from torchrl_lb.trainer.config import ALGORITHM_CONFIGS, TrainConfig
from torchrl_lb.trainer.determinism import env_stochasticity
from torchrl_lb.trainer.methods import METHODS, make_method

__all__ = ["Range", "RANGES", "check_config", "check_keys", "unknown_keys", "check_outputs", "env_stochasticity"]


@dataclass(frozen=True)
class Range:
    """The values a numeric knob may take: ``low <= x <= high`` (``<`` where open), an integer if ``integer``,
    and ``null`` if ``nullable``."""

    low: float = -math.inf
    high: float = math.inf
    integer: bool = False
    low_open: bool = False
    high_open: bool = False
    nullable: bool = False

    def error(self, value: Any) -> str | None:
        """Why ``value`` is out of range (None when it is in range)."""
        if value is None:
            return None if self.nullable else "must be set"
        if isinstance(value, bool) or not isinstance(value, Integral if self.integer else Real):
            return f"must be {'an integer' if self.integer else 'a number'}"
        if math.isnan(value) or value < self.low or value > self.high or (self.low_open and value == self.low) \
                or (self.high_open and value == self.high):
            return f"must be in {self}"
        return None

    def __str__(self) -> str:
        low, high = ("(" if self.low_open else "[") + f"{self.low:g}", f"{self.high:g}" + (")" if self.high_open else "]")
        return f"{low}, {high}" + (" or null" if self.nullable else "")


_COUNT, _POSITIVE_INT, _UNIT = Range(0, integer=True), Range(1, integer=True), Range(0.0, 1.0)
_POSITIVE = Range(0.0, low_open=True)

#: Every numeric knob of the config tree and its range; a knob absent from a config (another algo's) is skipped.
RANGES: dict[str, Range] = {
    "seed": _COUNT,
    "total_frames": _POSITIVE_INT,
    "num_threads": Range(1, integer=True, nullable=True),
    "checkpoint.every_frames": _COUNT,
    "checkpoint.keep": _POSITIVE_INT,
    "eval.every_frames": _POSITIVE_INT,
    "eval.episodes": _POSITIVE_INT,
    "eval.max_steps": _POSITIVE_INT,
    "eval.epsilon": _UNIT,
    "env.max_episode_steps": Range(1, integer=True, nullable=True),
    "env.frame_skip": _POSITIVE_INT,
    "env.repeat_action_probability": Range(0.0, 1.0, nullable=True),
    "env.reward_floor": Range(nullable=True),
    "collector.num_envs": _POSITIVE_INT,
    "collector.num_workers": _POSITIVE_INT,
    "algo.gamma": Range(0.0, 1.0, low_open=True),
    "algo.lr": _POSITIVE,
    "algo.lr_end": Range(0.0, nullable=True),
    "algo.adam_eps": _POSITIVE,
    "algo.adam_beta1": Range(0.0, 1.0, high_open=True),
    "algo.rmsprop_alpha": Range(0.0, 1.0, high_open=True),
    "algo.rmsprop_eps": _POSITIVE,
    "algo.rmsprop_momentum": Range(0.0, 1.0, high_open=True),
    "algo.policy_delay": _POSITIVE_INT,
    "algo.batch_size": _POSITIVE_INT,
    "algo.buffer_size": _POSITIVE_INT,
    "algo.frames_per_batch": _POSITIVE_INT,
    "algo.init_random_frames": _COUNT,
    "algo.updates_per_batch": _POSITIVE_INT,
    "algo.max_grad_norm": Range(0.0, low_open=True, nullable=True),
    "algo.target_update_interval": _POSITIVE_INT,
    "algo.target_update_every": _POSITIVE_INT,
    "algo.eps_init": _UNIT,
    "algo.eps_end": _UNIT,
    "algo.eps_anneal_frames": _POSITIVE_INT,
    "algo.cnn_hidden": _POSITIVE_INT,
    "algo.tau": Range(0.0, 1.0, low_open=True),
    "algo.sigma_init": Range(0.0),
    "algo.sigma_end": Range(0.0),
    "algo.sigma_anneal_frames": _POSITIVE_INT,
    "algo.random_eps": _UNIT,
    "algo.action_l2": Range(0.0),
    "algo.obs_norm_clip": _POSITIVE,
    "algo.policy_noise": Range(0.0),
    "algo.noise_clip": Range(0.0),
    "algo.alpha_init": _POSITIVE,
    "algo.gsde_resample_every": _COUNT,
    "algo.target_entropy_weight": Range(0.0, 1.0, low_open=True),
    "algo.target_entropy_spread": Range(0.0, 1.0, low_open=True, high_open=True, nullable=True),
    "method.alpha": _UNIT,
    "algo.num_qvalue_nets": Range(2, integer=True),
    "algo.sub_sample_len": _POSITIVE_INT,
    "algo.batch_renorm_momentum": Range(0.0, 1.0, low_open=True),
    "algo.batch_renorm_warmup": _COUNT,
    "algo.batch_renorm_eps": _POSITIVE,
    "method.her_ratio": _UNIT,
    "method.n_steps": _POSITIVE_INT,
    "method.slice_len": _POSITIVE_INT,
    "method.lmbda": _UNIT,
    "method.coef": Range(0.0),
}

_MISSING = object()


def check_keys(cfg: DictConfig) -> None:
    """Refuses a key that no field of the schema declares (:func:`unknown_keys`), naming each with its dotted
    path and the closest declared key.

    Hydra refuses a misspelt ``algo.batchsize=32``, but a key added with ``+`` (``+algo.batchsize=32``) goes into
    the structured config unchecked, and nothing would read it."""
    unknown = unknown_keys(cfg)
    if unknown:
        raise ValueError(f"Unknown config key{'s' if len(unknown) > 1 else ''}: {'; '.join(unknown)}. Every key is "
                         "declared in torchrl_lb/trainer/config.py and torchrl_lb/trainer/methods/ (`--cfg job` "
                         "prints them); only env.make_kwargs, collector.ray_init and logger.kwargs take new keys.")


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


def _check_ranges(cfg: DictConfig) -> None:
    for key, allowed in RANGES.items():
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
    if algo.name == "redq" and algo.sub_sample_len >= algo.num_qvalue_nets:
        raise ValueError(f"algo.sub_sample_len ({algo.sub_sample_len}) must be below algo.num_qvalue_nets "
                         f"({algo.num_qvalue_nets}): REDQ's target is the min over a random subset of its critics.")
    if algo.name == "dqn" and algo.policy_delay != 1:
        raise ValueError(f"algo.policy_delay ({algo.policy_delay}) delays an actor's updates; algo=dqn has no actor.")
    if algo.loss_function not in ("l2", "smooth_l1", "l1"):
        raise ValueError(f"algo.loss_function must be 'l2', 'smooth_l1' or 'l1', got {algo.loss_function!r}.")
    if algo.name in ("ddpg", "td3") and algo.noise not in ("gaussian", "ou"):
        raise ValueError(f"algo.noise must be 'gaussian' or 'ou', got {algo.noise!r}.")
    exploration = OmegaConf.select(cfg, "algo.exploration", default=None)
    if exploration is not None and exploration not in ("independent", "gsde"):
        raise ValueError(f"algo.exploration must be 'independent' or 'gsde', got {exploration!r}.")
    if exploration == "gsde" and cfg.method.name == "retrace":
        raise ValueError("method=retrace needs the behaviour policy's log-probability of each stored action; gSDE's "
                         "actions are correlated over time, so a per-step density is not theirs: use "
                         "algo.exploration=independent.")
    if cfg.eval.policy not in ("deterministic", "epsilon"):
        raise ValueError(f"eval.policy must be 'deterministic' or 'epsilon', got {cfg.eval.policy!r}.")
    if cfg.total_frames < algo.frames_per_batch:
        raise ValueError(f"total_frames ({cfg.total_frames}) is less than one batch (algo.frames_per_batch="
                         f"{algo.frames_per_batch}): nothing would be collected.")
    if cfg.total_frames <= algo.init_random_frames:
        raise ValueError(f"total_frames ({cfg.total_frames}) must exceed algo.init_random_frames "
                         f"({algo.init_random_frames}): no update would ever run.")
    target_range = OmegaConf.select(cfg, "algo.target_range", default=None)
    if target_range is not None:
        low_high = list(target_range)
        if (len(low_high) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                                      for v in low_high) or not low_high[0] < low_high[1]):
            raise ValueError(f"algo.target_range must be [low, high], two finite numbers with low < high, or null; "
                             f"got {low_high!r}.")
    if cfg.env.kind not in ("gym", "minatar", "atari"):
        raise ValueError(f"env.kind must be 'gym', 'minatar' or 'atari', got {cfg.env.kind!r}.")
    if algo.optimizer not in ("adam", "rmsprop"):
        raise ValueError(f"algo.optimizer must be 'adam' or 'rmsprop', got {algo.optimizer!r}.")
    if algo.network not in (None, "mlp", "nature_cnn", "minatar_cnn"):
        raise ValueError(f"algo.network must be null, 'mlp', 'nature_cnn' or 'minatar_cnn', got {algo.network!r}.")
    if algo.network in ("nature_cnn", "minatar_cnn") and algo.name not in ("dqn", "discrete_sac"):
        raise ValueError(f"algo.network={algo.network} is built for discrete actions: algo=dqn or discrete_sac, not "
                         f"{algo.name}.")
    if cfg.buffer.storage not in ("tensor", "memmap"):
        raise ValueError(f"buffer.storage must be 'tensor' or 'memmap', got {cfg.buffer.storage!r}.")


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
