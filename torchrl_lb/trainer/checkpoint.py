"""Checkpoints a run can resume from, written and read by TorchRL's :mod:`torchrl.checkpoint`.

A checkpoint is a TorchRL checkpoint directory ``checkpoints/frames-<n>/``: TorchRL's ``manifest.json`` and
one folder per component under ``components/`` (networks, targets, optimiser, the replay buffer with the
transforms' pending episodes, the collector with its trajectory-id pool, exploration schedules, RNG states,
counters). :class:`~torchrl.checkpoint.CheckpointRotation` writes it and keeps the last ``keep`` ones;
:class:`~torchrl.checkpoint.Checkpoint` writes it under a hidden name and renames it when complete, so a run
killed while writing leaves the previous checkpoint intact. The manifest's metadata holds the run's config and
frames. State dicts are ``torch.save`` files that TorchRL loads with ``weights_only=True``; the replay buffer
is TorchRL's own ``dump``/``load``: memory-mapped tensors, JSON, ``torch.save`` files loaded with
``weights_only=True``, and one pickle, ``prefetch.pkl`` (the buffer's prefetch queue).

What TorchRL's checkpoint does not do is done on top of it, by :class:`VerifiedCheckpoint`:

* every component also records the size and SHA-256 of each file it wrote (``sha256sums.json``, inside the
  atomic rename), and loading refuses a checkpoint with a missing, truncated or altered file, naming it
  (TorchRL's manifest lists the files but does not check them: a missing buffer column loaded as zeros);
* :func:`check_pickles` refuses, before anything is loaded, every pickle that the run would not have written:
  the one pickle a run writes is ``prefetch.pkl``, whose content is fixed, since the trainer's buffers do not
  prefetch (:data:`NO_PREFETCH_STATE`), so any other content, and any other pickle file (TensorDict's
  ``pickle.pkl`` and ``other.pickle`` of non-tensor data) is refused unread. Saving refuses them too, so a
  checkpoint that could not be resumed is never written;
* :func:`config_differences` names the config keys a resumed run changed, which
  :func:`check_resumable` compares from the manifest's metadata before any payload is read.

Only resume a checkpoint you trust (your own runs'). The digests catch damage, not tampering: whoever can write
the directory can rewrite ``sha256sums.json`` too. The pickle check stops the one way a checkpoint of this
trainer would otherwise run code as soon as it is read, but the rest is still read by ``torch.load``
(``weights_only=True``: tensors and plain containers only, unless ``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD`` is set)
and by TensorDict's memory-map loader (which looks up, and for a tensorclass imports, the class each
``meta.json`` names), and none of it is checked for plausible values.
"""

from __future__ import annotations

import hashlib
import json
import pickle
import shutil
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from torchrl.checkpoint import (
    Checkpoint,
    CheckpointAdapter,
    CheckpointError,
    CheckpointLoadResult,
    CheckpointOptions,
    CheckpointRotation,
    DumpLoadCheckpointAdapter,
    JSONCheckpointAdapter,
    StateDictCheckpointAdapter,
)

__all__ = [
    "VerifiedCheckpoint",
    "FileDigestAdapter",
    "checkpoint_rotation",
    "latest_checkpoint",
    "remove_partial_writes",
    "check_resumable",
    "check_pickles",
    "config_differences",
    "DIGEST_FILE",
    "PREFETCH_FILE",
    "NO_PREFETCH_STATE",
    "run_config",
    "restore",
    "load_components",
]

#: The file, in each component's folder, with the size and SHA-256 of every other file of that folder.
DIGEST_FILE = "sha256sums.json"
_PREFIX = "frames"

#: The pickle TorchRL's ``ReplayBuffer.dumps`` writes, on every dump, into the buffer's folder: its prefetch
#: state (version, capacity and the queue of prefetched batches).
PREFETCH_FILE = "prefetch.pkl"
#: The prefetch state of a buffer that does not prefetch (capacity 0, nothing queued): what every trainer buffer
#: writes (none is built with ``prefetch``), so the only ``prefetch.pkl`` a resume accepts.
NO_PREFETCH_STATE = {"version": 1, "capacity": 0, "queue": ()}
#: Its bytes as ``pickle.dump`` writes it (TorchRL uses the default protocol: 4 up to Python 3.13, 5 from 3.14).
_NO_PREFETCH_PICKLES = frozenset(
    pickle.dumps(NO_PREFETCH_STATE, protocol=protocol) for protocol in range(2, pickle.HIGHEST_PROTOCOL + 1)
)
#: Names of pickles: TorchRL's prefetch.pkl, TensorDict's pickle.pkl (non-tensor data) and other.pickle.
_PICKLE_SUFFIXES = (".pkl", ".pickle")


def _sha256(path: Path) -> str:
    with path.open("rb") as file:
        return hashlib.file_digest(file, "sha256").hexdigest()


def check_pickles(path: str | Path) -> None:
    """Raises :class:`~torchrl.checkpoint.CheckpointError`, naming the file, if ``path`` (a checkpoint, or one of
    its component folders) holds a pickle the run would not have written, reading nothing but ``prefetch.pkl``'s
    few bytes, which must be those of :data:`NO_PREFETCH_STATE`: another prefetch state (a prefetching buffer's
    queue of batches), any other ``*.pkl`` or ``*.pickle`` file, or a symbolic link (which a run never writes
    and which could point the loaders at files outside the checkpoint)."""
    path = Path(path)
    if path.is_symlink():
        raise CheckpointError(f"{path} is a symbolic link; a checkpoint holds only files and directories.")
    for file in sorted(path.rglob("*")):  # (rglob does not descend into linked directories; they are refused)
        if file.is_symlink():
            raise CheckpointError(f"{file} is a symbolic link; a checkpoint holds only files and directories.")
        if file.suffix.lower() not in _PICKLE_SUFFIXES:
            continue
        if file.name != PREFETCH_FILE or not file.is_file():
            raise CheckpointError(
                f"{file} is a pickle, which this trainer never writes (unpickling it could run "
                "any code); refused unread."
            )
        if file.stat().st_size > max(map(len, _NO_PREFETCH_PICKLES)) or file.read_bytes() not in _NO_PREFETCH_PICKLES:
            raise CheckpointError(
                f"{file} is not the prefetch state of a buffer that does not prefetch "
                f"({NO_PREFETCH_STATE!r}), the only one this trainer writes; refused unread, since "
                "unpickling it could run any code (a prefetching buffer's queue is not "
                "checkpointed)."
            )


class FileDigestAdapter(CheckpointAdapter):
    """Saves a component with ``adapter``, then records the size and SHA-256 of every file it wrote.

    The record (:data:`DIGEST_FILE`) is written before TorchRL writes the manifest and renames the checkpoint,
    so it is part of the atomic write; :meth:`VerifiedCheckpoint.verify` checks it.

    Args:
        adapter: TorchRL's adapter that writes and reads the component's payload.
    """

    format_version = 1

    def __init__(self, adapter: CheckpointAdapter) -> None:
        self.adapter = adapter
        self.adapter_id = f"torchrl_lb.sha256+{adapter.adapter_id}"

    def save(self, component: Any, path: Path, *, args: tuple[Any, ...], kwargs: Mapping[str, Any]) -> Any:
        value = self.adapter.save(component, path, args=args, kwargs=kwargs)
        check_pickles(path)  # what a resume would refuse is not written (a prefetching buffer, pickled data)
        digests = {
            file.relative_to(path).as_posix(): {"size": file.stat().st_size, "sha256": _sha256(file)}
            for file in sorted(path.rglob("*"))
            if file.is_file()
        }
        with (path / DIGEST_FILE).open("w", encoding="utf-8") as file:
            json.dump(digests, file, indent=1, sort_keys=True)
        return value

    def load(
        self,
        component: Any,
        path: Path,
        *,
        map_location: Any,
        tensor_load_kwargs: Mapping[str, Any],
        args: tuple[Any, ...],
        kwargs: Mapping[str, Any],
    ) -> Any:
        return self.adapter.load(
            component, path, map_location=map_location, tensor_load_kwargs=tensor_load_kwargs, args=args, kwargs=kwargs
        )


def _default_adapter(component: Any) -> CheckpointAdapter:
    """TorchRL's adapter for ``component``: ``dump``/``load`` (replay buffers), else ``state_dict`` saved with
    ``torch.save`` (one file, loaded with ``weights_only=True``), else JSON."""
    if callable(getattr(component, "dump", None)) and callable(getattr(component, "load", None)):
        return DumpLoadCheckpointAdapter()
    if callable(getattr(component, "state_dict", None)) and callable(getattr(component, "load_state_dict", None)):
        return StateDictCheckpointAdapter(payload_format="torch")
    return JSONCheckpointAdapter()


class VerifiedCheckpoint(Checkpoint):
    """TorchRL's :class:`~torchrl.checkpoint.Checkpoint` whose components record their files' sizes and
    SHA-256 (:class:`FileDigestAdapter`), and whose :meth:`load` first refuses a checkpoint with a pickle the run
    would not have written (:func:`check_pickles`, always), or with a missing, truncated or altered file.

    Only load checkpoints you trust: the digests catch damage, not tampering (see the module's docstring).

    Examples:
        >>> import tempfile, torch
        >>> with tempfile.TemporaryDirectory() as tmpdir:
        ...     path = VerifiedCheckpoint(policy=torch.nn.Linear(2, 1)).save(f"{tmpdir}/checkpoint")
        ...     VerifiedCheckpoint(policy=torch.nn.Linear(2, 1)).load(path).loaded
        {'policy'}
    """

    def register(
        self,
        name: str,
        component: Any,
        *,
        adapter: CheckpointAdapter | None = None,
        options: CheckpointOptions | None = None,
    ) -> VerifiedCheckpoint:
        """Registers ``component`` under ``name``, saved by ``adapter`` (by default TorchRL's adapter for its
        kind) with its files' digests."""
        adapter = FileDigestAdapter(adapter if adapter is not None else _default_adapter(component))
        return super().register(name, component, adapter=adapter, options=options)

    @staticmethod
    def verify(path: str | Path, components: Collection[str] | None = None) -> None:
        """Raises :class:`~torchrl.checkpoint.CheckpointError`, naming the file, if the checkpoint holds a pickle
        the run would not have written (:func:`check_pickles`), or if a file of the selected components (default:
        all) is missing, has another size, or another SHA-256 than when it was saved."""
        path = Path(path)
        check_pickles(path)
        try:
            manifest = Checkpoint.manifest(path)
        except (CheckpointError, OSError) as error:
            raise CheckpointError(f"{path / 'manifest.json'} is unreadable: {error}") from error
        records = manifest["components"]
        for name in sorted(records if components is None else components):
            if name not in records:
                raise CheckpointError(f"{path} has no component {name!r}.")
            record = records[name]
            root = path / record["path"]
            if DIGEST_FILE not in record["files"]:
                raise CheckpointError(f"Component {name!r} of {path} has no file digests ({DIGEST_FILE}).")
            for relative in record["files"]:
                if not (root / relative).is_file():
                    raise CheckpointError(f"{root / relative} is missing.")
            try:
                digests = json.loads((root / DIGEST_FILE).read_text(encoding="utf-8"))
            except (OSError, ValueError) as error:
                raise CheckpointError(f"{root / DIGEST_FILE} is unreadable: {error}") from error
            for relative in record["files"]:
                if relative != DIGEST_FILE and relative not in digests:
                    raise CheckpointError(f"{root / relative} has no recorded digest in {root / DIGEST_FILE}.")
            for relative, expected in digests.items():
                file = root / relative
                if not file.is_file():
                    raise CheckpointError(f"{file} is missing.")
                size = file.stat().st_size
                if size != expected["size"]:
                    raise CheckpointError(f"{file} has {size} bytes, {expected['size']} when saved (truncated?).")
                if _sha256(file) != expected["sha256"]:
                    raise CheckpointError(f"{file} does not have the SHA-256 it had when saved (altered).")

    def load(
        self, path: str | Path, *, components: Collection[str] | None = None, verify: bool = True, **kwargs: Any
    ) -> CheckpointLoadResult:
        """TorchRL's :meth:`~torchrl.checkpoint.Checkpoint.load`, after :meth:`verify` of the requested
        components unless ``verify=False`` (when they were verified already); :func:`check_pickles` runs even
        then."""
        if verify:
            self.verify(path, set(self.components) if components is None else components)
        else:
            check_pickles(path)
        return super().load(path, components=components, **kwargs)


def checkpoint_rotation(run_dir: str | Path, keep: int) -> CheckpointRotation:
    """TorchRL's rotation of ``run_dir/checkpoints/frames-<n>``, keeping the last ``keep`` checkpoints."""
    return CheckpointRotation(Path(run_dir) / "checkpoints", keep_last=keep, prefix=_PREFIX)


def latest_checkpoint(rotation: CheckpointRotation) -> Path:
    """The newest checkpoint; a clear error if there is none, or if the newest is damaged.

    TorchRL's :meth:`~torchrl.checkpoint.CheckpointRotation.latest` skips a checkpoint whose manifest is
    unreadable, which would silently resume from an older one: that is refused here.
    """
    directory = rotation.directory
    if not directory.exists():  # (nothing is created here: a mistyped resume= leaves no directory behind)
        missing = directory.parent if not directory.parent.exists() else directory
        raise FileNotFoundError(f"No checkpoint to resume from under {directory}: {missing} does not exist.")
    named = sorted(path for path in directory.glob(f"{_PREFIX}-*") if path.name[len(_PREFIX) + 1 :].isdigit())
    latest = rotation.latest()
    if named and named[-1] != latest:
        raise CheckpointError(
            f"Checkpoint {named[-1]} is corrupt or incomplete and cannot be resumed: "
            f"{named[-1] / 'manifest.json'} is missing or unreadable. Delete it to resume from the previous one."
        )
    if latest is None:
        older = (
            " (those under frames_<n>/ were written by an older torchrl_lb)" if any(directory.glob("frames_*")) else ""
        )
        raise FileNotFoundError(f"No checkpoint to resume from under {directory}{older}.")
    return latest


def remove_partial_writes(rotation: CheckpointRotation) -> None:
    """Removes what writes killed before their rename left behind (TorchRL's hidden ``.frames-*`` staging
    entries), which nothing else would ever remove. Only for a run directory no other process writes to."""
    if not rotation.directory.is_dir():
        return
    for leftover in rotation.directory.glob(f".{_PREFIX}-*"):
        if leftover.is_dir() and not leftover.is_symlink():
            shutil.rmtree(leftover, ignore_errors=True)
        else:
            leftover.unlink(missing_ok=True)


def _flatten(config: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(config, Mapping) and config:
        flat = {}
        for key, value in config.items():
            flat.update(_flatten(value, f"{prefix}{key}."))
        return flat
    return {prefix[:-1]: config}


def config_differences(saved: Mapping[str, Any], current: Mapping[str, Any]) -> list[str]:
    """``"key: saved -> current"`` for every dotted key whose value differs (``<absent>`` where missing)."""
    saved, current = _flatten(saved), _flatten(current)
    absent = "<absent>"
    return [
        f"{key}: {saved.get(key, absent)} -> {current.get(key, absent)}"
        for key in sorted(saved.keys() | current.keys())
        if saved.get(key, absent) != current.get(key, absent)
    ]


def check_resumable(path: Path, config: Mapping[str, Any]) -> None:
    """Checks, from the manifest alone (before any payload is read), that ``path`` was written by a run with
    ``config`` (JSON-compatible, stored as the manifest's ``metadata["config"]``); names the keys that differ."""
    try:
        metadata = Checkpoint.manifest(path)["metadata"]
    except (CheckpointError, OSError) as error:
        raise CheckpointError(
            f"Checkpoint {path} is corrupt or incomplete and cannot be resumed: {path / 'manifest.json'} is "
            f"unreadable ({error})."
        ) from error
    # the metadata went through JSON: compare with what the current config becomes through JSON
    differences = config_differences(metadata.get("config") or {}, json.loads(json.dumps(config)))
    if differences:
        raise ValueError(
            f"Checkpoint {path} was written by a run with another config ({'; '.join(differences)}); resume with "
            "the same config (see the run's config.yaml)."
        )


def run_config(cfg: DictConfig) -> dict:
    """What must match between a run and its resumption: everything but how it is watched, where it writes
    (Hydra's output directory of the resuming call), how it is resumed, or how many checkpoints are kept."""
    config = {
        key: OmegaConf.to_container(value, resolve=True) if isinstance(value, DictConfig) else value
        for key, value in ((key, cfg[key]) for key in cfg if key not in _NOT_COMPARED)
    }
    config["checkpoint"].pop("keep")
    return config


#: Top-level keys a resumed run may change (run_dir is not even resolved: outside a Hydra run it has no value;
#: compile changes how each step is computed, not what it computes, up to float rounding).
_NOT_COMPARED = ("resume", "progress_bar", "num_threads", "run_dir", "compile")


def restore(cfg: DictConfig, rotation: CheckpointRotation, checkpoint: VerifiedCheckpoint) -> Path:
    """Checks the latest checkpoint (no pickle the run would not have written; the config, from its manifest;
    then the size and digest of every file) and loads all it holds but the collector and the RNG states, which
    come once the collector is built. Returns its path."""
    remove_partial_writes(rotation)
    path = latest_checkpoint(rotation)
    try:
        check_pickles(path)
    except CheckpointError as error:
        raise CheckpointError(
            f"Checkpoint {path} cannot be resumed: {error} Only resume checkpoints you trust."
        ) from error
    check_resumable(path, run_config(cfg))
    try:
        checkpoint.verify(path)
    except CheckpointError as error:
        raise CheckpointError(f"Checkpoint {path} is corrupt or incomplete and cannot be resumed: {error}") from error
    load_components(checkpoint, path, [name for name in checkpoint.components if name not in ("collector", "rng")])
    return path


def load_components(checkpoint: VerifiedCheckpoint, path: Path, components: list[str]) -> None:
    """Loads ``components`` (verified already); a clear error if they cannot be, or if the checkpoint has not
    got them (written by a version of torchrl-lb that did not save them: resume it with that version)."""
    missing = sorted(set(components) - set(Checkpoint.manifest(path)["components"]))
    if missing:
        raise CheckpointError(
            f"Checkpoint {path} has no {', '.join(map(repr, missing))}: it was written by an "
            "older version of torchrl-lb, which did not save them. Resume it with that version."
        )
    try:
        checkpoint.load(path, components=components, verify=False)
    except Exception as error:  # noqa: BLE001 - any failure here means the checkpoint cannot be used
        raise CheckpointError(f"Checkpoint {path} is corrupt or incomplete and cannot be resumed: {error}") from error
