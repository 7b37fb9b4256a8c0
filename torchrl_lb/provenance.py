"""Where a run came from, recorded as data (by the trainer; read by the report, which needs no trainer extra): ``provenance.json`` in the run directory, written when the run starts
and updated when it resumes and when it stops.

It holds the commit of the code that trained (and whether the tree had uncommitted changes), the versions of the
packages that compute, the CPU, a hash of the config (what a resume must match), the start, every resume, and the
stop. ``torchrl-lb-report`` prints it as a table per section and flags runs whose commits differ in training code.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

__all__ = [
    "FILE",
    "PACKAGES",
    "TRAINING_CODE",
    "config_hash",
    "record_start",
    "record_stop",
    "source_state",
    "training_code_differs",
]

FILE = "provenance.json"
#: The packages whose versions can change what a run computes.
PACKAGES = ("torch", "torchrl", "tensordict", "numpy", "gymnasium", "numba", "torchrl-lb", "hydra-core")
#: The paths of the repository whose changes can change training (the report's "training code").
TRAINING_CODE = ("torchrl_lb", "sota-implementations", "configs")
#: The repository this package was imported from, if it is a checkout.
ROOT = Path(__file__).resolve().parents[1]


def _git(*args: str, cwd: Path = ROOT) -> str | None:
    try:
        result = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return result.stdout.strip() if result.returncode == 0 else None


def source_state() -> dict:
    """The commit of the checkout this package runs from and whether its training code has uncommitted
    changes; both None when it is not a git checkout (an installed wheel)."""
    commit = _git("rev-parse", "HEAD")
    if commit is None:
        return {"commit": None, "dirty": None}
    status = _git("status", "--porcelain", "--", *TRAINING_CODE)
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


def _versions() -> dict:
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def _cpu() -> dict:
    model = platform.processor() or None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"model": model, "cores": os.cpu_count(), "machine": platform.machine()}


def _portable(arg: str) -> str:
    """A command-line argument without this machine's paths: the source tree's root dropped (a path inside it
    becomes relative to it), the home directory as ``~``."""
    root = str(ROOT) + os.sep
    return arg.replace(root, "").replace(str(Path.home()) + os.sep, "~" + os.sep)


def config_hash(config: dict) -> str:
    """SHA-256 of the config as canonical JSON (the keys a resume must match)."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def record_start(run_dir: Path, config: dict, *, resumed: bool) -> dict:
    """Writes ``provenance.json`` for a new run, or, with ``resumed``, adds this resume (its commit and time)
    to the run's record; returns the record."""
    path = Path(run_dir) / FILE
    if resumed and path.exists():
        record = json.loads(path.read_text())
        record.setdefault("resumes", []).append({"at": _now(), **source_state()})
        record["stopped"] = None
    else:
        record = {
            "started": _now(),
            "stopped": None,
            "resumes": [],
            **source_state(),
            "versions": _versions(),
            "cpu": _cpu(),
            "config_hash": config_hash(config),
            "argv": [_portable(arg) for arg in sys.argv[1:]],
        }
    _write(path, record)
    return record


def record_stop(run_dir: Path) -> None:
    """Stamps the end of the run (its last stop, if it was resumed)."""
    path = Path(run_dir) / FILE
    record = json.loads(path.read_text())
    record["stopped"] = _now()
    _write(path, record)


def _write(path: Path, record: dict) -> None:
    partial = path.with_suffix(".json.partial")
    partial.write_text(json.dumps(record, indent=2) + "\n")
    partial.replace(path)


def training_code_differs(first: str, second: str, cwd: Path = ROOT) -> bool | None:
    """Whether the training code (:data:`TRAINING_CODE`) differs between two commits; None if git cannot tell
    (no checkout, or a commit it does not have)."""
    if first == second:
        return False
    try:
        result = subprocess.run(
            ["git", "diff", "--quiet", first, second, "--", *TRAINING_CODE], cwd=cwd, capture_output=True, timeout=60
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return {0: False, 1: True}.get(result.returncode)
