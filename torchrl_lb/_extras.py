"""Imports of optional dependencies that name the extra to install when they are missing."""

from __future__ import annotations

import importlib
from types import ModuleType


def require(module: str, extra: str) -> ModuleType:
    """``import module``, or an ImportError saying ``pip install "torchrl-lb[<extra>]"``."""
    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise ImportError(
            f"{module} is not installed; it comes with torchrl-lb's {extra!r} extra: "
            f'pip install "torchrl-lb[{extra}]"'
        ) from error
