"""One gradient step of the trainer, eager or under ``torch.compile``."""

from __future__ import annotations

import os
import shutil
import warnings
from typing import Callable

import torch
from tensordict import TensorDictBase

from torchrl_lb.trainer.algorithms import Algorithm
from torchrl_lb.trainer.config import CompileConfig

__all__ = ["COMPILE_MODES", "gradient_step", "maybe_compile"]

#: The modes ``torch.compile`` takes (``None``: its default).
COMPILE_MODES = (None, "default", "reduce-overhead", "max-autotune", "max-autotune-no-cudagraphs")

GradientStep = Callable[[TensorDictBase, bool], TensorDictBase]


def gradient_step(
    algo: Algorithm, optimizer: torch.optim.Optimizer, extra_losses: dict[str, Callable], max_grad_norm: float | None
) -> GradientStep:
    """``step(batch, actor_step)``: the loss and the ``extra_losses`` terms on ``batch``, the backward pass (the
    actor's terms only when ``actor_step``), gradient clipping and the optimiser step; returns the loss terms.
    Target updates, counters and metrics stay outside, in the training loop."""
    parameters = list(algo.loss.parameters())

    def step(batch: TensorDictBase, actor_step: bool) -> TensorDictBase:
        losses = algo.loss(batch)
        for name, term in extra_losses.items():  # the algorithm's (action penalty) and the method's
            losses[name] = term(batch)
        optimizer.zero_grad(set_to_none=True)
        algo.backward(losses, actor_step=actor_step)
        if max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(parameters, max_grad_norm)
        optimizer.step()
        return losses

    return step


def maybe_compile(step: GradientStep, cfg: CompileConfig) -> GradientStep:
    """``step`` under ``torch.compile`` if ``cfg.enabled`` and a C++ compiler is at hand (inductor's CPU backend
    needs one; without it, a warning and ``step`` itself).

    PyTorch compiles such a step as three graphs: the forward pass (the loss with its bounded target, one graph;
    the estimators have no graph break), AOTAutograd's compiled backward of it, and the optimiser's (clipping and
    Adam). The breaks between them are the ones PyTorch itself places around ``Tensor.backward`` and
    ``Optimizer.step``."""
    if not cfg.enabled:
        return step
    if cfg.mode not in COMPILE_MODES:
        raise ValueError(f"compile.mode must be one of {COMPILE_MODES}, got {cfg.mode!r}.")
    if not any(shutil.which(name) for name in (os.environ.get("CXX", "g++"), "g++", "c++", "clang++")):
        warnings.warn(
            "compile.enabled=true, but no C++ compiler (g++, c++, clang++, or $CXX) is on the PATH, "
            "which torch.compile's CPU backend needs: training eagerly.",
            stacklevel=2,
        )
        return step
    if cfg.cache_dir is not None:
        os.environ["TORCHINDUCTOR_CACHE_DIR"] = str(cfg.cache_dir)
    return torch.compile(step, mode=cfg.mode)
